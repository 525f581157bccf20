# 32-bit Arm Linux joint-controller boards (ARMv7-A with VFPv3-D16 or better, hard-float ABI:
# Cortex-A7/A8/A9 class) with SocketCAN. Debian packages g++-arm-linux-gnueabihf,
# qemu-user-static; cmake --preset armhf. Debian's armhf baseline: -march=armv7-a -mfpu=vfpv3-d16
# -mthumb (the compiler's defaults, kept).
set(CMAKE_SYSTEM_PROCESSOR armv7l)
set(DSERVO_TRIPLET arm-linux-gnueabihf)
set(DSERVO_QEMU_USER qemu-arm-static)
# -Wno-psabi: GCC notes on every std::vector<T>::iterator parameter that its passing changed in
# GCC 7.1; only code built with older compilers could mind, and none is linked here.
set(DSERVO_BOARD_FLAGS "-Wno-psabi")
include(${CMAKE_CURRENT_LIST_DIR}/linux-board.cmake)
