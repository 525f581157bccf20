# `dservo`: the user's command-line front end (subcommands in their own files).
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
find_package(yaml-cpp REQUIRED)
# The scenario reader on its own, for `dservo` and for its fuzz harness (tests/fuzz).
add_library(dservo_scenario STATIC scenario.cpp scenario_faults.cpp)
target_include_directories(dservo_scenario PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dservo_scenario PUBLIC dservo_sim dservo_fw_config
                      PRIVATE dservo_trajectory dservo_input dservo_protocol dservo_hal_loopback fmt::fmt yaml-cpp dservo_warnings)
# The parameter grid of `dservo sweep` (unit-tested on its own, tests/tools).
add_library(dservo_sweep STATIC sweep.cpp)
target_include_directories(dservo_sweep PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dservo_sweep PUBLIC dservo_scenario yaml-cpp PRIVATE fmt::fmt dservo_warnings)
add_executable(dservo main.cpp design_cmd.cpp plan_cmd.cpp run_cmd.cpp run_results.cpp run_outcome.cpp run_format.cpp
                      plot_cmd.cpp sweep_cmd.cpp fwconfig.cpp process.cpp engine_inproc.cpp supervise_cmd.cpp)
target_link_libraries(dservo PRIVATE dservo_supervisor_model dservo_scenario dservo_sweep dservo_fw_config dservo_control dservo_trajectory dservo_sim
                                     dservo_hal dservo_protocol dservo_supervisor dservo_buslink_hal dservo_sim_bus dservo_sim_core dservo_fw_runtime CLI11::CLI11
                                     nlohmann_json::nlohmann_json fmt::fmt yaml-cpp dservo_warnings)
# The in-process engine records a run with the simulator's own Recorder (host_sim/drive/src).
target_include_directories(dservo PRIVATE ${PROJECT_SOURCE_DIR}/host_sim/drive/src)
target_compile_definitions(dservo PRIVATE DSERVO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# `dservo run` starts these: build them with it.
foreach(prog dservo-sim dservo-fw dservo-canbus)
  if(TARGET ${prog})
    add_dependencies(dservo ${prog})
  endif()
endforeach()
