#!/usr/bin/env bash
# One bounded fuzz run (the CTest tests of label `fuzz`):
#   run-short.sh HARNESS SEED_CORPUS WORK_DIR SECONDS [libFuzzer args...]
# New inputs go to WORK_DIR/corpus (the seed corpus in the repository is only read), a
# finding to WORK_DIR/crash-*, and the run fails; the last lines say how to reproduce it.
set -euo pipefail
bin=$1 seeds=$2 work=$3 secs=$4
shift 4
mkdir -p "$work/corpus"
status=0
"$bin" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
  -artifact_prefix="$work/" "$@" "$work/corpus" "$seeds" || status=$?
if ((status != 0)); then
  for f in "$work"/crash-* "$work"/leak-* "$work"/timeout-* "$work"/oom-*; do
    [[ -e $f ]] && echo "finding: $f  (reproduce: $bin $f; add it to $seeds/ once fixed)"
  done
fi
exit "$status"
