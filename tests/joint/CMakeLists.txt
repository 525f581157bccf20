# Unit tests of firmware/joint (and of dservo-fw's configuration), label unit.
dservo_add_test(dservo_joint_tests unit
  SOURCES joint_test.cpp
  LIBS dservo_joint dservo_buslink dservo_alloc_count)
target_compile_features(dservo_joint_tests PRIVATE cxx_std_20)
dservo_add_test(dservo_joint_commanded_motion_tests unit
  SOURCES commanded_motion_test.cpp
  LIBS dservo_joint)
dservo_add_test(dservo_joint_commanded_tests unit
  SOURCES commanded_joint_test.cpp
  LIBS dservo_joint dservo_buslink)
dservo_add_test(dservo_joint_supervision_tests unit
  SOURCES supervision_test.cpp
  LIBS dservo_joint dservo_buslink)
if(TARGET dservo_fw_config)
  dservo_add_test(dservo_fw_config_tests unit
    SOURCES config_test.cpp
    LIBS dservo_fw_config)
endif()
if(TARGET dservo_fw_runtime)
  dservo_add_test(dservo_fw_runner_tests unit
    SOURCES runner_test.cpp
    LIBS dservo_fw_runtime dservo_buslink_hal dservo_hal)
  dservo_add_test(dservo_fw_runner_loss_tests unit
    SOURCES runner_loss_test.cpp
    LIBS dservo_fw_runtime dservo_buslink_hal dservo_hal)
  dservo_add_test(dservo_fw_telemetry_tests unit
    SOURCES telemetry_writer_test.cpp
    LIBS dservo_fw_runtime)
endif()
