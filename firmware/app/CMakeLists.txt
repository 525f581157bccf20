# dservo-fw: one joint's firmware process (config, bus, timer or SYNC lockstep, real-time set-up,
# telemetry, summary). dservo_fw_config is its configuration reader, shared with the tests.
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
add_library(dservo_fw_config STATIC src/config.cpp src/ff_table.cpp)
target_include_directories(dservo_fw_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(dservo_fw_config PUBLIC dservo_joint PRIVATE yaml-cpp dservo_input dservo_warnings)

# Counting the heap allocations of a program: its object replaces the global operator new of
# whatever links it (an object library, so that it is always linked in).
add_library(dservo_alloc_count OBJECT src/alloc_count.cpp)
target_include_directories(dservo_alloc_count PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dservo_alloc_count PRIVATE dservo_warnings)

# One joint on a bus without a process: the lockstep and real-time runners around Joint<S>
# (headers), the telemetry writer and the summary.
add_library(dservo_fw_runtime STATIC src/telemetry_writer.cpp src/summary.cpp)
target_include_directories(dservo_fw_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dservo_fw_runtime PUBLIC dservo_joint dservo_buslink_hal dservo_hal
                      PRIVATE nlohmann_json::nlohmann_json dservo_warnings)

add_executable(dservo-fw src/main.cpp src/cli.cpp)
target_link_libraries(dservo-fw PRIVATE dservo_fw_config dservo_fw_runtime dservo_alloc_count
                      dservo_warnings)
install(TARGETS dservo-fw RUNTIME DESTINATION bin)
