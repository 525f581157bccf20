# Plant simulator tests: dynamics against Orocos KDL and analytic truth, model files, motors,
# integrator, encoder, allocation-free step. KDL is used only here and in the benchmarks.
find_package(orocos_kdl REQUIRED)

add_library(dservo_sim_test_support INTERFACE)
target_compile_definitions(dservo_sim_test_support INTERFACE
  DSERVO_SIM_MODELS_DIR="${DSERVO_SIM_MODELS_DIR}")
target_include_directories(dservo_sim_test_support SYSTEM INTERFACE ${orocos_kdl_INCLUDE_DIRS})
target_include_directories(dservo_sim_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dservo_sim_test_support INTERFACE ${orocos_kdl_LIBRARIES})

dservo_add_test(dservo_sim_dynamics_test unit
  SOURCES dynamics_kdl_test.cpp dynamics_properties_test.cpp
  LIBS dservo_sim dservo_sim_test_support)
dservo_add_test(dservo_sim_forward_dynamics_test sim
  SOURCES forward_dynamics_test.cpp
  LIBS dservo_sim dservo_sim_test_support)
dservo_add_test(dservo_sim_model_test unit
  SOURCES model_file_test.cpp
  LIBS dservo_sim dservo_sim_test_support)
dservo_add_test(dservo_sim_plant_test sim
  SOURCES plant_test.cpp
  LIBS dservo_sim dservo_sim_test_support)
dservo_add_test(dservo_sim_brake_test unit
  SOURCES brake_test.cpp
  LIBS dservo_sim dservo_sim_test_support)
dservo_add_test(dservo_sim_alloc_test unit
  SOURCES alloc_test.cpp
  LIBS dservo_sim_nomalloc dservo_sim_test_support dservo_alloc_count)
dservo_add_test(dservo_sim_cli_test unit
  SOURCES cli_test.cpp
  LIBS dservo_sim dservo_sim_test_support)
target_compile_definitions(dservo_sim_cli_test PRIVATE
  DSERVO_SIM_CLI="$<TARGET_FILE:dservo-sim>")
target_include_directories(dservo_sim_cli_test PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
add_dependencies(dservo_sim_cli_test dservo-sim)
