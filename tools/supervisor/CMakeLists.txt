# dservo_supervisor: the bus master of the commandable joints, with no I/O (the terminal
# commands of `dservo` and the tests step it on a bus).
add_library(dservo_supervisor STATIC src/supervisor_core.cpp src/stream_file.cpp)
target_include_directories(dservo_supervisor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(dservo_supervisor PUBLIC cxx_std_17)
target_link_libraries(dservo_supervisor PUBLIC dservo_protocol PRIVATE dservo_joint dservo_input dservo_warnings)

# The online model-based feedforward of a stream (host_sim's dynamics of the arm model).
if(TARGET dservo_sim)
  add_library(dservo_supervisor_model STATIC src/model_feedforward.cpp)
  target_link_libraries(dservo_supervisor_model PUBLIC dservo_supervisor dservo_sim PRIVATE dservo_warnings)
endif()
