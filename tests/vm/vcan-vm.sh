#!/usr/bin/env bash
# vcan-vm.sh: run a command under a real Linux SocketCAN stack on machines whose kernel has
# none. Boots Debian's kernel in qemu-system-x86_64 (software emulation, 1 vCPU), loads can,
# can_raw and vcan, creates vcan0 (CAN FD MTU 72) and vcan1 (classic MTU 16), shares the host's
# / read-only over 9p and runs the command chrooted in it, in BUILD_DIR (shared read-write).
#
#   tests/vm/vcan-vm.sh --setup            fetch and prepare the kernel (CI runs this first)
#   tests/vm/vcan-vm.sh -r BUILD_DIR CMD [ARGS...]
#
# Exit status: CMD's; 2 = not set up (message says what to run); 124 = VM timed out;
# 125 = the guest reported no status.
# Env: VCAN_VM_CACHE  where the kernel, modules and initramfs live (default: <repo>/build/vcan-vm)
#      VCAN_VM_TIMEOUT_S  wall-clock limit of one run (default 600)
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
cache=${VCAN_VM_CACHE:-$repo/build/vcan-vm}
modules="can can_raw vcan virtio_pci 9pnet_virtio 9p"

die() { echo "vcan-vm: $*" >&2; exit 2; }

need_tools() {
  local missing=()
  command -v qemu-system-x86_64 >/dev/null || missing+=(qemu-system-x86)
  [[ -x /bin/busybox ]] && ! ldd /bin/busybox >/dev/null 2>&1 || missing+=(busybox-static)
  command -v candump >/dev/null || missing+=(can-utils)
  command -v cpio >/dev/null || missing+=(cpio)
  command -v depmod >/dev/null || missing+=(kmod)
  command -v xz >/dev/null || missing+=(xz-utils)
  echo "${missing[@]}"
}

setup() {
  mkdir -p "$cache" || die "cannot create $cache (set VCAN_VM_CACHE to a writable folder)"
  local missing; missing=$(need_tools)
  if [[ -n $missing ]]; then
    if [[ $(id -u) -eq 0 ]]; then
      DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $missing ||
        die "apt-get install $missing failed"
    else
      die "missing packages: $missing (sudo apt-get install --no-install-recommends $missing)"
    fi
  fi
  local pkg
  pkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
  [[ -n $pkg ]] || die "apt-cache knows no linux-image-amd64 (run apt-get update)"
  local kv=${pkg#linux-image-}
  if [[ ! -s $cache/vmlinuz-$kv || ! -s $cache/modules-$kv/load.order ]]; then
    ( cd "$cache" && ls "${pkg}"_*.deb >/dev/null 2>&1 || apt-get -q -o APT::Sandbox::User=root download "$pkg" ) ||
      die "apt-get download $pkg failed"
    local root=$cache/kroot.$$
    rm -rf "$root"
    dpkg-deb -x "$cache"/"${pkg}"_*.deb "$root" || die "dpkg-deb -x failed"
    depmod -b "$root" "$kv" || die "depmod failed"
    # Only the modules the guest loads, in dependency order: keeps the cache at a few MB.
    local mdir=$cache/modules-$kv
    rm -rf "$mdir" && mkdir -p "$mdir"
    : > "$mdir/load.order.tmp"
    for m in $modules; do
      modprobe -d "$root" -S "$kv" --show-depends "$m" | while read -r what path _; do
        [[ $what == insmod ]] || continue
        local base; base=$(basename "$path"); base=${base%.xz}; base=${base%.zst}
        grep -qx "$base" "$mdir/load.order.tmp" && continue
        case $path in
          *.xz) xz -dc "$path" > "$mdir/$base" ;;
          *.zst) zstd -qdc "$path" > "$mdir/$base" ;;
          *) cp "$path" "$mdir/$base" ;;
        esac
        echo "$base" >> "$mdir/load.order.tmp"
      done
    done
    mv "$mdir/load.order.tmp" "$mdir/load.order"
    cp "$root/boot/vmlinuz-$kv" "$cache/vmlinuz-$kv"
    rm -rf "$root" "$cache"/"${pkg}"_*.deb
  fi
  echo "$kv" > "$cache/kernel-version"
  build_images "$kv"
  echo "vcan-vm: ready: kernel $kv in $cache (modules: $(tr '\n' ' ' < "$cache/modules-$kv/load.order"))"
}

