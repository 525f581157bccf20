# yaml-cpp for a Linux board build: the static archive and headers of Debian's
# libyaml-cpp-dev for the target architecture, unpacked under DSERVO_BOARD_LIBS by
# toolchain/board-libs.sh (Debian's own package config names the shared library).
set(_dservo_yaml_root "${DSERVO_BOARD_LIBS}/usr")
set(_dservo_yaml_lib "${_dservo_yaml_root}/lib/${DSERVO_TRIPLET}/libyaml-cpp.a")
if(NOT EXISTS "${_dservo_yaml_lib}")
  set(yaml-cpp_FOUND FALSE)
  set(yaml-cpp_NOT_FOUND_MESSAGE
      "${_dservo_yaml_lib} is missing: run toolchain/board-libs.sh ${DSERVO_TRIPLET}")
  return()
endif()
if(NOT TARGET yaml-cpp)
  add_library(yaml-cpp STATIC IMPORTED)
  set_target_properties(yaml-cpp PROPERTIES
    IMPORTED_LOCATION "${_dservo_yaml_lib}"
    INTERFACE_INCLUDE_DIRECTORIES "${_dservo_yaml_root}/include")
endif()
set(YAML_CPP_LIBRARIES yaml-cpp)
set(yaml-cpp_FOUND TRUE)
