# Host-side plant simulator: robot models as data, Eigen dynamics, motors/amplifiers/encoders,
# RK4 integrator (library dservo_sim), and the dservo-sim command-line tool (app/).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)

set(dservo_sim_sources
  src/model.cpp
  src/dynamics.cpp
  src/aba.cpp
  src/design.cpp
  src/plant.cpp)

# The articulated-body algorithm is the plant step's hot path: -O3 in optimised builds (GCC
# 12 then inlines and unrolls its small fixed-size loops; 19 % fewer instructions than -O2,
# callgrind; results unchanged within the 1e-9 agreement, no fast-math).
set_source_files_properties(src/aba.cpp PROPERTIES
  COMPILE_OPTIONS "$<$<CONFIG:RelWithDebInfo,Release>:-O3>")

add_library(dservo_sim STATIC ${dservo_sim_sources})
target_include_directories(dservo_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dservo_sim PUBLIC Eigen3::Eigen PRIVATE yaml-cpp dservo_input dservo_warnings)

# The same library built with EIGEN_RUNTIME_NO_MALLOC, for the test that the step allocates
# nothing (the macro must be the same in every translation unit that instantiates Eigen).
add_library(dservo_sim_nomalloc STATIC EXCLUDE_FROM_ALL ${dservo_sim_sources})
target_include_directories(dservo_sim_nomalloc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(dservo_sim_nomalloc PUBLIC EIGEN_RUNTIME_NO_MALLOC)
target_link_libraries(dservo_sim_nomalloc PUBLIC Eigen3::Eigen PRIVATE yaml-cpp dservo_input dservo_warnings)

# Directory of the shipped model files, for tests and tools.
set(DSERVO_SIM_MODELS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/models CACHE INTERNAL "")

# The emulated CiA 402 drive amplifiers (one DriveNode per joint) and the routing of the
# controllers' frames to them: pure protocol logic, no I/O.
add_library(dservo_sim_drive STATIC drive/src/drive_node.cpp drive/src/router.cpp)
target_include_directories(dservo_sim_drive PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/drive/include)
target_link_libraries(dservo_sim_drive PUBLIC dservo_protocol dservo_buslink PRIVATE dservo_warnings)

# The simulator's cycle logic without I/O (SimCore: plant + drives + the bus contract), for the
# bus process and for an in-process engine.
add_library(dservo_sim_core STATIC drive/src/sim_core.cpp drive/src/sim_fault.cpp
            drive/src/injected_frame.cpp)
target_link_libraries(dservo_sim_core PUBLIC dservo_sim dservo_sim_drive PRIVATE dservo_warnings)

# The bus process (`dservo-sim run`): SimCore over a hal bus, lockstep or real time, with its
# recorder (telemetry, candump log, bus load) and the summary.
add_library(dservo_sim_bus STATIC
  drive/src/bus_run.cpp
  drive/src/run_outputs.cpp
  drive/src/recorder.cpp
  drive/src/sim_port.cpp
  drive/src/schedule.cpp
  drive/src/lockstep_scheduler.cpp
  drive/src/realtime_scheduler.cpp)
target_include_directories(dservo_sim_bus PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/drive/include)
target_link_libraries(dservo_sim_bus PUBLIC dservo_sim_core dservo_buslink_hal dservo_hal
                      PRIVATE fmt::fmt nlohmann_json::nlohmann_json dservo_warnings)

add_library(dservo_sim_cli STATIC app/cmd_dynamics.cpp app/cmd_drives.cpp app/cmd_run.cpp
            app/cli_common.cpp)
target_include_directories(dservo_sim_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/app)
target_link_libraries(dservo_sim_cli PUBLIC dservo_sim dservo_sim_bus CLI11::CLI11
                      nlohmann_json::nlohmann_json fmt::fmt PRIVATE dservo_warnings)

add_executable(dservo-sim app/main.cpp)
target_link_libraries(dservo-sim PRIVATE dservo_sim_cli dservo_warnings)