# The uncompressed vmlinux boots straight through PVH with qboot (seconds faster under TCG
# than bzImage through a BIOS), and the initramfs holds busybox, the modules and our init.
build_images() {
  local kv=$1
  local vmlinux=$cache/vmlinux-$kv
  if [[ ! -s $vmlinux ]]; then
    local off
    off=$(LC_ALL=C grep -obUaP '\xfd\x37\x7a\x58\x5a\x00' "$cache/vmlinuz-$kv" | head -1 | cut -d: -f1)
    [[ -n $off ]] || die "no xz payload in vmlinuz-$kv"
    tail -c +$((off + 1)) "$cache/vmlinuz-$kv" | xz -dcq > "$vmlinux.tmp" 2>/dev/null
    [[ -s $vmlinux.tmp ]] || die "could not unpack vmlinuz-$kv"
    mv "$vmlinux.tmp" "$vmlinux"
  fi
  local initrd=$cache/initramfs-$kv.cpio.gz
  if [[ ! -s $initrd || $initrd -ot $here/guest-init.sh || $initrd -ot /bin/busybox ]]; then
    local r; r=$(mktemp -d)
    mkdir -p "$r"/{bin,proc,sys,dev,tmp,mnt/ctl,mnt/root,mnt/build,lib/modules}
    cp /bin/busybox "$r/bin/busybox"
    for a in sh mount umount insmod mkdir cat echo poweroff sync chroot sleep; do
      ln -s busybox "$r/bin/$a"
    done
    cp "$cache/modules-$kv"/*.ko "$r/lib/modules/"
    cp "$cache/modules-$kv/load.order" "$r/lib/modules/"
    cp "$here/guest-init.sh" "$r/init" && chmod 755 "$r/init"
    (cd "$r" && find . | cpio -o -H newc --quiet | gzip -1) > "$initrd.tmp" && mv "$initrd.tmp" "$initrd"
    rm -rf "$r"
  fi
}

run() {
  local build=$1; shift
  [[ -d $build ]] || die "no build dir $build"
  build=$(cd "$build" && pwd)
  command -v qemu-system-x86_64 >/dev/null ||
    die "qemu-system-x86_64 is missing: install qemu-system-x86, then run $0 --setup"
  [[ -s $cache/kernel-version ]] ||
    die "no guest kernel in $cache: run $0 --setup first (or set VCAN_VM_CACHE)"
  local kv; kv=$(cat "$cache/kernel-version")
  build_images "$kv"
  local ctl; ctl=$(mktemp -d /tmp/vcan-vm.XXXXXX)
  trap 'rm -rf "$ctl"' EXIT
  {
    printf 'cd %q || exit 99\n' "$build"
    printf 'exec'
    printf ' %q' "$@"
    printf '\n'
  } > "$ctl/cmd"
  printf '%s' "$build" > "$ctl/build"
  local bios=()
  [[ -e /usr/share/qemu/qboot.rom ]] && bios=(-bios /usr/share/qemu/qboot.rom)
  timeout -k 5 "${VCAN_VM_TIMEOUT_S:-600}" qemu-system-x86_64 -nodefaults -no-user-config \
    -display none -serial stdio -no-reboot "${bios[@]}" -m 512M -smp 1 \
    -kernel "$cache/vmlinux-$kv" -initrd "$cache/initramfs-$kv.cpio.gz" \
    -append "console=ttyS0 quiet panic=-1" \
    -virtfs "local,path=$ctl,mount_tag=ctl,security_model=none" \
    -virtfs "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap" \
    -virtfs "local,path=$build,mount_tag=build,security_model=none" < /dev/null | tr -d '\r'
  local qrc=${PIPESTATUS[0]}
  if [[ $qrc == 124 || $qrc == 137 ]]; then echo "vcan-vm: the VM timed out" >&2; exit 124; fi
  [[ -s $ctl/rc ]] || { echo "vcan-vm: the guest reported no exit status (qemu exit $qrc)" >&2; exit 125; }
  exit "$(cat "$ctl/rc")"
}

case ${1:-} in
  --setup) setup ;;
  -r) shift; [[ $# -ge 2 ]] || die "usage: $0 -r BUILD_DIR CMD [ARGS...]"; run "$@" ;;
  *) sed -n '2,16p' "$0" >&2; exit 2 ;;
esac
