# Unit tests of firmware/protocol (label: unit).
dservo_add_test(dservo_protocol_tests unit
  SOURCES
    e2e_test.cpp
    cyclic_test.cpp
    cia402_test.cpp
    nmt_test.cpp
    sdo_emcy_test.cpp
    bus_load_test.cpp
    dbc_test.cpp
    scenario_test.cpp
    system_test.cpp
    stream_test.cpp
    controller_od_test.cpp
    eds_test.cpp
    round_trip_test.cpp
  LIBS dservo_protocol)
target_compile_definitions(dservo_protocol_tests PRIVATE
  DSERVO_PROTOCOL_DBC_PATH="${PROJECT_SOURCE_DIR}/firmware/protocol/dservo.dbc"
  DSERVO_PROTOCOL_EDS_PATH="${PROJECT_SOURCE_DIR}/firmware/protocol/dservo-joint.eds")

# Prints the bus-load table of firmware/protocol/README.md from the library's own functions.
add_executable(dservo_protocol_bus_load_report bus_load_report.cpp)
target_link_libraries(dservo_protocol_bus_load_report PRIVATE dservo_protocol dservo_warnings)

# Writes the joint controller's EDS from the object dictionary in the code:
#   dservo_protocol_eds > firmware/protocol/dservo-joint.eds   (checked by eds_test.cpp)
add_executable(dservo_protocol_eds eds_gen.cpp)
target_link_libraries(dservo_protocol_eds PRIVATE dservo_protocol dservo_warnings)
