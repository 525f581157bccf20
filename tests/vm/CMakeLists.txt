# vm tier: the socketcan backend against a real kernel CAN stack, in a qemu guest with vcan
# (tests/vm/vcan-vm.sh). The test binary is not registered on the host, where AF_CAN is absent:
# one CTest test boots the guest and runs it there. Without qemu or the prepared kernel it fails
# and says to run `tests/vm/vcan-vm.sh --setup`.
add_executable(hal_socketcan_tests hal_socketcan_test.cpp)
target_link_libraries(hal_socketcan_tests PRIVATE dservo_hal GTest::gtest_main dservo_warnings)

# The DBC log checker (canlog_dbc.py) and its self-test on the host (label unit): frames built
# by the protocol library's encoders (canlog_fixture) must pass, and each kind of corruption of
# them must be reported.
add_executable(canlog_fixture canlog_fixture.cpp)
target_link_libraries(canlog_fixture PRIVATE dservo_protocol dservo_warnings)
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME CanLogDbcCheckerReportsEachKindOfCorruption
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/canlog_dbc_selftest.py
                   --fixture $<TARGET_FILE:canlog_fixture>
                   --gen-dbc ${PROJECT_SOURCE_DIR}/firmware/protocol/tools/gen_dbc.py
                   --committed-dbc ${PROJECT_SOURCE_DIR}/firmware/protocol/dservo.dbc
                   --work ${CMAKE_CURRENT_BINARY_DIR}/canlog-selftest)
  set_tests_properties(CanLogDbcCheckerReportsEachKindOfCorruption PROPERTIES LABELS unit TIMEOUT 60)
endif()

if(DSERVO_VM_TESTS)
  add_test(NAME VcanVmRunsSocketCanBackendTests
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/vcan-vm.sh -r ${CMAKE_BINARY_DIR}
                   $<TARGET_FILE:hal_socketcan_tests> --gtest_filter=SocketCan*)
  set_tests_properties(VcanVmRunsSocketCanBackendTests PROPERTIES LABELS vm TIMEOUT 600
                       RESOURCE_LOCK vcan_vm)
  # dservo-fw and the stand-in drive on the guest's vcan0, recorded by candump there and judged
  # with the DBC on the host (joint_fw_vm_test.sh, joint_fw_vm.sh, joint_fw_vm_check.py). The realtime one runs alone: its 1 kHz
  # loops share one emulated CPU, and a loaded host would only make its watchdog margins thin.
  if(TARGET dservo-fw AND TARGET standin_drive)
    # command: a commanded dservo-fw moved by tests/vm/supervisor_client.py, a python-can client
    # written from firmware/protocol/README.md alone (an independent client of the protocol).
    foreach(scenario track nmt command)
      if(scenario STREQUAL track)
        set(name VcanVmJointFwLockstepTracksAndItsBusLogDecodesWithTheDbc)
      elseif(scenario STREQUAL nmt)
        set(name VcanVmJointFwObeysNmtStopAndStartOnVcan)
      else()
        set(name VcanVmPythonCanClientMovesACommandedJoint)
      endif()
      add_test(NAME ${name}
               COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/joint_fw_vm_test.sh ${scenario}
                       ${CMAKE_CURRENT_BINARY_DIR}/joint-fw-${scenario} ${CMAKE_BINARY_DIR}
                       $<TARGET_FILE:dservo-fw> $<TARGET_FILE:standin_drive> ${PROJECT_SOURCE_DIR})
      set_tests_properties(${name} PROPERTIES LABELS vm TIMEOUT 180 RESOURCE_LOCK vcan_vm)
    endforeach()
    set_tests_properties(VcanVmJointFwObeysNmtStopAndStartOnVcan VcanVmPythonCanClientMovesACommandedJoint
                         PROPERTIES RUN_SERIAL TRUE)
  endif()
endif()

if(DSERVO_VM_TESTS AND TARGET dservo)
  # The default scenario over real vcan in the guest against the loopback bus on the host:
  # identical lockstep telemetry, and a bus log that decodes with the DBC.
  add_test(NAME VcanVmDefaultScenarioMatchesTheLoopbackBusBitForBit
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/e2e_vm_test.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(VcanVmDefaultScenarioMatchesTheLoopbackBusBitForBit PROPERTIES
                       LABELS vm TIMEOUT 900 RESOURCE_LOCK vcan_vm RUN_SERIAL TRUE)
endif()
