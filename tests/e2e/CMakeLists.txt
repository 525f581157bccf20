find_package(nlohmann_json REQUIRED)
dservo_add_test(e2e_tests integration SOURCES run_e2e_test.cpp LIBS nlohmann_json::nlohmann_json TIMEOUT 600)
target_compile_definitions(e2e_tests PRIVATE DSERVO_TOOL="$<TARGET_FILE:dservo>" DSERVO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_include_directories(e2e_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
add_dependencies(e2e_tests dservo)
# Serial: real-time runs (a test beside them thins their deadlines) and runs at SCHED_FIFO
# (they take the CPUs from any test beside them).
dservo_add_test(realtime_e2e_tests integration SOURCES realtime_e2e_test.cpp LIBS nlohmann_json::nlohmann_json SERIAL)
target_compile_definitions(realtime_e2e_tests PRIVATE DSERVO_TOOL="$<TARGET_FILE:dservo>" DSERVO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_include_directories(realtime_e2e_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
add_dependencies(realtime_e2e_tests dservo)

# tools/lockstep_outputs.py on this build: two recordings agree, a changed one does not.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME LockstepOutputsOfTwoRunsAgreeAndAChangeIsReported
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/lockstep_outputs_check.py
                 ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/lockstep-outputs)
set_tests_properties(LockstepOutputsOfTwoRunsAgreeAndAChangeIsReported PROPERTIES
                     LABELS integration TIMEOUT 600)

# Every shipped scenario in lockstep: no supervision trips (firmware/joint's motion supervisor).
dservo_add_test(no_false_trip_tests integration SOURCES no_false_trip_test.cpp
                LIBS nlohmann_json::nlohmann_json TIMEOUT 600)
target_compile_definitions(no_false_trip_tests PRIVATE DSERVO_TOOL="$<TARGET_FILE:dservo>"
                           DSERVO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_include_directories(no_false_trip_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
add_dependencies(no_false_trip_tests dservo)

# `dservo run --engine inproc` against the process engine, every shipped scenario and every
# fault scenario of the fault tier (the simulator's injections): the same telemetry, plant and
# firmware CSVs byte for byte, the same bus log from the first SYNC. A scenario the in-process
# engine refuses (bus faults) is reported as skipped.
file(GLOB _engine_scenarios ${PROJECT_SOURCE_DIR}/host_sim/scenarios/*.yaml)
file(GLOB _engine_fault_scenarios ${PROJECT_SOURCE_DIR}/tests/faults/scenarios/*.yaml)
foreach(path ${_engine_scenarios} ${_engine_fault_scenarios})
  get_filename_component(scen ${path} NAME_WE)
  set(name EnginesAgreeBitForBit.${scen})
  if(path IN_LIST _engine_fault_scenarios)
    set(name EnginesAgreeBitForBit.faults.${scen})
  endif()
  add_test(NAME ${name}
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/engines_agree.py
                   --dservo $<TARGET_FILE:dservo> --scenario ${path}
                   --work ${CMAKE_CURRENT_BINARY_DIR}/engines/${name})
  set_tests_properties(${name} PROPERTIES LABELS integration TIMEOUT 900 SKIP_RETURN_CODE 77)
endforeach()

# `dservo sweep` against `dservo run` of each run's own scenario file.
dservo_add_test(sweep_e2e_tests integration SOURCES sweep_e2e_test.cpp LIBS nlohmann_json::nlohmann_json TIMEOUT 300)
target_compile_definitions(sweep_e2e_tests PRIVATE DSERVO_TOOL="$<TARGET_FILE:dservo>" DSERVO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_include_directories(sweep_e2e_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
add_dependencies(sweep_e2e_tests dservo)

# Three commanded joints of the PUMA 560 with the simulator and `dservo move` as the supervisor,
# in real time on the loopback bus: one start cycle, one end cycle, the plant at the targets.
dservo_add_test(commanded_arm_tests integration SOURCES commanded_arm_test.cpp LIBS nlohmann_json::nlohmann_json TIMEOUT 300 SERIAL)
target_compile_definitions(commanded_arm_tests PRIVATE DSERVO_TOOL="$<TARGET_FILE:dservo>"
                           DSERVO_SIM="$<TARGET_FILE:dservo-sim>" DSERVO_FW="$<TARGET_FILE:dservo-fw>"
                           DSERVO_CANBUS="$<TARGET_FILE:dservo-canbus>" DSERVO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_include_directories(commanded_arm_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
add_dependencies(commanded_arm_tests dservo dservo-sim dservo-fw dservo-canbus)
