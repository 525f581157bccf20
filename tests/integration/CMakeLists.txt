# Integration tests: processes talking over a bus. Each area adds a fragment (*.cmake).
file(GLOB integration_fragments CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${integration_fragments})
  include(${f})
endforeach()
