add_executable(control_bench ${CMAKE_CURRENT_LIST_DIR}/control_bench.cpp)
target_link_libraries(control_bench PRIVATE dservo_control benchmark::benchmark dservo_warnings)
