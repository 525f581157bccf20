# `dservo`: the user's command-line front end (subcommands in their own files).
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
add_executable(dservo main.cpp design_cmd.cpp)
target_link_libraries(dservo PRIVATE dservo_control CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt
                                     dservo_warnings)
