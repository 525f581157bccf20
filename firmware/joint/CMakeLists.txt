# dservo_joint: one joint's servo application (node states, drive start-up, faults, limits,
# watchdog). No I/O: step(inputs) -> outputs. Freestanding rules (no exceptions, no RTTI); the
# float, double and fixed-point builds are instantiated in src/joint.cpp and src/control_step.cpp.
add_library(dservo_joint STATIC
  src/states.cpp
  src/config_check.cpp
  src/supervisor.cpp
  src/motion_supervisor.cpp
  src/safe_stop.cpp
  src/bringup.cpp
  src/control_step.cpp
  src/command_port.cpp
  src/joint.cpp)
target_include_directories(dservo_joint PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dservo_joint PUBLIC cxx_std_17)
target_link_libraries(dservo_joint PUBLIC dservo_control dservo_trajectory dservo_protocol
                      PRIVATE dservo_warnings dservo_freestanding)
