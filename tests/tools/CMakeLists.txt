find_package(nlohmann_json REQUIRED)
dservo_add_test(design_tool_tests unit SOURCES design_cli_test.cpp LIBS nlohmann_json::nlohmann_json)
target_include_directories(design_tool_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
target_compile_definitions(design_tool_tests PRIVATE DSERVO_TOOL="$<TARGET_FILE:dservo>")
add_dependencies(design_tool_tests dservo)
dservo_add_test(plan_tool_tests unit SOURCES plan_cli_test.cpp LIBS dservo_sim dservo_trajectory)
target_compile_definitions(plan_tool_tests PRIVATE DSERVO_TOOL="$<TARGET_FILE:dservo>"
                                                   DSERVO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(plan_tool_tests dservo)
