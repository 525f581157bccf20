# Shared part of the Linux board toolchains (aarch64-linux-gnu.cmake, arm-linux-gnueabihf.cmake):
# Debian's cross g++, qemu-user as the emulator of cross-built tests, and the board's own
# libraries (yaml-cpp for dservo-fw's configuration) from the target's Debian package, unpacked
# by toolchain/board-libs.sh into build/board-libs/<triplet>.
# Expects DSERVO_TRIPLET, DSERVO_QEMU_USER and DSERVO_BOARD_FLAGS from the including file.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_C_COMPILER ${DSERVO_TRIPLET}-gcc)
set(CMAKE_CXX_COMPILER ${DSERVO_TRIPLET}-g++)
set(CMAKE_SIZE ${DSERVO_TRIPLET}-size CACHE FILEPATH "size tool")
set(CMAKE_READELF ${DSERVO_TRIPLET}-readelf CACHE FILEPATH "readelf of the target")

# No binfmt handlers on CI machines: CTest (and gtest_discover_tests) run target binaries
# through qemu-user; -L gives the dynamic loader of the cross libc to binaries not linked
# statically (the test executables).
set(CMAKE_CROSSCOMPILING_EMULATOR ${DSERVO_QEMU_USER};-L;/usr/${DSERVO_TRIPLET})

# Floating point: no contraction of a*b+c into a fused multiply-add. x86-64 (the reference
# build) has no FMA at its baseline ISA, AArch64 and ARMv7 VFPv4 have one and GCC would use
# it: with -ffp-contract=off every double and float operation rounds as it does on the host,
# so the lockstep runs of the board firmware can be compared with the host's.
set(CMAKE_C_FLAGS_INIT "${DSERVO_BOARD_FLAGS} -ffp-contract=off")
set(CMAKE_CXX_FLAGS_INIT "${DSERVO_BOARD_FLAGS} -ffp-contract=off")

# The target's libraries. Headers and archives of Debian's <package>:<arch>; a native build on
# the board itself needs none of this (apt-get install libyaml-cpp-dev).
set(DSERVO_BOARD_LIBS "${CMAKE_CURRENT_LIST_DIR}/../build/board-libs/${DSERVO_TRIPLET}"
    CACHE PATH "Unpacked target packages (toolchain/board-libs.sh)")
get_filename_component(DSERVO_BOARD_LIBS "${DSERVO_BOARD_LIBS}" ABSOLUTE)
set(CMAKE_FIND_ROOT_PATH /usr/${DSERVO_TRIPLET} ${DSERVO_BOARD_LIBS})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
# yaml-cpp's own CMake package names its shared library; the board links the archive
# (toolchain/yaml-cpp/yaml-cpp-config.cmake). Eigen (header-only, used by unit tests) is the
# host's: its headers do not depend on the architecture.
set(yaml-cpp_DIR "${CMAKE_CURRENT_LIST_DIR}/yaml-cpp" CACHE PATH "yaml-cpp of the board")
set(Eigen3_DIR /usr/share/eigen3/cmake CACHE PATH "Eigen (headers only)")
