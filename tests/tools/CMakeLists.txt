find_package(nlohmann_json REQUIRED)
dservo_add_test(design_tool_tests unit SOURCES design_cli_test.cpp LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(design_tool_tests PRIVATE DSERVO_TOOL="$<TARGET_FILE:dservo>")
add_dependencies(design_tool_tests dservo)
