# dservo_buslink: the bus contract in one place: the lockstep rules, the SYNC clock, the
# acceptance lists (pure; depends only on firmware/protocol; freestanding rules).
# dservo_buslink_hal: the thin adapter to the HAL: the one frame bridge protocol::Frame <->
# hal::CanFrame with its acceptance rule, and the filter tables.
add_library(dservo_buslink STATIC src/lockstep.cpp src/filters.cpp)
target_include_directories(dservo_buslink PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dservo_buslink PUBLIC cxx_std_17)
target_link_libraries(dservo_buslink PUBLIC dservo_protocol
                      PRIVATE dservo_warnings dservo_freestanding)

# (hal is added after firmware: the target name is resolved when the build is generated.)
add_library(dservo_buslink_hal STATIC src/frame_bridge.cpp)
target_link_libraries(dservo_buslink_hal PUBLIC dservo_buslink dservo_hal_core
                      PRIVATE dservo_warnings)
