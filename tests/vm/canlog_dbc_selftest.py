#!/usr/bin/env python3
"""Self-test of the DBC log checker (canlog_dbc.py) and of the NMT part of joint_fw_vm_check.py,
on the host, without the VM (CTest label unit).

    canlog_dbc_selftest.py --fixture CANLOG_FIXTURE --gen-dbc GEN_DBC.py --committed-dbc DBC
                           --work DIR

canlog_fixture writes a log built by the protocol library's C++ encoders (its header says
what is in it). That log must pass and decode to the values the fixture encoded; each
hand-made corruption of it must be reported with the right reason; and the checker that the
vm tests rely on must fail when the firmware would have kept sending after an NMT stop.
"""
import argparse
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import canlog_dbc  # noqa: E402
import joint_fw_vm_check  # noqa: E402

failures = []


def expect(ok, what):
    if not ok:
        failures.append(what)
    print(("ok   " if ok else "FAIL ") + what)


def check(messages, lines):
    return canlog_dbc.check_log(messages, lines, "fixture")


def first(lines, prefix):
    """Index of the first line whose frame part starts with `prefix` (e.g. '181#')."""
    return next(i for i, l in enumerate(lines) if l.split()[2].startswith(prefix))


def replace_frame(line, frame):
    t, iface, _ = line.split()
    return f"{t} {iface} {frame}\n"


def with_valid_crc(can_id, data):
    data = list(data)
    data[0] = canlog_dbc.e2e_crc(can_id, data)
    return data


def expect_rejected(messages, lines, reason, what):
    _, errors = check(messages, lines)
    expect(any(reason in e for e in errors), f"{what}: reported ({errors[:1]})")


