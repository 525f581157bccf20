find_package(Eigen3 REQUIRED NO_MODULE)
add_library(dservo_test_support INTERFACE)
target_include_directories(dservo_test_support INTERFACE ${CMAKE_SOURCE_DIR}/tests/support)
target_link_libraries(dservo_test_support INTERFACE dservo_control dservo_trajectory Eigen3::Eigen)

dservo_add_test(control_tests unit
  SOURCES schemes_test.cpp feedforward_test.cpp svf_test.cpp fixed_test.cpp design_pi_test.cpp
          config_limits_test.cpp
  LIBS dservo_test_support dservo_alloc_count)
