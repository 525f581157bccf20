# dservo-sim run: the emulated drives (unit) and the bus process against a stand-in controller
# (integration).
find_package(nlohmann_json 3 REQUIRED)
dservo_add_test(dservo_drive_tests unit
  SOURCES drive_node_test.cpp locked_joints_test.cpp run_outputs_test.cpp alloc_counter.cpp
  LIBS dservo_sim_drive dservo_sim_bus dservo_sim nlohmann_json::nlohmann_json)
target_compile_definitions(dservo_drive_tests PRIVATE
  DSERVO_SIM_MODELS_DIR="${DSERVO_SIM_MODELS_DIR}")
