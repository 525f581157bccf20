# Hardware abstraction layer (hal/README.md): interfaces in dservo_hal_core, one library per backend,
# and dservo_hal = interfaces + the open_bus() factory over all backends. POSIX/Linux leaves only
# under posix/, socketcan/, loopback/ (they build for any Linux target, x86 or ARM).

add_library(dservo_hal_core STATIC
  src/can.cpp
  src/periodic_timer.cpp
  src/manual_clock.cpp)
target_include_directories(dservo_hal_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dservo_hal_core PRIVATE dservo_warnings)

add_library(dservo_hal_posix STATIC
  posix/posix_clock.cpp
  posix/realtime.cpp
  posix/fd_wait.cpp)
target_link_libraries(dservo_hal_posix PUBLIC dservo_hal_core PRIVATE dservo_warnings)

add_library(dservo_hal_inproc STATIC inproc/inproc_bus.cpp)
find_package(Threads REQUIRED)
target_link_libraries(dservo_hal_inproc PUBLIC dservo_hal_core Threads::Threads
                      PRIVATE dservo_warnings)

add_library(dservo_hal_socketcan STATIC socketcan/socketcan_bus.cpp)
target_link_libraries(dservo_hal_socketcan PUBLIC dservo_hal_core PRIVATE dservo_hal_posix
                      dservo_warnings)

add_library(dservo_hal_loopback STATIC
  loopback/frame_timing.cpp
  loopback/fault_injection.cpp
  loopback/bus_model.cpp
  loopback/virtual_time.cpp
  loopback/broker.cpp
  loopback/broker_nodes.cpp
  loopback/broker_read.cpp
  loopback/broker_wall_clock.cpp
  loopback/broker_virtual_time.cpp
  loopback/broker_deliver.cpp
  loopback/node.cpp)
target_link_libraries(dservo_hal_loopback PUBLIC dservo_hal_core Threads::Threads
                      PRIVATE dservo_hal_posix dservo_warnings)

add_library(dservo_hal STATIC src/bus_factory.cpp)
target_link_libraries(dservo_hal PUBLIC dservo_hal_core dservo_hal_posix dservo_hal_inproc
                      dservo_hal_socketcan dservo_hal_loopback PRIVATE dservo_warnings)

add_executable(dservo-canbus loopback/canbus_main.cpp)
target_link_libraries(dservo-canbus PRIVATE dservo_hal_loopback dservo_warnings)
install(TARGETS dservo-canbus RUNTIME DESTINATION bin)
