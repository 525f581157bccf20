#!/usr/bin/env bash
# Source coverage of each harness over its corpus: tests/fuzz/coverage.sh [HARNESS...]
# Builds the harnesses with clang's source-based coverage (-fprofile-instr-generate
# -fcoverage-mapping; no sanitizers) in build/fuzz-cov, replays each harness on its seed
# corpus and on the corpus a long run grew (build/fuzz/long/NAME/corpus), and prints
# llvm-cov's line and region coverage of the source files that harness is for.
set -euo pipefail
cd "$(dirname "$0")/../.."
build=build/fuzz-cov
flags="-fprofile-instr-generate -fcoverage-mapping"
cmake -S . -B "$build" -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDSERVO_SANITIZE=fuzzer-no-link \
  -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="$flags" \
  -DDSERVO_BENCH=OFF -DDSERVO_VM_TESTS=OFF -DDSERVO_TEST_DIRS=fuzz >/dev/null
cmake --build "$build" --target dservo_fuzzers -j"$(nproc)" >/dev/null
harnesses=("$@")
if ((${#harnesses[@]} == 0)); then
  for d in tests/fuzz/corpus/*/; do harnesses+=("$(basename "$d")"); done
fi
# The files each harness is for (its coverage is reported on these).
declare -A files=(
  [fuzz_nmt]="firmware/protocol/src/nmt.cpp"
  [fuzz_emcy]="firmware/protocol/src/emcy.cpp"
  [fuzz_sdo]="firmware/protocol/src/sdo.cpp firmware/protocol/src/object_dictionary.cpp"
  [fuzz_cyclic]="firmware/protocol/src/cyclic.cpp firmware/protocol/src/e2e.cpp"
  [fuzz_cia402]="firmware/protocol/src/cia402.cpp"
  [fuzz_servo]="firmware/control/include/dservo/control/servo.hpp firmware/control/include/dservo/control/pi.hpp firmware/control/include/dservo/control/schemes.hpp firmware/control/include/dservo/control/svf.hpp firmware/control/include/dservo/control/feedforward.hpp firmware/control/include/dservo/control/scalar.hpp firmware/control/src/design.cpp"
  [fuzz_fw_config]="firmware/app/src/config.cpp"
  [fuzz_ff_table]="firmware/app/src/ff_table.cpp"
  [fuzz_scenario]="tools/dservo/scenario.cpp"
  [fuzz_model]="host_sim/src/model.cpp"
  [fuzz_joint_drive]="firmware/joint/src/joint.cpp firmware/joint/src/supervisor.cpp firmware/joint/src/bringup.cpp firmware/joint/src/control_step.cpp firmware/joint/src/states.cpp host_sim/drive/src/drive_node.cpp"
  [fuzz_stream]="firmware/protocol/src/stream.cpp"
  [fuzz_system_frames]="firmware/protocol/src/system.cpp"
)
for h in "${harnesses[@]}"; do
  bin=$build/tests/fuzz/$h
  prof=$build/$h.profraw
  corpora=("tests/fuzz/corpus/$h")
  [[ -d build/fuzz/long/$h/corpus ]] && corpora+=("build/fuzz/long/$h/corpus")
  LLVM_PROFILE_FILE=$prof "$bin" -runs=0 "${corpora[@]}" >/dev/null 2>&1
  llvm-profdata merge -sparse "$prof" -o "$build/$h.profdata"
  echo "== $h (corpus: ${corpora[*]})"
  # shellcheck disable=SC2086
  llvm-cov report "$bin" -instr-profile="$build/$h.profdata" ${files[$h]} | tail -n +1
done
