#!/usr/bin/env bash
# The test command of the README: installs what is missing, builds every target and runs
# every test tier. Usage: tools/check.sh   (CI runs exactly this through .ci/run)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)

tools/install-deps.sh --all

echo "== host build (release preset)"
cmake --preset release >/dev/null
cmake --build --preset release -j"$jobs"

echo "== vm tier: prepare the qemu guest with Debian's kernel (real SocketCAN)"
tests/vm/vcan-vm.sh --setup

echo "== host tests: all tiers (unit, sim, integration, vm)"
ctest --preset release -j"$jobs"

echo "== Cortex-M4F control core (arm-none-eabi)"
cmake --preset cortex-m4f >/dev/null
cmake --build --preset cortex-m4f -j"$jobs"
cmake --build --preset cortex-m4f --target dservo_control_size
