# dservo-sim run: the emulated drives (unit) and the bus process against a stand-in controller
# (integration).
find_package(nlohmann_json 3 REQUIRED)
dservo_add_test(dservo_drive_tests unit
  SOURCES drive_node_test.cpp locked_joints_test.cpp run_outputs_test.cpp sim_core_test.cpp
          sim_fault_test.cpp brake_drive_test.cpp
  LIBS dservo_sim_drive dservo_sim_core dservo_sim_bus dservo_sim dservo_alloc_count
       nlohmann_json::nlohmann_json)
target_compile_definitions(dservo_drive_tests PRIVATE
  DSERVO_SIM_MODELS_DIR="${DSERVO_SIM_MODELS_DIR}")

# A stand-in joint controller (master side of the protocol) and the process tests.
add_executable(standin_controller standin_controller.cpp)
target_link_libraries(standin_controller PRIVATE dservo_protocol dservo_buslink_hal dservo_hal
                      dservo_warnings)

# SERIAL: one of them runs the simulator and its stand-in controller in real time at 1 kHz.
dservo_add_test(dservo_drive_integration_tests integration
  SOURCES run_process_test.cpp
  LIBS dservo_hal nlohmann_json::nlohmann_json
  TIMEOUT 120 SERIAL)
target_compile_definitions(dservo_drive_integration_tests PRIVATE
  DSERVO_CANBUS_EXE="$<TARGET_FILE:dservo-canbus>"
  DSERVO_SIM_EXE="$<TARGET_FILE:dservo-sim>"
  STANDIN_CONTROLLER_EXE="$<TARGET_FILE:standin_controller>"
  DSERVO_SIM_MODELS_DIR="${DSERVO_SIM_MODELS_DIR}")
target_include_directories(dservo_drive_integration_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
add_dependencies(dservo_drive_integration_tests dservo-canbus dservo-sim standin_controller)

# No command lag with duplicated and delayed cyclic frames: broker, simulator and dservo-fw.
dservo_add_test(dservo_lag_tests integration
  SOURCES command_lag_test.cpp
  LIBS dservo_hal nlohmann_json::nlohmann_json
  TIMEOUT 240)
target_compile_definitions(dservo_lag_tests PRIVATE
  DSERVO_CANBUS_EXE="$<TARGET_FILE:dservo-canbus>"
  DSERVO_SIM_EXE="$<TARGET_FILE:dservo-sim>"
  DSERVO_FW_EXE="$<TARGET_FILE:dservo-fw>"
  DSERVO_FW_EXAMPLES="${PROJECT_SOURCE_DIR}/firmware/app/examples"
  DSERVO_SIM_MODELS_DIR="${DSERVO_SIM_MODELS_DIR}")
target_include_directories(dservo_lag_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
add_dependencies(dservo_lag_tests dservo-canbus dservo-sim dservo-fw)
