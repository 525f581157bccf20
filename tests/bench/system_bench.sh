#!/usr/bin/env bash
# System benchmarks, measured side by side in one run (not tests: figures for people):
#   1. the lockstep real-time factor of the default scenario, the loopback bus on virtual time
#      (what `dservo run` does in lockstep) against the wall-clock bus model of the same build
#      (DSERVO_CANBUS_CLOCK=wall), virtual time with every process on one CPU, and BASELINE's
#      build if given; runs alternate A B C A B C ... and ratios are taken run by run, so a
#      drift of the machine's speed during the call hits every side. Every run's telemetry.csv
#      and plant.csv must be the same bytes, and its candump.log the same frames in every cycle;
#   2. the same for the bus path alone: the lockstep cycle's traffic with nothing computed
#      (hal_lockstep_pattern: one SYNC producer and three joints, each its own process);
#   3. in real time, the firmware loop's wake-up latency against cyclictest (rt-tests) on the
#      same machine, one right after the other, same scheduling class (SCHED_OTHER);
#   4. the bus load per 1 ms cycle for 2, 3 and 6 joints, classic CAN 1 Mbit/s and CAN FD.
# Usage: [BASELINE=OTHER_BUILD_DIR] [PAIRS=5] tests/bench/system_bench.sh [BUILD_DIR]
#   (default build/release; BASELINE: e.g. a build of the commit before, to compare programs)
set -euo pipefail
source "$(dirname "$0")/bench_setup.sh"
bench_setup system_bench "${1:-}" tests/protocol/dservo_protocol_bus_load_report
pairs=${PAIRS:-5}
baseline=${BASELINE:-}
scen=host_sim/scenarios/puma560-scheme3-ff.yaml
py=python3; [[ -x /usr/bin/python3 ]] && py=/usr/bin/python3

# --- 1. the default scenario --------------------------------------------------------------
names=(virtual wall one-cpu)
declare -A cmd env pre
cmd[virtual]=$dservo; env[virtual]=; pre[virtual]=
cmd[wall]=$dservo; env[wall]=DSERVO_CANBUS_CLOCK=wall; pre[wall]=
# The lockstep cycle is a chain (simulator, broker, firmware, broker, simulator): with every
# process on one CPU no wake-up crosses CPUs.
cmd[one-cpu]=$dservo; env[one-cpu]=; pre[one-cpu]="taskset -c 0"
if [[ -n $baseline ]]; then
  names+=(baseline); cmd[baseline]=$baseline/tools/dservo/dservo; env[baseline]=; pre[baseline]=
fi
echo; echo "1. lockstep real-time factor, $scen (3 joints, 2.0 s simulated), $pairs rounds of: ${names[*]}"
echo "   virtual: the bus on virtual time; wall: DSERVO_CANBUS_CLOCK=wall, the bus model on the wall clock;"
echo "   one-cpu: virtual time, every process on CPU 0 (taskset -c 0)${baseline:+; baseline: $baseline}"
for ((i = 1; i <= pairs; i++)); do
  for n in "${names[@]}"; do
    out=$work/$n-$i
    env ${env[$n]} ${pre[$n]} "${cmd[$n]}" run "$scen" --no-plot --quiet --json --bus "loopback:bench-$$-$n" --out "$out" > /dev/null
    echo "$n $i $("$py" -c "import json,sys; s=json.load(open(sys.argv[1])); print(s['real_time_factor'], s['wall_time_s'])" "$out/sim-summary.json")" >> "$work/rtf.txt"
  done
done
"$py" - "$work" "${names[@]}" <<'PY' || bench_keep
import sys, statistics, pathlib, collections
work = pathlib.Path(sys.argv[1]); names = sys.argv[2:]
rtf = collections.defaultdict(dict)
for line in (work / "rtf.txt").read_text().split("\n"):
    if line:
        n, i, r, w = line.split(); rtf[n][int(i)] = float(r)
for n in names:
    v = [rtf[n][i] for i in sorted(rtf[n])]
    print(f"   {n:9s} median {statistics.median(v):6.2f} x real time   (runs: {' '.join(f'{x:.2f}' for x in v)})")
for a, b in [("virtual", n) for n in names if n not in ("virtual", "one-cpu")] + [("one-cpu", "virtual")]:
    r = [rtf[a][i] / rtf[b][i] for i in sorted(rtf[b])]
    print(f"   {a} / {b}: median {statistics.median(r):.2f}   (pairs: {' '.join(f'{x:.2f}' for x in r)})")
# The same run, however the bus keeps time: identical tables, and the same frames in every
# cycle of the candump log (their order within a cycle is arbitration on virtual time, the
# nodes' scheduling on the wall clock; the start-up heartbeats before cycle 0 are paced by the
# wall clock and left out).
def frames(p):
    lines = [l.split() for l in p.read_text().split("\n") if l]
    first = next(k for k, l in enumerate(lines) if l[2].startswith("080#"))
    c = collections.defaultdict(list)
    for t, _, f in lines[first:]:
        if not (t == "(0.000000)" and f.startswith("7")): c[t].append(f)
    return {t: sorted(v) for t, v in c.items()}
