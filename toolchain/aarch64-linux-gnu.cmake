# 64-bit Arm Linux joint-controller boards (Cortex-A53/A55/A72 class) with SocketCAN.
# Debian packages g++-aarch64-linux-gnu, qemu-user-static; cmake --preset aarch64.
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(DSERVO_TRIPLET aarch64-linux-gnu)
set(DSERVO_QEMU_USER qemu-aarch64-static)
set(DSERVO_BOARD_FLAGS "")
include(${CMAKE_CURRENT_LIST_DIR}/linux-board.cmake)
