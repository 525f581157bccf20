#!/usr/bin/env bash
# The test command of the README: installs what is missing, builds every target and runs
# every test tier. Usage: tools/check.sh   (CI runs exactly this through .ci/run)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)

tools/install-deps.sh --all

# The Linux boards that are cross-built and tested (toolchain/README.md): each board preset
# (unit tests under qemu-user) and, in the host build, its dservo-fw against the native
# simulator (tests/boards).
boards=(aarch64 armhf)
cross_boards="aarch64-linux-gnu;arm-linux-gnueabihf"

echo "== board libraries (Debian's libyaml-cpp-dev of each board architecture, unpacked)"
toolchain/board-libs.sh

echo "== host build (release preset; with the Cortex-M4F and board builds of tests/m4, tests/boards)"
cmake --preset release -DDSERVO_CROSS_TESTS=ON -DDSERVO_CROSS_BOARDS="$cross_boards" >/dev/null
cmake --build --preset release -j"$jobs"

echo "== vm tier: prepare the qemu guest with Debian's kernel (real SocketCAN)"
tests/vm/vcan-vm.sh --setup

echo "== host tests: all tiers (unit, sim, integration, vm)"
ctest --preset release -j"$jobs"

# The same tiers under AddressSanitizer + UndefinedBehaviorSanitizer (asan preset: every
# finding aborts the test), then each fuzz harness for a bounded time (fuzz preset, clang +
# libFuzzer; DSERVO_FUZZ_SECONDS per harness, 20 by default). Each step prints its time.
echo "== asan preset: tiers unit, sim, integration under ASan + UBSan"
t0=$SECONDS
cmake --preset asan >/dev/null
cmake --build --preset asan -j"$jobs"
ctest --preset asan -j"$jobs" -L '^(unit|sim|integration)$'
echo "asan build and tiers: $((SECONDS - t0)) s"

echo "== fuzz tier: every harness ${DSERVO_FUZZ_SECONDS:-20} s (tests/fuzz/README.md)"
t0=$SECONDS
cmake --preset fuzz -DDSERVO_FUZZ_SECONDS="${DSERVO_FUZZ_SECONDS:-20}" >/dev/null
cmake --build --preset fuzz -j"$jobs"
ctest --preset fuzz -j"$jobs"
echo "fuzz build and short runs: $((SECONDS - t0)) s"

for b in "${boards[@]}"; do
  echo "== $b board build: dservo-fw, hal and the board's unit tests under qemu-user"
  cmake --preset "$b" >/dev/null
  cmake --build --preset "$b" -j"$jobs"
  ctest --preset "$b" -j"$jobs"
done

echo "== Cortex-M4F control core (arm-none-eabi)"
cmake --preset cortex-m4f >/dev/null
cmake --build --preset cortex-m4f -j"$jobs"
cmake --build --preset cortex-m4f --target dservo_control_size
echo "== Cortex-M4F: one joint's control core in an image, and the stack of one tick"
cmake --build build/release/cross/cortex-m4f --target dservo_m4_size_report dservo_m4_stack_report
