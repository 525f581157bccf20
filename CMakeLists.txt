cmake_minimum_required(VERSION 3.25)
project(dservo VERSION 0.1.0 LANGUAGES C CXX)

# What to build. A board build (toolchain/*.cmake) turns the host parts off: it compiles
# exactly what belongs on the board.
option(DSERVO_HOST "Build the host parts: simulator, tools, tests, benchmarks" ON)
option(DSERVO_FIRMWARE_APP "Build the dservo-fw application (needs a POSIX OS)" ON)
option(DSERVO_CONTROL_ONLY "Build only the freestanding control core (microcontroller targets)" OFF)
option(DSERVO_BENCH "Build the benchmarks (needs Google Benchmark)" ON)
option(DSERVO_VM_TESTS "Register the tests that boot a qemu guest with real vcan" ON)

set(CMAKE_CXX_STANDARD 17 CACHE STRING "C++ standard of the firmware")
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# Strict warnings for every target of the project (DESIGN.md, convention 11).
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
endif()

if(DSERVO_HOST)
  enable_testing()
endif()

add_subdirectory(firmware)
if(NOT DSERVO_CONTROL_ONLY)
  add_subdirectory(hal)
endif()
if(DSERVO_HOST)
  add_subdirectory(host_sim)
  add_subdirectory(tools)
  add_subdirectory(tests)
endif()
