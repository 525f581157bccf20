dservo_add_test(arm_loop_tests sim SOURCES arm_loop_test.cpp LIBS dservo_control dservo_trajectory dservo_sim)
target_compile_definitions(arm_loop_tests PRIVATE DSERVO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
