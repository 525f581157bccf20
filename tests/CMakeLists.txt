if(CMAKE_CROSSCOMPILING)
  # No cross GoogleTest package in Debian: build Debian's packaged source for the target.
  set(DSERVO_GTEST_SOURCE /usr/src/googletest CACHE PATH "GoogleTest source (package googletest)")
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  add_subdirectory(${DSERVO_GTEST_SOURCE} ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
  if(NOT TARGET GTest::gtest_main)
    add_library(GTest::gtest_main ALIAS gtest_main)
  endif()
else()
  find_package(GTest REQUIRED)
endif()
include(GoogleTest)

# dservo_add_test(NAME LABEL SOURCES... [LIBS ...]): one GoogleTest binary whose tests are
# registered one by one in CTest under the given tier label (unit, sim, integration, vm).
function(dservo_add_test name label)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main dservo_warnings)
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} TIMEOUT ${T_TIMEOUT}
                       DISCOVERY_TIMEOUT 60)
endfunction()

set(DSERVO_TEST_DIRS "support;control;trajectory;tools;closed_loop;e2e;sim;protocol;hal;joint;integration;drive;vm;bench"
    CACHE STRING "Test folders to build (all by default)")
foreach(dir ${DSERVO_TEST_DIRS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
