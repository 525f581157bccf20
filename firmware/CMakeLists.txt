# Each part of the firmware is its own library; the layering (which part may include which) is
# in README.md, "Architecture", "Layers".
foreach(part control trajectory protocol buslink joint app)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    if(DSERVO_CONTROL_ONLY AND NOT part MATCHES "^(control|trajectory)$")
      continue()
    endif()
    if(part STREQUAL "app" AND NOT DSERVO_FIRMWARE_APP)
      continue()
    endif()
    add_subdirectory(${part})
  endif()
endforeach()
