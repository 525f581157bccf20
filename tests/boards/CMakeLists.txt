# Board firmware in the loop (label integration): each Linux board's dservo-fw, cross-built from
# this source tree (ExternalProject under cross/<triplet> of this build: the board's toolchain
# file, DSERVO_HOST=OFF, only the dservo-fw target), runs under qemu-user against the native
# simulator and must reproduce the native firmware's run byte for byte (board_lockstep.py).
# tests/CMakeLists.txt adds this folder only with DSERVO_CROSS_TESTS, having found the tools.
include(ExternalProject)
find_package(Python3 REQUIRED COMPONENTS Interpreter)

set(_boards "")
foreach(triplet ${DSERVO_CROSS_BOARDS})
  if(triplet STREQUAL "aarch64-linux-gnu")
    set(_emu "${DSERVO_QEMU_AARCH64};-L;/usr/aarch64-linux-gnu")
    set(_name aarch64)
  elseif(triplet STREQUAL "arm-linux-gnueabihf")
    set(_emu "${DSERVO_QEMU_ARM};-L;/usr/arm-linux-gnueabihf")
    set(_name armhf)
  else()
    message(FATAL_ERROR "DSERVO_CROSS_BOARDS: no toolchain for ${triplet}")
  endif()
  # BUILD_ALWAYS: the sub-build's own make decides what is out of date (a no-op when nothing
  # changed); without it an edit of the firmware would not reach the board binary.
  ExternalProject_Add(dservo_board_${_name}
    SOURCE_DIR ${PROJECT_SOURCE_DIR}
    BINARY_DIR ${CMAKE_BINARY_DIR}/cross/${triplet}
    CMAKE_ARGS -DCMAKE_TOOLCHAIN_FILE=${PROJECT_SOURCE_DIR}/toolchain/${triplet}.cmake
               -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE} -DDSERVO_HOST=OFF -DDSERVO_BOARD_TESTS=OFF
               -DDSERVO_BENCH=OFF -DDSERVO_VM_TESTS=OFF
    BUILD_COMMAND ${CMAKE_COMMAND} --build <BINARY_DIR> --target dservo-fw dservo_fw_report
    INSTALL_COMMAND ""
    BUILD_ALWAYS ON
    USES_TERMINAL_BUILD OFF)
  # The runner's argument NAME=FW=EMULATOR;ARGS (';' kept inside one argument).
  string(REPLACE ";" "\\;" _emu_arg "${_emu}")
  list(APPEND _boards --board
       "${_name}=${CMAKE_BINARY_DIR}/cross/${triplet}/firmware/app/dservo-fw=${_emu_arg}")
endforeach()

# Two scenarios of the textbook arm, both joints driven: scheme 1 and scheme 3 (state variable
# filter, acceleration loop), feedforward on.
foreach(scen textbook-tra4-scheme1-ff textbook-tra4-scheme3-ff)
  add_test(NAME BoardFirmwareUnderQemuReproducesTheNativeRun.${scen}
    COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/board_lockstep.py
            --dservo $<TARGET_FILE:dservo> --sim $<TARGET_FILE:dservo-sim>
            --canbus $<TARGET_FILE:dservo-canbus> --native-fw $<TARGET_FILE:dservo-fw>
            --scenario ${PROJECT_SOURCE_DIR}/host_sim/scenarios/${scen}.yaml
            --model ${PROJECT_SOURCE_DIR}/host_sim/models/textbook-2link-payload.yaml
            --joints 1,2 --initial-q 0,0.7853981633974483 --duration-s 2.6
            --work ${CMAKE_CURRENT_BINARY_DIR}/${scen} ${_boards})
  set_tests_properties(BoardFirmwareUnderQemuReproducesTheNativeRun.${scen} PROPERTIES
    LABELS integration TIMEOUT 900)
endforeach()

# The fixed-point firmware (config `scalar: fixed`): integer arithmetic, so the board's run must
# be the native run's bit for bit whatever the floating-point unit does.
add_test(NAME BoardFixedPointFirmwareUnderQemuReproducesTheNativeRun
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/board_lockstep.py
          --dservo $<TARGET_FILE:dservo> --sim $<TARGET_FILE:dservo-sim>
          --canbus $<TARGET_FILE:dservo-canbus> --native-fw $<TARGET_FILE:dservo-fw>
          --scenario ${PROJECT_SOURCE_DIR}/host_sim/scenarios/textbook-tra4-scheme3-ff.yaml
          --model ${PROJECT_SOURCE_DIR}/host_sim/models/textbook-2link-payload.yaml
          --joints 1,2 --initial-q 0,0.7853981633974483 --duration-s 2.6 --scalar fixed
          --work ${CMAKE_CURRENT_BINARY_DIR}/fixed ${_boards})
set_tests_properties(BoardFixedPointFirmwareUnderQemuReproducesTheNativeRun PROPERTIES
  LABELS integration TIMEOUT 900)
