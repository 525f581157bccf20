#!/usr/bin/env bash
# The two engines of `dservo run` side by side in one call (a figure for people, not a test):
# the default scenario in lockstep with `--engine processes` (broker on virtual time, simulator,
# one dservo-fw per joint) and `--engine inproc` (all of it in one thread), alternating
# P I P I ..., so that a drift of the shared machine's speed hits both. Per engine:
#   - the real-time factor of the cycles (simulated time / the wall time of the simulator's
#     cycle loop, sim-summary.json), what `dservo run` prints;
#   - the wall time of the whole command (start-up, planning, files and the table included);
# and the ratios inproc / processes taken round by round. Every run's telemetry.csv and
# plant.csv must be the same bytes (tests/e2e/engines_agree.py is the test of that).
# Usage: [ROUNDS=5] [SCENARIO=host_sim/scenarios/...yaml] tests/bench/engine_bench.sh [BUILD_DIR]
set -euo pipefail
source "$(dirname "$0")/bench_setup.sh"
bench_setup engine_bench "${1:-}"
rounds=${ROUNDS:-5}
scen=${SCENARIO:-host_sim/scenarios/puma560-scheme3-ff.yaml}
echo "$scen, $rounds rounds of: processes inproc"
for ((i = 1; i <= rounds; i++)); do
  for e in processes inproc; do
    out=$work/$e-$i
    t0=$(date +%s.%N)
    rc=0
    "$dservo" run "$scen" --engine "$e" --no-plot --quiet --json --out "$out" > /dev/null || rc=$?
    t1=$(date +%s.%N)
    if [[ $rc -ne 0 ]]; then
      echo "engine_bench: $e run $i exited $rc"; bench_keep; exit 1
    fi
    echo "$e $i $t0 $t1" >> "$work/times.txt"
  done
done
python3 - "$work" <<'PY'
import json, pathlib, statistics, sys
work = pathlib.Path(sys.argv[1])
rtf, wall, sim_s = {}, {}, {}
for line in (work / "times.txt").read_text().split("\n"):
    if not line:
        continue
    e, i, t0, t1 = line.split()
    s = json.loads((work / f"{e}-{i}" / "sim-summary.json").read_text())
    rtf.setdefault(e, {})[int(i)] = s["real_time_factor"]
    wall.setdefault(e, {})[int(i)] = float(t1) - float(t0)
    sim_s[e] = s["cycles"] * s["period_s"]
def row(name, d, unit):
    v = [d[i] for i in sorted(d)]
    return f"   {name:9s} median {statistics.median(v):8.2f}{unit}   (runs: {' '.join(f'{x:.2f}' for x in v)})"
print(f"   simulated per run: {sim_s['processes']:.3f} s")
print(" real-time factor of the cycles (simulated / cycle-loop wall time):")
for e in ("processes", "inproc"):
    print(row(e, rtf[e], " x"))
r = [rtf["inproc"][i] / rtf["processes"][i] for i in sorted(rtf["inproc"])]
print(f"   inproc / processes: median {statistics.median(r):.1f}   (rounds: {' '.join(f'{x:.1f}' for x in r)})")
print(" wall time of the whole command (start-up, plan, files, table):")
for e in ("processes", "inproc"):
    print(row(e, wall[e], " s"))
r = [wall["processes"][i] / wall["inproc"][i] for i in sorted(wall["inproc"])]
print(f"   processes / inproc: median {statistics.median(r):.1f}   (rounds: {' '.join(f'{x:.1f}' for x in r)})")
runs = sorted(p for p in work.iterdir() if p.is_dir())
bad = [f"{p.name}/{f}" for p in runs[1:] for f in ("telemetry.csv", "plant.csv")
       if (p / f).read_bytes() != (runs[0] / f).read_bytes()]
if bad:
    print(" DIFFERENT BYTES: " + ", ".join(bad))
    sys.exit(1)
print(f" all {len(runs)} runs: telemetry.csv and plant.csv the same bytes")
PY
