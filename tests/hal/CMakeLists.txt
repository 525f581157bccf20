# Unit tests of the hardware abstraction layer (no wall-clock timing assertions: the timer and
# the bus model run on ManualClock / virtual time).
dservo_add_test(hal_unit_tests unit
  SOURCES hal_frame_test.cpp hal_timer_test.cpp hal_inproc_test.cpp hal_bus_model_test.cpp hal_virtual_time_test.cpp
          hal_loopback_test.cpp hal_factory_test.cpp
  LIBS dservo_hal)

# The lockstep cycle's bus traffic with nothing computed (tests/bench/system_bench.sh).
add_executable(hal_lockstep_pattern hal_lockstep_pattern.cpp)
target_link_libraries(hal_lockstep_pattern PRIVATE dservo_hal dservo_warnings)
