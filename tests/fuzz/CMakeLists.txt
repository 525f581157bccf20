# Fuzz harnesses (libFuzzer, clang): every frame decoder of firmware/protocol, the YAML and
# table readers, and the control law; label `fuzz`. Built by the `fuzz` preset (clang with
# -fsanitize=fuzzer,address,undefined); see README.md. Each CTest test runs one harness for
# DSERVO_FUZZ_SECONDS on its seed corpus (corpus/<harness>/, in the repository) and a work
# corpus in the build tree; tests/fuzz/run-long.sh runs them long.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(STATUS "tests/fuzz: skipped (libFuzzer needs clang: cmake --preset fuzz)")
  return()
endif()
set(DSERVO_FUZZ_SECONDS 20 CACHE STRING "Seconds each fuzz harness runs in its CTest test")
set(DSERVO_FUZZ_CORPUS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/corpus CACHE INTERNAL "")
add_custom_target(dservo_fuzzers)

# dservo_add_fuzzer(NAME SOURCES ... [LIBS ...] [ARGS ...]): one libFuzzer harness, its seed
# corpus corpus/NAME/, and its CTest test fuzz.NAME. ARGS go to the harness (e.g. -max_len=).
function(dservo_add_fuzzer name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS;ARGS" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE DSERVO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(${name} PRIVATE ${F_LIBS} dservo_protocol dservo_warnings)  # Frame in fuzz_support
  add_dependencies(dservo_fuzzers ${name})
  string(JOIN " " args_line ${F_ARGS})
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/${name}.args "${args_line}\n")  # for run-long.sh
  add_test(NAME fuzz.${name}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-short.sh $<TARGET_FILE:${name}>
                   ${DSERVO_FUZZ_CORPUS_DIR}/${name} ${CMAKE_CURRENT_BINARY_DIR}/work/${name}
                   ${DSERVO_FUZZ_SECONDS} ${F_ARGS})
  math(EXPR timeout "${DSERVO_FUZZ_SECONDS} + 120")
  set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT ${timeout})
endfunction()

set(frame_args -max_len=64)
dservo_add_fuzzer(fuzz_nmt SOURCES nmt_fuzz.cpp LIBS dservo_protocol ARGS ${frame_args})
dservo_add_fuzzer(fuzz_emcy SOURCES emcy_fuzz.cpp LIBS dservo_protocol ARGS ${frame_args})
dservo_add_fuzzer(fuzz_sdo SOURCES sdo_fuzz.cpp LIBS dservo_protocol ARGS -max_len=256)
dservo_add_fuzzer(fuzz_cyclic SOURCES cyclic_fuzz.cpp LIBS dservo_protocol ARGS -max_len=512)
dservo_add_fuzzer(fuzz_cia402 SOURCES cia402_fuzz.cpp LIBS dservo_protocol ARGS -max_len=512)
dservo_add_fuzzer(fuzz_servo SOURCES servo_fuzz.cpp LIBS dservo_control ARGS -max_len=1024)
set(text_args -max_len=4096 -dict=${CMAKE_CURRENT_SOURCE_DIR}/yaml.dict)
if(TARGET dservo_fw_config)
  dservo_add_fuzzer(fuzz_fw_config SOURCES fw_config_fuzz.cpp LIBS dservo_fw_config ARGS ${text_args})
  dservo_add_fuzzer(fuzz_ff_table SOURCES ff_table_fuzz.cpp LIBS dservo_fw_config ARGS -max_len=2048)
endif()
if(TARGET dservo_scenario)
  dservo_add_fuzzer(fuzz_scenario SOURCES scenario_fuzz.cpp LIBS dservo_scenario ARGS ${text_args})
endif()
if(TARGET dservo_supervisor)
  dservo_add_fuzzer(fuzz_stream_file SOURCES stream_file_fuzz.cpp LIBS dservo_supervisor ARGS -max_len=2048)
endif()
if(TARGET dservo_sim)
  dservo_add_fuzzer(fuzz_model SOURCES model_fuzz.cpp LIBS dservo_sim ARGS ${text_args})
endif()

# Stateful harnesses: a joint controller and its drive in a closed loop under a scripted bus
# (every scalar set), and the system bus's set-point stream.
dservo_add_fuzzer(fuzz_stream SOURCES stream_fuzz.cpp LIBS dservo_protocol ARGS -max_len=2048)
if(TARGET dservo_sim_drive AND TARGET dservo_joint)
  dservo_add_fuzzer(fuzz_joint_drive SOURCES joint_drive_fuzz.cpp LIBS dservo_joint dservo_sim_drive
                    ARGS -max_len=4096)
endif()
if(TARGET dservo_joint)
  dservo_add_fuzzer(fuzz_command_port SOURCES command_port_fuzz.cpp LIBS dservo_joint ARGS -max_len=4096)
endif()
dservo_add_fuzzer(fuzz_system_frames SOURCES system_frames_fuzz.cpp LIBS dservo_protocol ARGS -max_len=512)
