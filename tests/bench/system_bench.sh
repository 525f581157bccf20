#!/usr/bin/env bash
# System benchmarks, measured side by side in one run (not tests: figures for people):
#   1. the lockstep real-time factor of the default scenario (simulated / wall time, 3 runs);
#   2. in real time, the firmware loop's wake-up latency against cyclictest (rt-tests) on the
#      same machine, one right after the other, same scheduling class (SCHED_OTHER);
#   3. the bus load per 1 ms cycle for 2, 3 and 6 joints, classic CAN 1 Mbit/s and CAN FD.
# Usage: tests/bench/system_bench.sh [BUILD_DIR]   (default build/release)
set -euo pipefail
cd "$(dirname "$0")/../.."
build=${1:-build/release}
dservo=$build/tools/dservo/dservo
scen=host_sim/scenarios/puma560-scheme3-ff.yaml
work=$(mktemp -d /tmp/dservo-bench.XXXXXX)
py=python3; [[ -x /usr/bin/python3 ]] && py=/usr/bin/python3
echo "machine: $(nproc) cores, $(lscpu | sed -n 's/^Model name: *//p'), load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%F)"

echo; echo "1. lockstep real-time factor, $scen (3 joints, 2.0 s simulated)"
for i in 1 2 3; do
  "$dservo" run "$scen" --no-plot --quiet --json --out "$work/lock$i" > /dev/null
  "$py" -c "import json,sys; s=json.load(open(sys.argv[1])); print(f'   run $i: {s[\"real_time_factor\"]:.2f} x real time ({s[\"cycles\"]} cycles in {s[\"wall_time_s\"]:.2f} s)')" "$work/lock$i/sim-summary.json"
done

echo; echo "2. wake-up latency of a 1 kHz loop (us), SCHED_OTHER, 2000 cycles each"
"$dservo" run "$scen" --mode realtime --no-plot --quiet --json --out "$work/rt" > /dev/null || true
for j in 1 2 3; do
  "$py" -c "import json,sys; w=json.load(open(sys.argv[1]))['wake_latency_us']; print(f'   dservo-fw joint $j: min {w[\"min\"]:.0f}  mean {w[\"mean\"]:.0f}  p99 <= {w[\"p99_upper\"]:.0f}  max {w[\"max\"]:.0f}  ({w[\"samples\"]} wake-ups)')" "$work/rt/fw$j-summary.json"
done
if command -v cyclictest > /dev/null; then
  cyclictest -m -i 1000 -l 2000 -t 1 -q 2> /dev/null | sed -n 's/.*Min: *\([0-9]*\) Act: *[0-9]* Avg: *\([0-9]*\) Max: *\([0-9]*\).*/   cyclictest:        min \1  mean \2  max \3  (2000 wake-ups)/p'
else
  echo "   cyclictest: not installed (apt-get install rt-tests)"
fi

echo; echo "3. bus load per 1 ms cycle (worst-case bit stuffing: SYNC + per joint one command and one feedback frame)"
"$build/tests/protocol/dservo_protocol_bus_load_report"
rm -rf "$work"
