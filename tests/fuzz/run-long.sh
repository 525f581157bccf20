#!/usr/bin/env bash
# Runs every fuzz harness long: tests/fuzz/run-long.sh [SECONDS_PER_HARNESS] [HARNESS...]
# (default 600 s each, all harnesses), from the `fuzz` preset's build (built here if needed).
# Each harness grows its own corpus in build/fuzz/long/NAME/corpus (seeded from
# tests/fuzz/corpus/NAME); at the end a table gives the executions and libFuzzer's coverage
# (cov: edges, ft: features) per harness. A finding stops that harness and is saved as
# build/fuzz/long/NAME/crash-<sha1> (or leak-, timeout-, oom-); the script prints the command
# that reproduces it (the harness run on that one file) and exits non-zero.
set -uo pipefail
cd "$(dirname "$0")/../.."
secs=${1:-600}
if (($# > 0)); then shift; fi
build=build/fuzz
if [[ ! -d $build ]]; then cmake --preset fuzz >/dev/null || exit 1; fi
cmake --build --preset fuzz -j"$(nproc)" >/dev/null || { echo "run-long: build failed" >&2; exit 1; }
harnesses=("$@")
if ((${#harnesses[@]} == 0)); then
  for d in tests/fuzz/corpus/*/; do harnesses+=("$(basename "$d")"); done
fi
findings=0
printf "%-16s %14s %8s %8s %8s  %s\n" harness executions "exec/s" cov ft result > "$build/long-summary.txt"
for h in "${harnesses[@]}"; do
  bin=$build/tests/fuzz/$h
  work=$build/long/$h
  mkdir -p "$work/corpus"
  log=$work/log.txt
  args=$(cat "$build/tests/fuzz/$h.args")
  echo "== $h: $secs s" >&2
  # shellcheck disable=SC2086
  "$bin" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$work/" $args "$work/corpus" "tests/fuzz/corpus/$h" > "$log" 2>&1
  status=$?
  execs=$(grep -o "stat::number_of_executed_units: [0-9]*" "$log" | tail -1 | grep -o "[0-9]*$")
  rate=$(grep -o "stat::average_exec_per_sec: *[0-9]*" "$log" | tail -1 | grep -o "[0-9]*$")
  cov=$(grep -o "cov: [0-9]*" "$log" | tail -1 | grep -o "[0-9]*$")
  ft=$(grep -o "ft: [0-9]*" "$log" | tail -1 | grep -o "[0-9]*$")
  result=ok
  if ((status != 0)); then
    findings=$((findings + 1))
    result="FINDING (see $log)"
    for f in "$work"/crash-* "$work"/leak-* "$work"/timeout-* "$work"/oom-*; do
      [[ -e $f ]] && echo "finding of $h: reproduce with: $bin $f   (fix it, then: cp $f tests/fuzz/corpus/$h/regress-<what>)" >&2
    done
  fi
  printf "%-16s %14s %8s %8s %8s  %s\n" "$h" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" "$result" >> "$build/long-summary.txt"
done
cat "$build/long-summary.txt"
awk 'NR > 1 && $2 ~ /^[0-9]+$/ {s += $2} END {print "total executions:", s}' "$build/long-summary.txt"
exit $((findings > 0))
