# dservo_protocol: the CAN protocol of the drives (CiA 301 subset, CiA 402 profile, E2E).
# Freestanding C++17: no heap, no exceptions, no RTTI, no I/O; includes nothing of the project.
add_library(dservo_protocol STATIC
  src/bus_load.cpp
  src/cia402.cpp
  src/controller_od.cpp
  src/cyclic.cpp
  src/e2e.cpp
  src/emcy.cpp
  src/nmt.cpp
  src/object_dictionary.cpp
  src/sdo.cpp
  src/servo_command.cpp
  src/stream.cpp
  src/system.cpp)
add_library(dservo::protocol ALIAS dservo_protocol)
target_include_directories(dservo_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dservo_protocol PUBLIC cxx_std_17)
# Warnings apply to this library's own sources only; users link their own warning set.
target_link_libraries(dservo_protocol PRIVATE dservo_warnings dservo_freestanding)

# The DBC description of every frame; tools and tests find it through this property.
set_property(TARGET dservo_protocol PROPERTY DSERVO_DBC_FILE
             ${CMAKE_CURRENT_SOURCE_DIR}/dservo.dbc)
set(DSERVO_PROTOCOL_DBC ${CMAKE_CURRENT_SOURCE_DIR}/dservo.dbc CACHE INTERNAL
    "DBC file of the dservo drive protocol")
