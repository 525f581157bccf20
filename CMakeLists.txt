cmake_minimum_required(VERSION 3.25)
project(dservo VERSION 0.1.0 LANGUAGES C CXX)

# What to build. A board build (toolchain/*.cmake) turns the host parts off: it compiles
# exactly what belongs on the board.
option(DSERVO_HOST "Build the host parts: simulator, tools, tests, benchmarks" ON)
option(DSERVO_FIRMWARE_APP "Build the dservo-fw application (needs a POSIX OS)" ON)
option(DSERVO_CONTROL_ONLY "Build only the freestanding control core (microcontroller targets)" OFF)
option(DSERVO_BENCH "Build the benchmarks (needs Google Benchmark)" ON)
option(DSERVO_VM_TESTS "Register the tests that boot a qemu guest with real vcan" ON)
# A board build (DSERVO_HOST=OFF) may still build the unit tests of the parts that run on the
# board (control, trajectory, protocol, buslink, joint, hal) and run them under
# CMAKE_CROSSCOMPILING_EMULATOR.
option(DSERVO_BOARD_TESTS "Board build: the board's unit tests (GoogleTest built from source)" OFF)
# The Cortex-M4F build (DSERVO_CONTROL_ONLY) may add the bare-metal conformance program of
# tests/m4 (the host build runs it under qemu-system-arm).
option(DSERVO_M4_TESTS "Control-only build: the bare-metal conformance program (tests/m4)" OFF)

set(CMAKE_CXX_STANDARD 17 CACHE STRING "C++ standard of the firmware")
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# Strict warnings for every target of the project (README.md, "Architecture", "Layers").
add_library(dservo_warnings INTERFACE)
target_compile_options(dservo_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion -Wdouble-promotion
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wnull-dereference -Werror)

# The freestanding rules of firmware/control and firmware/protocol: no exceptions, no RTTI.
add_library(dservo_freestanding INTERFACE)
target_compile_options(dservo_freestanding INTERFACE
  $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti>)

set(DSERVO_SANITIZE "" CACHE STRING "Sanitizers, e.g. address,undefined or thread")
if(DSERVO_SANITIZE)
  add_compile_options(-fsanitize=${DSERVO_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${DSERVO_SANITIZE})
  # GCC 12 with -fsanitize=address at -O1 warns falsely that std::regex's NFA states
  # (libstdc++'s regex_automaton.h) may be used uninitialized (GCC bug 105616); the warning
  # stays an error in every other build.
  add_compile_options($<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  if(DSERVO_SANITIZE MATCHES "address")
    # Under AddressSanitizer Eigen stops relying on malloc's 16-byte alignment and over-aligns
    # its heap blocks by hand (an offset stored before each block), while Debian's libkdl was
    # built with plain malloc: a KDL object built in the library and destroyed by an inline
    # destructor of ours is freed at the wrong address (heap-buffer-overflow in
    # Eigen::internal::handmade_aligned_free). Keep Eigen's ordinary glibc choice, as in every
    # other build and in libkdl; its eigen_assert (asan is a Debug build) checks that every
    # block malloc returns is 16-byte aligned.
    add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
  endif()
endif()

if(DSERVO_HOST OR DSERVO_BOARD_TESTS)
  enable_testing()
endif()

if(NOT DSERVO_CONTROL_ONLY)
  # hal/input: the rules every reader of a user's file shares (firmware/app, host_sim, tools).
  add_subdirectory(hal/input)
endif()
add_subdirectory(firmware)
if(NOT DSERVO_CONTROL_ONLY)
  add_subdirectory(hal)
endif()
if(DSERVO_HOST)
  add_subdirectory(host_sim)
  add_subdirectory(tools)
  add_subdirectory(tests)
elseif(DSERVO_BOARD_TESTS)
  # Only the test folders that need neither host_sim nor the host tools.
  set(DSERVO_TEST_DIRS "control;trajectory;protocol;buslink;hal;joint")
  add_subdirectory(tests)
elseif(DSERVO_CONTROL_ONLY AND DSERVO_M4_TESTS)
  add_subdirectory(tests/m4)
endif()

# The firmware of a Linux board (toolchain/linux-board.cmake): linked statically, and every
# build prints what was linked: its size and its dynamic dependencies (none when static).
if(TARGET dservo-fw AND CMAKE_CROSSCOMPILING)
  option(DSERVO_STATIC_FIRMWARE "Link dservo-fw statically" ON)
  if(DSERVO_STATIC_FIRMWARE)
    target_link_options(dservo-fw PRIVATE -static)
  endif()
  find_program(DSERVO_FILE_TOOL file)
  set(_report COMMAND ${CMAKE_SIZE} $<TARGET_FILE:dservo-fw>)
  if(DSERVO_FILE_TOOL)
    list(APPEND _report COMMAND ${DSERVO_FILE_TOOL} -b $<TARGET_FILE:dservo-fw>)
  endif()
  if(CMAKE_READELF)
    list(APPEND _report COMMAND ${CMAKE_COMMAND} -E echo "dynamic section (empty when static):"
         COMMAND ${CMAKE_READELF} -d $<TARGET_FILE:dservo-fw>)
  endif()
  add_custom_target(dservo_fw_report ALL ${_report} DEPENDS dservo-fw
                    COMMENT "dservo-fw for ${CMAKE_SYSTEM_PROCESSOR}: size and dependencies" VERBATIM)
endif()