def main():
    ap = argparse.ArgumentParser()
    for a in ("fixture", "gen-dbc", "committed-dbc", "work"):
        ap.add_argument(f"--{a}", required=True)
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    log = os.path.join(args.work, "fixture.log")
    dbc20 = os.path.join(args.work, "dservo-20000uV.dbc")
    subprocess.run([args.fixture, log], check=True)
    subprocess.run([sys.executable, args.gen_dbc, "--voltage-lsb-uV", "20000", dbc20], check=True)
    with open(dbc20) as f:
        messages = canlog_dbc.parse_dbc(f.read(), dbc20)
    with open(args.committed_dbc) as f:
        committed = canlog_dbc.parse_dbc(f.read(), args.committed_dbc)
    with open(log) as f:
        good = f.readlines()

    # The CRC itself: the check value of CRC-8 SAE J1850.
    expect(canlog_dbc.crc8_sae_j1850(b"123456789") == 0x4B, "CRC-8 SAE J1850 check value 0x4B")

    # The good log passes and decodes to what the C++ encoders were given.
    frames, errors = check(messages, good)
    expect(not errors and len(frames) == len(good), f"fixture log passes ({errors[:3]})")
    tpdo1 = [f for f in frames if f.id == 0x181]
    rpdo1 = [f for f in frames if f.id == 0x201]
    expect([f.signals["FB_Position"] for f in tpdo1] == [100 * k for k in range(30)],
           "TPDO1 positions decode to 100 k counts")
    expect([f.signals["FB_Velocity"] for f in tpdo1] == [10 * k * 15.625 for k in range(30)],
           "TPDO1 velocities decode to 10 k x 15.625 counts/s")
    expect(all(f.signals["FB_State"] == 4 for f in tpdo1), "TPDO1 state: Operation enabled")
    expect(all(abs(f.signals["CMD_TargetVoltage"] - 0.5 * k) < 1e-9 for k, f in enumerate(rpdo1)),
           "RPDO1 voltages decode to 0.5 k V with the 20000 uV DBC")
    torque = next(f for f in frames if f.id == 0x202)
    expect(abs(torque.signals["CMD_TargetTorque"] + 12.3) < 1e-9 and
           "CMD_TargetVoltage" not in torque.signals,
           "multiplexed RPDO1 of kind 1: torque -12.3 %, no voltage signal")
    sdo = next(f for f in frames if f.id == 0x601)
    expect(sdo.signals["SDO_Index"] == 0x2012 and sdo.signals["SDO_Data"] == 20000,
           "SDO write of 0x2012 = 20000 decodes")
    # The committed 1 mV DBC decodes the same raw values 20 times smaller: why the vm tests
    # generate the DBC for the config's LSB.
    frames_1mV, _ = check(committed, good)
    v_1mV = [f.signals["CMD_TargetVoltage"] for f in frames_1mV if f.id == 0x201]
    expect(abs(v_1mV[1] - 0.025) < 1e-9, "the 1 mV DBC decodes 0.5 V sent at 20 mV/LSB as 0.025 V")

    # Each corruption is reported, with its reason.
    i = first(good, "181#")
    t, iface, frame = good[i + 3].split()  # a TPDO1 with a position != 0 (k = 1)
    flipped = list(good)
    data = bytearray.fromhex(frame.split("#")[1])
    data[3] ^= 0x04
    flipped[i + 3] = replace_frame(good[i + 3], "181#" + data.hex().upper())
    expect_rejected(messages, flipped, "E2E CRC", "one bit flipped in a TPDO1 position")

    j = first(good, "201#")
    # The cyclic frames are bound to their SYNC: one RPDO1 in the cycle before its own (a late
    # one, up to 7 cycles, is in range for an RPDO1), one logged twice in its cycle, one TPDO1 a
    # cycle late.
    # The second cycle's RPDO1 (SYNC, TPDO1, RPDO1: no TPDO2 after the first cycle) moved in
    # front of its cycle's SYNC: in the first cycle it is ahead.
    j2 = j + 1 + first(good[j + 1:], "201#")
    ahead = good[:j2 - 2] + [good[j2]] + good[j2 - 2:j2] + good[j2 + 1:]
    expect_rejected(messages, ahead, "bound to the cycle", "one RPDO1 in the cycle before its own")
    repeated = good[:j + 1] + [good[j]] + good[j + 1:]
    expect_rejected(messages, repeated, "twice after SYNC", "one RPDO1 logged twice")
    late_fb = good[:i + 1] + good[i + 2:i + 3] + [good[i]] + good[i + 3:]
    expect_rejected(messages, late_fb, "bound to the cycle", "one TPDO1 after the next SYNC")

    unknown = list(good)
    unknown[j] = replace_frame(good[j], "7FF#00")
    expect_rejected(messages, unknown, "not described by the DBC", "id 0x7FF")
    extended = list(good)
    extended[j] = replace_frame(good[j], "00000201#" + good[j].split("#")[1].strip())
    expect_rejected(messages, extended, "extended id", "an extended id")

    short = list(good)
    short[i] = good[i].rstrip()[:-2] + "\n"
    expect_rejected(messages, short, "DLC 7", "a TPDO1 one byte short")

    for bad, what in (("(1700000000.000000) vcan0 18", "a truncated line"),
                      ("(1700000000.000000) vcan0 181##1" + "00" * 8, "a CAN FD frame"),
                      ("(1700000000.000000) vcan0 181#R", "a remote frame"),
                      ("DROPCOUNT: dropped 1 CAN frame on 'vcan0' socket (total drops 1)",
                       "candump's drop report")):
        expect_rejected(messages, good[:5] + [bad + "\n"] + good[5:], "not a classic candump",
                        what)
    odd = good[:5] + ["(1700000000.000000) vcan0 080#0\n"] + good[5:]
    expect_rejected(messages, odd, "whole bytes", "an odd number of hex digits")

    nmt0 = good[:5] + ["(1700000000.000000) vcan0 000#0041\n"] + good[5:]
    expect_rejected(messages, nmt0, "NMT_Command = 0 outside", "NMT command 0 (DBC range 1..130)")
    # RPDO1 of setpoint kind 2 with a valid CRC and counter: only the DBC range can catch it.
    kind2 = list(good)
    data = list(bytes.fromhex(good[j].split("#")[1].strip()))
    data[1] = (data[1] & 0x0F) | 0x20
    kind2[j] = replace_frame(good[j], "201#" + bytes(with_valid_crc(0x201, data)).hex().upper())
    _, errors = check(messages, kind2)
    expect(len(errors) == 1 and "CMD_SetpointKind = 2 outside" in errors[0],
           f"RPDO1 setpoint kind 2 with a valid CRC: only the range is reported ({errors})")
    # Counter 15 (never sent) with a valid CRC, in the last RPDO1 of drive 1.
    k = max(n for n, l in enumerate(good) if l.split()[2].startswith("201#"))
    data = list(bytes.fromhex(good[k].split("#")[1].strip()))
    data[1] = (data[1] & 0xF0) | 0x0F
    c15 = list(good)
    c15[k] = replace_frame(good[k], "201#" + bytes(with_valid_crc(0x201, data)).hex().upper())
    expect_rejected(messages, c15, "CMD_AliveCounter = 15 outside", "alive counter 15")

    # A boot-up of the sending node restarts its streams: no counter error after it.
    restart = good[:j + 3] + [replace_frame(good[j], "741#00")] + good[j + 4:]
    _, errors = check(messages, restart)
    expect(not errors, f"a boot-up of 0x41 lets its RPDO1 counter start over ({errors[:1]})")

    # The NMT check of the vm test: the fixture has a stop but no start...
    c = joint_fw_vm_check.Checks()
    joint_fw_vm_check.check_nmt_stop(frames, 1, c)
    expect(bool(c.failures) and "expected [stop 2, start 1]" in c.failures[0],
           "NMT check: a missing start is reported")
    # ...with a start appended it passes...
    start = "(1700000001.000000) vcan0 000#0141\n"
    frames_ok, _ = check(messages, good + [start])
    c = joint_fw_vm_check.Checks()
    joint_fw_vm_check.check_nmt_stop(frames_ok, 1, c)
    expect(not c.failures, f"NMT check: stop, quiesce, stopped heartbeat, start passes ({c.failures})")
    # ...and it fails when RPDO1s go on after the firmware's reaction to the stop.
    tail = [l for l in good if l.split()[2].startswith("201#")][:5]
    moved = [l for l in good if l not in tail]
    late = moved[:-1] + tail + [moved[-1], start]  # after the stopped heartbeat
    frames_late, _ = check(messages, late)
    c = joint_fw_vm_check.Checks()
    joint_fw_vm_check.check_nmt_stop(frames_late, 1, c)
    expect(any("RPDO1 while stopped" in f for f in c.failures),
           f"NMT check: RPDO1 after the stop is reported ({c.failures})")

    print(f"canlog_dbc_selftest: {len(failures)} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
