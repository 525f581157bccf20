#!/usr/bin/env bash
# Installs the Debian 12 packages that dservo needs to build, test and run.
# Usage: tools/install-deps.sh [--all]   (as root, or with sudo available)
# Without --all it installs only what the host build and its tests need; --all adds the
# cross toolchains and emulators of the board builds and the qemu guest of the vm tier.
# The boards' own libraries are not installed here (they would replace the host's):
# toolchain/board-libs.sh unpacks them into the build tree.
set -euo pipefail

host_pkgs=(
  build-essential cmake pkg-config git
  libeigen3-dev libyaml-cpp-dev libcli11-dev libfmt-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev liborocos-kdl-dev
  can-utils iproute2 python3 python3-matplotlib python3-can valgrind rt-tests
  clang libclang-rt-14-dev llvm
)
board_pkgs=(
  gcc-arm-none-eabi libstdc++-arm-none-eabi-newlib qemu-system-arm
  g++-aarch64-linux-gnu g++-arm-linux-gnueabihf qemu-user-static
  qemu-system-x86 busybox-static cpio kmod xz-utils file
)

pkgs=("${host_pkgs[@]}")
if [[ "${1:-}" == "--all" ]]; then
  pkgs+=("${board_pkgs[@]}")
fi

missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#pkgs[@]} packages present"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  SUDO=sudo
fi
echo "install-deps: installing ${missing[*]}"
$SUDO apt-get update -q
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
