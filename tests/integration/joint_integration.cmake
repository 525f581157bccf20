# dservo-fw against the stand-in drive on the loopback bus (label integration).
find_package(nlohmann_json 3 REQUIRED)
add_executable(standin_drive ${CMAKE_CURRENT_LIST_DIR}/standin_drive.cpp)
target_link_libraries(standin_drive PRIVATE dservo_protocol dservo_buslink_hal dservo_hal
                      dservo_warnings)

# SERIAL: most of these run the firmware and the stand-in drive in real time at 1 kHz; beside
# another test on a 2-core machine they missed deadlines (a CI release stage: 46 in 2 s).
dservo_add_test(joint_integration_tests integration
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/joint_fw_process_test.cpp
  LIBS dservo_hal dservo_buslink_hal dservo_protocol nlohmann_json::nlohmann_json
  TIMEOUT 180 SERIAL)
target_compile_definitions(joint_integration_tests PRIVATE
  DSERVO_CANBUS_EXE="$<TARGET_FILE:dservo-canbus>"
  DSERVO_FW_EXE="$<TARGET_FILE:dservo-fw>"
  STANDIN_DRIVE_EXE="$<TARGET_FILE:standin_drive>"
  DSERVO_EXE="$<TARGET_FILE:dservo>"
  DSERVO_FW_EXAMPLES="${PROJECT_SOURCE_DIR}/firmware/app/examples")
target_include_directories(joint_integration_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
add_dependencies(joint_integration_tests dservo-canbus dservo-fw standin_drive dservo)

# dservo-fw when the SYNC producer or the broker dies: fault, summary, exit status 5.
dservo_add_test(joint_fw_loss_tests integration
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/joint_fw_loss_test.cpp
  LIBS dservo_hal nlohmann_json::nlohmann_json
  TIMEOUT 120)
target_compile_definitions(joint_fw_loss_tests PRIVATE
  DSERVO_CANBUS_EXE="$<TARGET_FILE:dservo-canbus>"
  DSERVO_FW_EXE="$<TARGET_FILE:dservo-fw>"
  STANDIN_DRIVE_EXE="$<TARGET_FILE:standin_drive>"
  DSERVO_FW_EXAMPLES="${PROJECT_SOURCE_DIR}/firmware/app/examples")
target_include_directories(joint_fw_loss_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
add_dependencies(joint_fw_loss_tests dservo-canbus dservo-fw standin_drive)
