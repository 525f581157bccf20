#!/usr/bin/env bash
# vm tier, hardware-in-the-loop style: the default scenario (simulator + one dservo-fw per joint)
# over REAL SocketCAN (vcan0 in the qemu guest's Debian kernel), against the same scenario on
# the loopback bus on the host. Lockstep makes both runs deterministic: the tables must be
# equal, every command and drive state identical cycle by cycle (the plant's state to the
# last bit of libm, see below); the vcan run's bus log must decode with the DBC (ids, lengths,
# ranges, E2E CRCs and alive counters).
#   e2e_vm_test.sh BUILD_DIR SOURCE_DIR [SCENARIO]
set -euo pipefail
build=$1
src=$2
scenario=${3:-$src/host_sim/scenarios/puma560-scheme3-ff.yaml}
dservo=$build/tools/dservo/dservo
work=$build/tests/vm/e2e
rm -rf "$work"
mkdir -p "$work"
py=python3
[[ -x /usr/bin/python3 ]] && py=/usr/bin/python3

echo "== host: loopback bus"
"$dservo" run "$scenario" --no-plot --quiet --json --out "$work/loopback" > "$work/loopback.json"

echo "== guest: socketcan:vcan0"
"$src/tests/vm/vcan-vm.sh" -r "$build" /bin/sh -c \
  "timeout 300 '$dservo' run '$scenario' --bus socketcan:vcan0 --no-plot --quiet --json --out '$work/vcan' > '$work/vcan.json' 2> '$work/vcan.err'; echo \$? > '$work/vcan.rc'"
rc=$(cat "$work/vcan.rc" 2>/dev/null || echo missing)
if [[ $rc != 0 ]]; then
  echo "FAIL: dservo run in the guest exited with $rc"
  if [[ -f $work/vcan.err ]]; then cat "$work/vcan.err"; fi
  exit 1
fi

"$py" - "$work" <<'PY'
import json, sys, pathlib
w = pathlib.Path(sys.argv[1])
lo = json.loads((w / "loopback.json").read_text())
vc = json.loads((w / "vcan.json").read_text())
fail = []
if vc["bus"] != "socketcan:vcan0": fail.append(f"bus in the guest was {vc['bus']}")
if vc["mode"] != "lockstep": fail.append("not lockstep")
if lo["joints"] != vc["joints"]:
    fail.append(f"tables differ:\n  loopback {lo['joints']}\n  vcan     {vc['joints']}")
for j in vc["joints"]:
    if j["frames_rejected"] or j["deadline_misses"]: fail.append(f"joint {j['joint']}: {j}")
# Every command (v_c, the amplifier's v_a) and every drive state must be identical: the
# firmware saw the same encoder counts in every cycle. The plant's own state may differ in
# the last bit: the same binary's libm picks its sin/cos variant by CPU feature (glibc ifunc;
# the emulated guest CPU has no FMA), so those columns are compared to 1e-12 relative.
a = (w / "loopback" / "plant.csv").read_text().splitlines()
b = (w / "vcan" / "plant.csv").read_text().splitlines()
if len(a) < 3000: fail.append("plant telemetry too short")
if len(a) != len(b): fail.append(f"plant telemetry has {len(a)} rows on loopback, {len(b)} on vcan")
head = a[0].split(",")
ulp_cols = {head.index(c) for c in ("q_rad", "qd_rad_s", "q_motor_rad", "current_A", "d_Nm")}
bad = 0
for n, (ra, rb) in enumerate(zip(a, b)):
    if ra == rb: continue
    xa, xb = ra.split(","), rb.split(",")
    for c, (u, v) in enumerate(zip(xa, xb)):
        if u == v: continue
        if c in ulp_cols and abs(float(u) - float(v)) <= 1e-12 * max(1.0, abs(float(u))): continue
        bad += 1
        if bad <= 3: fail.append(f"plant telemetry row {n} column {head[c]}: {u} vs {v}")
for f in fail: print("FAIL:", f)
if not fail:
    print("vcan and loopback runs agree:", [round(j["max_abs_error_rad"], 6) for j in vc["joints"]])
sys.exit(1 if fail else 0)
PY

echo "== the vcan run's bus log against the DBC"
"$py" "$src/tests/vm/canlog_dbc.py" --dbc "$src/firmware/protocol/dservo.dbc" "$work/vcan/candump.log"
