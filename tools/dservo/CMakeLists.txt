# `dservo`: the user's command-line front end (subcommands in their own files).
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
find_package(yaml-cpp REQUIRED)
add_executable(dservo main.cpp design_cmd.cpp plan_cmd.cpp scenario.cpp)
target_link_libraries(dservo PRIVATE dservo_control dservo_trajectory dservo_sim CLI11::CLI11
                                     nlohmann_json::nlohmann_json fmt::fmt yaml-cpp dservo_warnings)
