#!/bin/sh
# Guest side of the vm tests of dservo-fw (started by joint_fw_vm_test.sh through vcan-vm.sh,
# so vcan0 is a real SocketCAN device): the firmware of joint 1 and the stand-in drive exchange
# their cyclic frames on socketcan:vcan0 while `candump -L` records the bus. Judging the files
# is left to the host (joint_fw_vm_check.py): Python under the emulated CPU costs seconds.
#
#   joint_fw_vm.sh track|nmt|command OUT_DIR CONFIG DSERVO_FW STANDIN_DRIVE
#
#   track  lockstep, 1400 drive cycles (the 0.5 rad quintic of examples/joint1.yaml and its
#          settling)
#   nmt    realtime; after 2 s an NMT stop of the controller (0x41), after 1 s more an NMT
#          start, then 2 s of running
#   command realtime, a commanded firmware (CONFIG has a `command` section): the python-can
#          client supervisor_client.py (this folder) enables it and moves it to 0.2 rad in
#          0.5 s, reading its status; its RESULT line goes to client.log
#
# OUT_DIR (in the shared build dir) receives can.log, fw.csv, fw.json and the processes'
# output. The processes write under the guest's tmpfs /tmp while they run (no 9p round trip on
# the bus path) and the files are copied at the end. Every process is bounded by `timeout`.
set -u
scenario=$1 out=$2 cfg=$3 fw=$4 drive=$5
controller=41  # joint 1's controller node id, hex (0x40 + joint)
tmp=$(mktemp -d /tmp/joint-fw-vm.XXXXXX) || exit 2
up() { cut -d' ' -f1 /proc/uptime; }

# -d: a frame the socket dropped is reported inside the log, which then fails the checker.
timeout -s INT 60 candump -L -d -r 4194304 vcan0 > "$tmp/can.log" 2> "$tmp/candump.err" &
cpid=$!
sleep 0.5  # candump's socket is bound before the first frame (the firmware's boot-up)

case $scenario in
  track)
    timeout 25 "$drive" --bus socketcan:vcan0 --mode lockstep --cycles 1400 --wait-ms 50 \
      > "$tmp/drive.log" 2>&1 &
    dpid=$!
    timeout 25 "$fw" --config "$cfg" --bus socketcan:vcan0 --mode lockstep \
      --telemetry "$tmp/fw.csv" --summary "$tmp/fw.json" > "$tmp/fw.log" 2>&1 &
    fpid=$!
    wait $dpid; drc=$?
    kill -TERM $fpid; wait $fpid; frc=$?
    ;;
  nmt)
    timeout 25 "$drive" --bus socketcan:vcan0 --mode realtime > "$tmp/drive.log" 2>&1 &
    dpid=$!
    timeout 25 "$fw" --config "$cfg" --bus socketcan:vcan0 --mode realtime \
      --telemetry "$tmp/fw.csv" --summary "$tmp/fw.json" > "$tmp/fw.log" 2>&1 &
    fpid=$!
    # Wall-clock pauses only order the events; what is asserted is read from the log.
    sleep 2
    cansend vcan0 000#02$controller
    sleep 1
    cansend vcan0 000#01$controller
    sleep 2
    kill -TERM $fpid; wait $fpid; frc=$?
    kill -TERM $dpid; wait $dpid; drc=$?
    ;;
  command)
    timeout 50 "$drive" --bus socketcan:vcan0 --mode realtime > "$tmp/drive.log" 2>&1 &
    dpid=$!
    timeout 50 "$fw" --config "$cfg" --bus socketcan:vcan0 --mode realtime \
      --telemetry "$tmp/fw.csv" --summary "$tmp/fw.json" > "$tmp/fw.log" 2>&1 &
    fpid=$!
    sleep 1
    timeout 45 /usr/bin/python3 "$(dirname "$0")/supervisor_client.py" vcan0 0x41 0.2 500 30 \
      > "$tmp/client.log" 2>&1
    echo "client exit $?" >> "$tmp/client.log"
    kill -TERM $fpid; wait $fpid; frc=$?
    kill -TERM $dpid; wait $dpid; drc=$?
    ;;
  *) echo "usage: $0 track|nmt|command OUT_DIR CONFIG DSERVO_FW STANDIN_DRIVE"; exit 2 ;;
esac
sleep 0.2  # the last frames (the firmware's shutdown command) reach candump
kill -INT $cpid; wait $cpid
cp "$tmp"/* "$out"/ || exit 2

echo "joint_fw_vm $scenario: dservo-fw exit $frc, standin_drive exit $drc (guest uptime $(up) s)"
cat "$out/drive.log"
[ -s "$out/candump.err" ] && cat "$out/candump.err"
[ "$frc" = 0 ] || { echo "FAIL: dservo-fw exit $frc:"; cat "$out/fw.log"; exit 1; }
[ "$drc" = 0 ] || { echo "FAIL: standin_drive exit $drc"; exit 1; }
exit 0
