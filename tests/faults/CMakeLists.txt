# The fault tier (label `faults`): one test per row of the fault matrix that waits for no
# feature, each `tools/fault_matrix.py --row NAME` (the row's bounds: detection, reaction,
# excursion and drift from plant.csv; `tools/fault_matrix.py --list`). A row that waits for a
# feature (its `needs`) is run and shown by `tools/fault_matrix.py` without --row, and becomes a
# test here once its `needs` is removed.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
set(_matrix ${CMAKE_SOURCE_DIR}/tools/fault_matrix.py)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_matrix})
execute_process(COMMAND ${Python3_EXECUTABLE} ${_matrix} --tier-rows OUTPUT_VARIABLE _rows
                RESULT_VARIABLE _rc OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT _rc EQUAL 0)
  message(FATAL_ERROR "tools/fault_matrix.py --tier-rows failed (${_rc})")
endif()
string(REPLACE "\n" ";" _rows "${_rows}")
foreach(row ${_rows})
  add_test(NAME faults.${row}
           COMMAND ${Python3_EXECUTABLE} ${_matrix} --build ${CMAKE_BINARY_DIR} --row ${row}
                   --out ${CMAKE_CURRENT_BINARY_DIR}/runs)
  # One at a time: the wall-clock bounds (a kill noticed within 1 s, a lost cycle closed at its
  # deadline) are about the run, not about the tier's own runs competing for 2 cores.
  set_tests_properties(faults.${row} PROPERTIES LABELS faults TIMEOUT 300 RESOURCE_LOCK dservo_fault_tier)
endforeach()
