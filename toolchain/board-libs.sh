#!/usr/bin/env bash
# Unpacks the target libraries of the Linux board builds (the Debian package libyaml-cpp-dev
# of each target architecture, and the header-only nlohmann-json3-dev, architecture "all", for
# dservo-fw's summary) into build/board-libs/<triplet>, without touching the host's package
# set: a private apt state (lists and cache under build/board-libs/apt), apt-get download,
# dpkg-deb -x. Idempotent; about 10 s and 20 MB of package lists the first time.
# Usage: toolchain/board-libs.sh [aarch64-linux-gnu] [arm-linux-gnueabihf]   (default: both)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)/build/board-libs"
triplets=("$@")
((${#triplets[@]})) || triplets=(aarch64-linux-gnu arm-linux-gnueabihf)
declare -A arch=([aarch64-linux-gnu]=arm64 [arm-linux-gnueabihf]=armhf)
pkgs=(libyaml-cpp-dev)
pkgs_all=(nlohmann-json3-dev)  # architecture-independent (headers and a CMake package only)

todo=()
for t in "${triplets[@]}"; do
  [[ -n "${arch[$t]:-}" ]] || { echo "board-libs: unknown triplet $t" >&2; exit 2; }
  [[ -f "$root/$t/usr/lib/$t/libyaml-cpp.a" && -f "$root/$t/usr/include/nlohmann/json.hpp" ]] ||
    todo+=("$t")
done
if ((${#todo[@]} == 0)); then
  echo "board-libs: present in $root"
  exit 0
fi

apt_dir="$root/apt"
mkdir -p "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial" "$apt_dir/debs"
apt_opts=(-q -o "Dir::State::Lists=$apt_dir/lists" -o "Dir::Cache=$apt_dir/cache"
          -o Debug::NoLocking=1 -o APT::Sandbox::User=root -o APT::Architectures::=)
for t in "${todo[@]}"; do apt_opts+=(-o "APT::Architectures::=${arch[$t]}"); done
apt-get "${apt_opts[@]}" update >/dev/null
(cd "$apt_dir/debs" && rm -f ./*_all.deb && apt-get "${apt_opts[@]}" download "${pkgs_all[@]}" >/dev/null)
for t in "${todo[@]}"; do
  a=${arch[$t]}
  spec=()
  for p in "${pkgs[@]}"; do spec+=("$p:$a"); done
  (cd "$apt_dir/debs" && rm -f ./*_"$a".deb && apt-get "${apt_opts[@]}" download "${spec[@]}" >/dev/null)
  rm -rf "${root:?}/$t"
  mkdir -p "$root/$t"
  for deb in "$apt_dir/debs"/*_"$a".deb "$apt_dir/debs"/*_all.deb; do dpkg-deb -x "$deb" "$root/$t"; done
  echo "board-libs: $t: $(cd "$apt_dir/debs" && ls ./*_"$a".deb ./*_all.deb | xargs -n1 basename | tr '\n' ' ')"
done
