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
# SERIAL: the test runs alone (a real-time test of several processes: a test beside it on this
# 2-core machine would only thin its margins).
function(dservo_add_test name label)
  cmake_parse_arguments(T "SERIAL" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main dservo_warnings)
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  set(serial FALSE)
  if(T_SERIAL)
    set(serial TRUE)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} TIMEOUT ${T_TIMEOUT} RUN_SERIAL ${serial}
                       DISCOVERY_TIMEOUT 60)
endfunction()

set(DSERVO_TEST_DIRS "support;control;trajectory;tools;closed_loop;e2e;faults;sim;protocol;buslink;hal;joint;integration;drive;vm;bench;fuzz"
    CACHE STRING "Test folders to build (all by default)")
# buslink's tests go with the protocol's (a build folder configured before they existed keeps
# its cached list).
if("protocol" IN_LIST DSERVO_TEST_DIRS AND NOT "buslink" IN_LIST DSERVO_TEST_DIRS)
  list(APPEND DSERVO_TEST_DIRS buslink)
endif()
# The fault tier goes with the end-to-end tests (the same for a cached list).
if("e2e" IN_LIST DSERVO_TEST_DIRS AND NOT "faults" IN_LIST DSERVO_TEST_DIRS)
  list(APPEND DSERVO_TEST_DIRS faults)
endif()
foreach(dir ${DSERVO_TEST_DIRS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# Cross tests (tests/m4, tests/boards): the Cortex-M4F and the Linux boards' builds of this
# source tree (ExternalProject, under cross/ of this build) run under qemu against the host.
# Off by default, so that a host build stays what it was (tools/check.sh turns it on); ON with a
# tool missing is an error. DSERVO_CROSS_BOARDS: the Linux boards of tests/boards.
find_program(DSERVO_ARM_NONE_EABI_GXX arm-none-eabi-g++)
find_program(DSERVO_QEMU_SYSTEM_ARM qemu-system-arm)
find_program(DSERVO_AARCH64_GXX aarch64-linux-gnu-g++)
find_program(DSERVO_ARMHF_GXX arm-linux-gnueabihf-g++)
find_program(DSERVO_QEMU_AARCH64 qemu-aarch64-static)
find_program(DSERVO_QEMU_ARM qemu-arm-static)
set(_cross_missing "")
foreach(v DSERVO_ARM_NONE_EABI_GXX DSERVO_QEMU_SYSTEM_ARM DSERVO_AARCH64_GXX DSERVO_ARMHF_GXX
          DSERVO_QEMU_AARCH64 DSERVO_QEMU_ARM)
  if(NOT ${v})
    list(APPEND _cross_missing ${v})
  endif()
endforeach()
foreach(t aarch64-linux-gnu arm-linux-gnueabihf)
  if(NOT EXISTS ${PROJECT_SOURCE_DIR}/build/board-libs/${t}/usr/lib/${t}/libyaml-cpp.a OR
     NOT EXISTS ${PROJECT_SOURCE_DIR}/build/board-libs/${t}/usr/include/nlohmann/json.hpp)
    list(APPEND _cross_missing "build/board-libs/${t} (toolchain/board-libs.sh)")
  endif()
endforeach()
option(DSERVO_CROSS_TESTS "Cortex-M4F and Linux-board builds run under qemu against the host" OFF)
set(DSERVO_CROSS_BOARDS "aarch64-linux-gnu;arm-linux-gnueabihf" CACHE STRING
    "Linux boards whose dservo-fw tests/boards runs against the host's simulator")
if(DSERVO_CROSS_TESTS)
  if(_cross_missing)
    message(FATAL_ERROR "DSERVO_CROSS_TESTS=ON but missing: ${_cross_missing} "
                        "(tools/install-deps.sh --all; toolchain/board-libs.sh)")
  endif()
  add_subdirectory(m4)
  add_subdirectory(boards)
endif()
