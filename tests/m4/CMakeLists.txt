# Conformance of the control core on a Cortex-M4F. Two roles:
# - in the Cortex-M4F build (DSERVO_CONTROL_ONLY, DSERVO_M4_TESTS): the bare-metal program
#   dservo_m4_conformance (own start-up and linker script for qemu's mps2-an386, newlib-nano,
#   semihosting) and the stack report of one tick;
# - in the host build: the vector generator (the host's servo_apply), the Cortex-M4F build of
#   this same source tree (ExternalProject) and the CTest test that runs the program under
#   qemu-system-arm on the host's vectors.
if(CMAKE_SYSTEM_NAME STREQUAL "Generic")
  enable_language(C)
  add_executable(dservo_m4_conformance startup.c conformance_replay.cpp)
  set_target_properties(dservo_m4_conformance PROPERTIES SUFFIX ".elf")
  target_include_directories(dservo_m4_conformance PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(dservo_m4_conformance PRIVATE dservo_control dservo_freestanding)
  set_source_files_properties(conformance_replay.cpp PROPERTIES COMPILE_OPTIONS
    "$<TARGET_PROPERTY:dservo_warnings,INTERFACE_COMPILE_OPTIONS>")
  set_source_files_properties(startup.c PROPERTIES COMPILE_OPTIONS
    "-Wall;-Wextra;-Wpedantic;-Wshadow;-Wconversion;-Wsign-conversion;-Wdouble-promotion;-Wcast-align;-Werror")
  target_link_options(dservo_m4_conformance PRIVATE
    -nostartfiles -T${CMAKE_CURRENT_SOURCE_DIR}/mps2-an386.ld --specs=nano.specs --specs=rdimon.specs
    -Wl,--gc-sections)
  set_property(TARGET dservo_m4_conformance APPEND PROPERTY LINK_DEPENDS
               ${CMAKE_CURRENT_SOURCE_DIR}/mps2-an386.ld)
  find_package(Python3 COMPONENTS Interpreter)
  if(Python3_FOUND)
    # Worst stack of one tick: servo_apply<S> and everything it calls, from the .ci call graphs
    # (and the library routines it calls, from the program's disassembly).
    add_custom_target(dservo_m4_stack_report
      COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/stack_report.py
              $<TARGET_FILE_DIR:dservo_control>/CMakeFiles/dservo_control.dir/src
              $<TARGET_FILE:dservo_m4_conformance>
      DEPENDS dservo_control dservo_m4_conformance VERBATIM
      COMMENT "Stack of one tick (servo_apply) on the Cortex-M4F")
  endif()

  # Size of one joint's control core in an image: each variant minus the empty image.
  set(_sizes "")
  foreach(v empty fixed float fixed_design float_design)
    add_executable(dservo_m4_one_joint_${v} startup.c one_joint.cpp)
    set_target_properties(dservo_m4_one_joint_${v} PROPERTIES SUFFIX ".elf")
    target_link_libraries(dservo_m4_one_joint_${v} PRIVATE dservo_control dservo_freestanding)
    target_compile_definitions(dservo_m4_one_joint_${v} PRIVATE DSERVO_M4_NO_SEMIHOSTING
      $<$<STREQUAL:${v},fixed>:DSERVO_M4_SET=2> $<$<STREQUAL:${v},float>:DSERVO_M4_SET=0>
      $<$<STREQUAL:${v},fixed_design>:DSERVO_M4_SET=2;DSERVO_M4_DESIGN>
      $<$<STREQUAL:${v},float_design>:DSERVO_M4_SET=0;DSERVO_M4_DESIGN>)
    target_link_options(dservo_m4_one_joint_${v} PRIVATE
      -nostartfiles -T${CMAKE_CURRENT_SOURCE_DIR}/mps2-an386.ld --specs=nano.specs
      --specs=nosys.specs -Wl,--gc-sections)
    list(APPEND _sizes $<TARGET_FILE:dservo_m4_one_joint_${v}>)
  endforeach()
  set_source_files_properties(one_joint.cpp PROPERTIES COMPILE_OPTIONS
    "$<TARGET_PROPERTY:dservo_warnings,INTERFACE_COMPILE_OPTIONS>")
  add_custom_target(dservo_m4_size_report
    COMMAND ${CMAKE_SIZE} ${_sizes}
    DEPENDS dservo_m4_one_joint_empty dservo_m4_one_joint_fixed dservo_m4_one_joint_float
            dservo_m4_one_joint_fixed_design dservo_m4_one_joint_float_design
    COMMENT "One joint's control core in a Cortex-M4F image (subtract the empty image)")
  return()
endif()

add_executable(dservo_conformance_gen conformance_gen.cpp)
target_include_directories(dservo_conformance_gen PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dservo_conformance_gen PRIVATE dservo_control dservo_warnings)

# tests/CMakeLists.txt adds this folder only with DSERVO_CROSS_TESTS, having found the tools.

include(ExternalProject)
# BUILD_ALWAYS: the sub-build's own make decides what is out of date (a no-op when nothing
# changed); without it an edit of the control core would not reach the program.
ExternalProject_Add(dservo_m4_build
  SOURCE_DIR ${PROJECT_SOURCE_DIR}
  BINARY_DIR ${CMAKE_BINARY_DIR}/cross/cortex-m4f
  CMAKE_ARGS -DCMAKE_TOOLCHAIN_FILE=${PROJECT_SOURCE_DIR}/toolchain/cortex-m4f.cmake
             -DCMAKE_BUILD_TYPE=MinSizeRel -DDSERVO_HOST=OFF -DDSERVO_FIRMWARE_APP=OFF
             -DDSERVO_CONTROL_ONLY=ON -DDSERVO_M4_TESTS=ON
  BUILD_COMMAND ${CMAKE_COMMAND} --build <BINARY_DIR> --target dservo_m4_conformance
  INSTALL_COMMAND ""
  BUILD_ALWAYS ON
  USES_TERMINAL_BUILD OFF)
set(DSERVO_M4_ELF ${CMAKE_BINARY_DIR}/cross/cortex-m4f/tests/m4/dservo_m4_conformance.elf)

add_test(NAME ControlCoreOnCortexM4FMatchesTheHostBitForBit
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_m4_conformance.sh
          $<TARGET_FILE:dservo_conformance_gen> ${DSERVO_M4_ELF} ${DSERVO_QEMU_SYSTEM_ARM}
          ${CMAKE_CURRENT_BINARY_DIR}/m4-run)
set_tests_properties(ControlCoreOnCortexM4FMatchesTheHostBitForBit PROPERTIES
  LABELS integration TIMEOUT 300)
