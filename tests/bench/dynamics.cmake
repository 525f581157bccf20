# The PUMA 560's dynamics: dservo::sim::Dynamics (B + C q̇ + g; forward dynamics by the
# articulated-body algorithm and by B + LLT) against KDL's ChainDynParam and ChainFdSolver_RNE,
# and Plant::advance for several RK4 sub-step counts with their integration error (KDL only
# here and in tests/sim). Run: <build>/tests/bench/dservo_sim_dynamics_bench
find_package(orocos_kdl REQUIRED)
add_executable(dservo_sim_dynamics_bench ${CMAKE_CURRENT_LIST_DIR}/dynamics_bench.cpp)
target_include_directories(dservo_sim_dynamics_bench SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})
target_include_directories(dservo_sim_dynamics_bench PRIVATE ${CMAKE_CURRENT_LIST_DIR}/../sim)
target_compile_definitions(dservo_sim_dynamics_bench PRIVATE
  DSERVO_SIM_MODELS_DIR="${DSERVO_SIM_MODELS_DIR}")
target_link_libraries(dservo_sim_dynamics_bench PRIVATE dservo_sim benchmark::benchmark
                      ${orocos_kdl_LIBRARIES} dservo_warnings)
