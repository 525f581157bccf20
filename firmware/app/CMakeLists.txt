# dservo-fw: one joint's firmware process (config, bus, timer or SYNC lockstep, real-time set-up,
# telemetry, summary). dservo_fw_config is its configuration reader, shared with the tests.
find_package(yaml-cpp REQUIRED)
add_library(dservo_fw_config STATIC src/config.cpp)
target_include_directories(dservo_fw_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(dservo_fw_config PUBLIC dservo_joint PRIVATE yaml-cpp dservo_input dservo_warnings)

add_executable(dservo-fw src/main.cpp src/alloc_count.cpp)
target_link_libraries(dservo-fw PRIVATE dservo_fw_config dservo_joint dservo_hal dservo_warnings)
install(TARGETS dservo-fw RUNTIME DESTINATION bin)
