#!/usr/bin/env bash
# One vm test of dservo-fw on real vcan (CTest runs it, label vm): prepare the config and the
# DBC on the host, run joint_fw_vm.sh in the qemu guest (vcan-vm.sh), judge the recorded files
# on the host with joint_fw_vm_check.py.
#
#   joint_fw_vm_test.sh track|nmt OUT_DIR BUILD_DIR DSERVO_FW STANDIN_DRIVE SOURCE_DIR
#
#   track  examples/joint1.yaml as it is (lockstep)
#   command examples/joint1-realtime.yaml with a `command` section: moved by the python-can
#          client (supervisor_client.py); passes on its "RESULT ok" line and both exit statuses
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
  command)
    cfg=$out/joint1-commanded.yaml
    { cat "$examples/joint1-realtime.yaml"; printf 'command:\n'; } > "$cfg"
    ;;
  *) echo "usage: $0 track|nmt|command OUT_DIR BUILD_DIR DSERVO_FW STANDIN_DRIVE SOURCE_DIR"; exit 2 ;;
esac
lsb=$(sed -n 's/^voltage_lsb_uV: *\([0-9]*\).*/\1/p' "$cfg")
python3 "$src/firmware/protocol/tools/gen_dbc.py" --voltage-lsb-uV "${lsb:-1000}" "$out/dservo.dbc" ||
  exit 2

"$here/vcan-vm.sh" -r "$build" "$here/joint_fw_vm.sh" "$scenario" "$out" "$cfg" "$fw" "$drive"
rc=$?
[[ $rc == 0 ]] || { echo "joint_fw_vm_test: the guest run failed (exit $rc)"; exit 1; }
if [[ $scenario == command ]]; then
  cat "$out/client.log"
  grep -q '^RESULT ok ' "$out/client.log" || { echo "joint_fw_vm_test: the python-can client did not move the joint"; exit 1; }
  grep -q '^client exit 0$' "$out/client.log" || { echo "joint_fw_vm_test: the client failed"; exit 1; }
  grep -q '^RESULT ok .* product=0x440$' "$out/client.log" ||
    { echo "joint_fw_vm_test: the client did not read the joint controller's product code 0x440 by SDO"; exit 1; }
  python3 -c 'import json, sys; s = json.load(open(sys.argv[1]))["command"]["sdo"]; sys.exit(0 if s["requests"] == 3 and s["writes"] == 1 and s["aborts"] == 0 else 1)' "$out/fw.json" ||
    { echo "joint_fw_vm_test: the firmware did not count the client's 3 SDO requests (1 write, no abort)"; cat "$out/fw.json"; exit 1; }
  grep -q '"final_fault": "none"' "$out/fw.json" || { echo "joint_fw_vm_test: the firmware faulted"; cat "$out/fw.json"; exit 1; }
  exit 0
fi
python3 "$here/joint_fw_vm_check.py" --scenario "$scenario" --dbc "$out/dservo.dbc" \
  --log "$out/can.log" --config "$cfg" --summary "$out/fw.json" --telemetry "$out/fw.csv" \
  --drive-log "$out/drive.log"
