find_package(nlohmann_json REQUIRED)
dservo_add_test(e2e_tests integration SOURCES run_e2e_test.cpp LIBS nlohmann_json::nlohmann_json TIMEOUT 600)
target_compile_definitions(e2e_tests PRIVATE DSERVO_TOOL="$<TARGET_FILE:dservo>" DSERVO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(e2e_tests dservo)
