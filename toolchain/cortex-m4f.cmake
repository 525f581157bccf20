# Cortex-M4F (ARMv7E-M with the single-precision FPU), bare metal, GNU Arm Embedded toolchain
# (Debian packages gcc-arm-none-eabi, libstdc++-arm-none-eabi-newlib).
# Builds the freestanding control core only: cmake --preset cortex-m4f.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR cortex-m4)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_SIZE arm-none-eabi-size CACHE FILEPATH "size tool")
# A bare-metal toolchain cannot link a test executable without a board's startup file.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# -ffp-contract=off: the FPv4 unit has a fused multiply-add (VFMA); without contraction every
# float operation rounds as it does in the host build, so the float control law matches the
# host's bit for bit (tests/m4). -fstack-usage / -fcallgraph-info=su: per-function frames and
# the call graph, from which tests/m4/stack_report.py gives the worst stack of one tick.
set(DSERVO_MCU_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -ffp-contract=off")
set(CMAKE_C_FLAGS_INIT "${DSERVO_MCU_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT
    "${DSERVO_MCU_FLAGS} -ffreestanding -fno-exceptions -fno-rtti -ffunction-sections -fdata-sections -fstack-usage -fcallgraph-info=su")
set(CMAKE_EXE_LINKER_FLAGS_INIT "-Wl,--gc-sections")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
