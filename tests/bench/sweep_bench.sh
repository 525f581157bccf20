#!/usr/bin/env bash
# `dservo sweep` throughput in scenario-seconds per wall-second with --jobs 1 and --jobs 2 in
# one call (a figure for people, not a test): the same 8-run sweep of the default scenario
# (X_R / (omega_n^2/k_m) = 2, 4, 8, 16 x payload 0 and 2.5 kg, 2 s each, in-process engine),
# alternating jobs 1, 2, 1, 2 ... so that a drift of the shared machine's speed hits both, and
# the ratio jobs 2 / jobs 1 round by round. Every run of every round must end clean.
# Usage: [ROUNDS=2] tests/bench/sweep_bench.sh [BUILD_DIR]
set -euo pipefail
source "$(dirname "$0")/bench_setup.sh"
bench_setup sweep_bench "${1:-}"
rounds=${ROUNDS:-2}
scen=host_sim/scenarios/puma560-scheme3-ff.yaml
echo "$scen, 8 runs per sweep, $rounds rounds of: --jobs 1, --jobs 2"
for ((i = 1; i <= rounds; i++)); do
  for j in 1 2; do
    rc=0
    "$dservo" sweep "$scen" --set controller.X_R_ratio=2,4,8,16 --set payload_change.time_s=0 \
      --set payload_change.mass_kg=0,2.5 --jobs "$j" --quiet --out "$work/j$j-$i" > "$work/j$j-$i.txt" || rc=$?
    if [[ $rc -ne 0 ]] || ! grep -q '8 runs (8 clean' "$work/j$j-$i.txt"; then
      echo "sweep_bench: --jobs $j round $i: exit $rc, not 8 clean runs:"; cat "$work/j$j-$i.txt"; bench_keep; exit 1
    fi
  done
done
python3 - "$work" "$rounds" <<'PY'
import re, statistics, sys
work, rounds = sys.argv[1], int(sys.argv[2])
rate = {1: [], 2: []}
for i in range(1, rounds + 1):
    for j in (1, 2):
        text = open(f"{work}/j{j}-{i}.txt").read()
        m = re.search(r"([0-9.]+) scenario-seconds in ([0-9.]+) wall-seconds", text)
        rate[j].append(float(m.group(1)) / float(m.group(2)))
print(f"{'round':>5} {'jobs 1 [scen-s/wall-s]':>23} {'jobs 2 [scen-s/wall-s]':>23} {'ratio':>6}")
for i in range(rounds):
    print(f"{i + 1:>5} {rate[1][i]:>23.2f} {rate[2][i]:>23.2f} {rate[2][i] / rate[1][i]:>6.2f}")
m1, m2 = statistics.median(rate[1]), statistics.median(rate[2])
print(f"median: jobs 1 {m1:.2f}, jobs 2 {m2:.2f} scenario-seconds per wall-second, ratio {m2 / m1:.2f}")
PY
