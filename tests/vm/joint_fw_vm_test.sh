#!/usr/bin/env bash
# One vm test of dservo-fw on real vcan (CTest runs it, label vm): prepare the config and the
# DBC on the host, run joint_fw_vm.sh in the qemu guest (vcan-vm.sh), judge the recorded files
# on the host with joint_fw_vm_check.py.
#
#   joint_fw_vm_test.sh track|nmt OUT_DIR BUILD_DIR DSERVO_FW STANDIN_DRIVE SOURCE_DIR
#
#   track  examples/joint1.yaml as it is (lockstep)
#   nmt    examples/joint1-realtime.yaml with the trajectory's start moved out of the run: the
#          joint holds q0, so the restart after NMT start finds it where it left it (a restart
#          begins the trajectory again at t = 0)
#
# The DBC is generated for the config's voltage_lsb_uV (object 0x2012 the firmware writes to
# the drive): the committed dservo.dbc is the 1 mV default and would decode v_c 20 times small.
set -uo pipefail
scenario=$1 out=$2 build=$3 fw=$4 drive=$5 src=$6
here=$(cd "$(dirname "$0")" && pwd)
examples=$src/firmware/app/examples

mkdir -p "$out" || exit 2
rm -f "$out"/*
case $scenario in
  track) cfg=$examples/joint1.yaml ;;
  nmt)
    cfg=$out/joint1-hold.yaml
    sed 's/^\(  start_s:\) .*/\1 1000/' "$examples/joint1-realtime.yaml" > "$cfg"
    grep -q '^  start_s: 1000$' "$cfg" || { echo "joint_fw_vm_test: no start_s to move in $cfg"; exit 2; }
    ;;
  *) echo "usage: $0 track|nmt OUT_DIR BUILD_DIR DSERVO_FW STANDIN_DRIVE SOURCE_DIR"; exit 2 ;;
esac
lsb=$(sed -n 's/^voltage_lsb_uV: *\([0-9]*\).*/\1/p' "$cfg")
python3 "$src/firmware/protocol/tools/gen_dbc.py" --voltage-lsb-uV "${lsb:-1000}" "$out/dservo.dbc" ||
  exit 2

"$here/vcan-vm.sh" -r "$build" "$here/joint_fw_vm.sh" "$scenario" "$out" "$cfg" "$fw" "$drive"
rc=$?
[[ $rc == 0 ]] || { echo "joint_fw_vm_test: the guest run failed (exit $rc)"; exit 1; }
python3 "$here/joint_fw_vm_check.py" --scenario "$scenario" --dbc "$out/dservo.dbc" \
  --log "$out/can.log" --config "$cfg" --summary "$out/fw.json" --telemetry "$out/fw.csv" \
  --drive-log "$out/drive.log"
