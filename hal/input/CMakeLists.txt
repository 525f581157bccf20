# The rules every reader of a user's file shares (header only): reading a file with an error
# that names it, quoting untrusted text, and strict YAML (no duplicate or complex keys).
find_package(yaml-cpp REQUIRED)
add_library(dservo_input INTERFACE)
target_include_directories(dservo_input INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dservo_input INTERFACE yaml-cpp)
