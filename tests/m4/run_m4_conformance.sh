#!/usr/bin/env bash
# Generates the conformance vectors with the host's servo_apply, replays them on the emulated
# Cortex-M4F (qemu-system-arm -M mps2-an386, semihosting) and fails on any mismatch. Then
# checks that the replay can fail: one expected output bit flipped must be reported.
# Usage: run_m4_conformance.sh GENERATOR ELF QEMU_SYSTEM_ARM WORKDIR
set -euo pipefail
gen=$1 elf=$2 qemu=$3 work=$4
mkdir -p "$work"
cd "$work"
"$gen" conformance.bin
run() {
  timeout 120 "$qemu" -M mps2-an386 -nographic -monitor none -serial null \
    -semihosting-config enable=on,target=native -kernel "$elf"
}
start=$(date +%s%N)
run
echo "m4: replay took $((($(date +%s%N) - start) / 1000000)) ms (emulated, wall clock)"

# Negative control: flip the lowest bit of the first expected v_c of the first case.
python3 - <<'PY'
import struct
b = bytearray(open("conformance.bin", "rb").read())
hdr = 16
name, scalar, scheme, res, steps, cfg, inp, volt, ang = struct.unpack_from("<32sBBHIIIII", b, hdr)
off = hdr + 56 + cfg + ang + volt + inp   # first step's expected v_c
b[off] ^= 1
open("conformance-flipped.bin", "wb").write(b)
PY
mv conformance.bin conformance-good.bin
cp conformance-flipped.bin conformance.bin
set +e
run > flipped.log
rc=$?
set -e
mv conformance-good.bin conformance.bin
if [[ $rc -ne 1 ]] || ! grep -q "1 mismatching" flipped.log; then
  echo "m4: a flipped expected bit was not reported (exit $rc):" >&2
  cat flipped.log >&2
  exit 1
fi
echo "m4: negative control: one flipped bit reported as 1 mismatching step"
