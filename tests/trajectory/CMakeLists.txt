dservo_add_test(trajectory_tests unit
  SOURCES trajectory_test.cpp hermite_test.cpp trapezoid_move_test.cpp stop_ramp_test.cpp
  LIBS dservo_trajectory)