runs = sorted(p for p in work.iterdir() if p.is_dir())
ref = runs[0]
bad = []
for p in runs[1:]:
    for f in ("telemetry.csv", "plant.csv"):
        if (p / f).read_bytes() != (ref / f).read_bytes(): bad.append(f"{p.name}/{f}")
    if frames(p / "candump.log") != frames(ref / "candump.log"): bad.append(f"{p.name}/candump.log")
print(f"   outputs of all {len(runs)} runs: " + ("identical telemetry.csv and plant.csv, the same frames in every cycle" if not bad else "DIFFER from " + ref.name + ": " + " ".join(bad)))
if bad: sys.exit(1)
PY
echo "   load after: $(load)"

# --- 2. the bus path alone ------------------------------------------------------------------
pattern=$build/tests/hal/hal_lockstep_pattern
if [[ -x $pattern ]]; then
  echo; echo "2. the lockstep cycle's bus traffic alone (nothing computed), 3 joints, 1 Mbit/s, 5000 cycles, $pairs rounds"
  for ((i = 1; i <= pairs; i++)); do
    for n in virtual wall one-cpu; do
      name=pattern-$$-$n-$i
      extra=(); [[ $n != wall ]] && extra=(--virtual-time)
      on=(); [[ $n == one-cpu ]] && on=(taskset -c 0)
      "${on[@]}" "$build/hal/dservo-canbus" "$name" --bitrate 1000000 "${extra[@]}" --idle-exit-ms 100 2> /dev/null &
      echo "$n $i $("${on[@]}" "$pattern" --bus "loopback:$name?wait_ms=2000" --cycles 5000 | sed 's/.*cycles_per_s=//')" >> "$work/pattern.txt"
      wait
    done
  done
  "$py" - "$work/pattern.txt" <<'PY'
import sys, statistics, collections
c = collections.defaultdict(dict)
for line in open(sys.argv[1]).read().split("\n"):
    if line:
        n, i, r = line.split(); c[n][int(i)] = float(r)
for n in ("virtual", "wall", "one-cpu"):
    v = [c[n][i] for i in sorted(c[n])]
    print(f"   {n:9s} median {statistics.median(v):7.0f} cycles/s = {statistics.median(v) / 1000:.2f} x real time at 1 ms   (runs: {' '.join(f'{x:.0f}' for x in v)})")
for a, b in (("virtual", "wall"), ("one-cpu", "virtual")):
    r = [c[a][i] / c[b][i] for i in sorted(c[b])]
    print(f"   {a} / {b}: median {statistics.median(r):.2f}")
PY
  echo "   load after: $(load)"
fi

# --- 3. SYNC-to-command latency in real time ------------------------------------------------
echo; echo "3. SYNC to command of a 1 kHz loop on the bus SYNC (us), SCHED_OTHER, 2000 cycles each"
# Exit 3 (a joint faulted or lagged: real time on a loaded machine) still leaves each firmware's
# latency statistics in its summary; any other failure ends the benchmark.
rt_status=0
"$dservo" run "$scen" --mode realtime --no-plot --quiet --json --out "$work/rt" > /dev/null || rt_status=$?
if ((rt_status != 0 && rt_status != 3)); then
  echo "   dservo run --mode realtime failed (exit $rt_status)" >&2
  exit 1
fi
((rt_status == 3)) && echo "   (the real-time run exited 3: a joint faulted or lagged; the latencies stand)"
for j in 1 2 3; do
  "$py" -c "import json,sys; w=json.load(open(sys.argv[1]))['sync_to_command_us']; print(f'   dservo-fw joint $j: min {w[\"min\"]:.0f}  mean {w[\"mean\"]:.0f}  p99 <= {w[\"p99_upper\"]:.0f}  max {w[\"max\"]:.0f}  ({w[\"samples\"]} cycles)')" "$work/rt/fw$j-summary.json"
done
if command -v cyclictest > /dev/null; then
  cyclictest -m -i 1000 -l 2000 -t 1 -q 2> /dev/null | sed -n 's/.*Min: *\([0-9]*\) Act: *[0-9]* Avg: *\([0-9]*\) Max: *\([0-9]*\).*/   cyclictest:        min \1  mean \2  max \3  (2000 wake-ups)/p'
else
  echo "   cyclictest: not installed (apt-get install rt-tests)"
fi

# --- 4. bus load ------------------------------------------------------------------------------
echo; echo "4. bus load per 1 ms cycle (worst-case bit stuffing: SYNC + per joint one command and one feedback frame)"
"$build/tests/protocol/dservo_protocol_bus_load_report"
