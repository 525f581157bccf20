# The fault tier (label `faults`): one test per row of the fault matrix that the build can
# pass, each tools/fault_matrix.py --row NAME (the row's bounds: detection, reaction,
# excursion from plant.csv; tools/fault_matrix.py --list). The rows that wait for a feature
# are run and shown by tools/fault_matrix.py without --row, and join this list when it lands.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
set(DSERVO_FAULT_ROWS
    firmware-killed simulator-killed broker-killed
    velocity-limit velocity-limit-expected
    rpdo1-drop-10 firmware-stopped-1s)
foreach(row ${DSERVO_FAULT_ROWS})
  add_test(NAME faults.${row}
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tools/fault_matrix.py --build ${CMAKE_BINARY_DIR}
                   --row ${row} --out ${CMAKE_CURRENT_BINARY_DIR}/runs)
  # Every row starts processes on the loopback bus in lockstep: one at a time keeps the
  # wall-clock bounds (a kill noticed within 1 s) about the run, not about a loaded machine.
  set_tests_properties(faults.${row} PROPERTIES LABELS faults TIMEOUT 300 RESOURCE_LOCK dservo_fault_tier)
endforeach()
