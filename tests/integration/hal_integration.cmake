# HAL integration: a periodic-timer sender and an echoing receiver on the loopback bus.
add_executable(hal_cyclic_node ${CMAKE_CURRENT_LIST_DIR}/hal_cyclic_node.cpp)
target_link_libraries(hal_cyclic_node PRIVATE dservo_hal dservo_warnings)

dservo_add_test(hal_integration_tests integration
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/hal_loopback_process_test.cpp
  LIBS dservo_hal
  TIMEOUT 120)
target_compile_definitions(hal_integration_tests PRIVATE
  DSERVO_CANBUS_EXE="$<TARGET_FILE:dservo-canbus>"
  HAL_CYCLIC_NODE_EXE="$<TARGET_FILE:hal_cyclic_node>")
target_include_directories(hal_integration_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
add_dependencies(hal_integration_tests dservo-canbus hal_cyclic_node)
