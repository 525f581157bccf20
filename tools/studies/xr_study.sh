#!/usr/bin/env bash
# The X_R study on the PUMA 560 (README.md, "Design sweeps"): the shipped scenarios' three
# joints on their quintic moves, max tracking error against the disturbance rejection factor
# X_R for schemes 1, 2 and 3, a payload of 0, 1.25 and 2.5 kg (its rating) held from t = 0
# (the planned model feedforward knows only the unloaded arm), without feedforward, with the
# linear feedforward (27)-(29) alone (the coupling torque d left to the loop: the case the
# paper's 1/X_R argument is about), and with both.
# X_R is moved by what sets it in each scheme: T_P in scheme 1 (X_R = K_P k_TP, omega_n fixed
# by zeta and T_m), omega_n in scheme 2 (X_R = omega_n^2 / k_m), X_R / (omega_n^2 / k_m) in
# scheme 3 at omega_n = 20 rad/s. 9 sweeps of 7 x 3 = 21 runs: 189 runs of 2 s.
#
# Usage: tools/studies/xr_study.sh [BUILD_DIR] [OUT_DIR] [PNG]
#   defaults: build/release, BUILD_DIR/xr-study, tools/studies/xr-study.png
# Exit status: that of the first sweep or of the plot that failed.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${1:-$root/build/release}
out=${2:-$build/xr-study}
png=${3:-$root/tools/studies/xr-study.png}
dservo=$build/tools/dservo/dservo
jobs=${JOBS:-$(nproc)}
[ -x "$dservo" ] || { echo "xr_study: no $dservo (cmake --build $build --target dservo)" >&2; exit 2; }
payload=(--set payload_change.time_s=0 --set payload_change.mass_kg=0,1.25,2.5)
declare -A xr=(
  [1]="controller.T_P_s=0.04,0.06,0.1,0.16,0.25,0.4,0.64"
  [2]="controller.omega_n_rad_s=5,8,12,20,32,50,80"
  [3]="controller.X_R_ratio=1.5,2.5,4,6,10,16,24"
)
start=$(date +%s.%N)
for s in 1 2 3; do
  for ff in noff lff ff; do
    base=$ff extra=()
    if [[ $ff == lff ]]; then base=ff extra=(--set controller.model_feedforward=false); fi
    "$dservo" sweep "$root/host_sim/scenarios/puma560-scheme$s-$base.yaml" --set "${xr[$s]}" "${payload[@]}" \
      "${extra[@]}" --jobs "$jobs" --quiet --out "$out/scheme$s-$ff"
  done
done
end=$(date +%s.%N)
mkdir -p "$(dirname "$png")"
# Debian's interpreter, which python3-matplotlib installs into (a python3 earlier on PATH may
# not have it).
py=python3
[ -x /usr/bin/python3 ] && py=/usr/bin/python3
"$py" "$root/tools/studies/xr_plot.py" "$out" "$png"
echo "xr_study: 189 runs in $(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }') s wall with --jobs $jobs; plot $png"
