# The freestanding control core (C++17): no heap, no exceptions, no RTTI, no I/O.
# Templates in include/; src/design.cpp is the configuration-time gain design and
# src/instances.cpp instantiates the per-tick code for the three scalar sets, so the library
# has a size to report on a microcontroller.
add_library(dservo_control STATIC src/design.cpp src/instances.cpp)
target_include_directories(dservo_control PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dservo_control PUBLIC cxx_std_17)
target_link_libraries(dservo_control PRIVATE dservo_warnings dservo_freestanding)
if(CMAKE_SYSTEM_NAME STREQUAL "Generic")
  target_compile_options(dservo_control PRIVATE -ffreestanding)
endif()

if(CMAKE_SIZE)
  add_custom_target(dservo_control_size
    COMMAND ${CMAKE_SIZE} -t $<TARGET_FILE:dservo_control>
    DEPENDS dservo_control
    COMMENT "Size of the control core (${CMAKE_SYSTEM_PROCESSOR})")
endif()
