#!/usr/bin/env python3
"""Judges one vm run of dservo-fw against the stand-in drive on vcan0 (joint_fw_vm.sh).

    joint_fw_vm_check.py --scenario track|nmt --dbc DBC --log CANDUMP.log --config JOINT.yaml
                         --summary FW.json --telemetry FW.csv --drive-log DRIVE.log

The candump log is decoded with the DBC (canlog_dbc.py: ids, DLCs, ranges, E2E CRC and alive
counters) and compared with what the firmware (summary, telemetry) and the drive (its RESULT
line) say they did. Only counts and decoded content are compared, never times.

  track (lockstep): every command and feedback frame on the bus, each position the firmware
    used equal to a decoded TPDO1 position, each voltage it computed equal to the decoded
    RPDO1 voltage within half an LSB, the joint at the goal, small tracking error.
  nmt (realtime, a holding trajectory): after `cansend 000#02<controller>` the firmware sends
    NMT enter pre-operational to its drive and no RPDO1 until `000#01<controller>`; its
    heartbeat says stopped; after the start it configures the drive again and runs.

Exit 0 when every check holds, 1 with one line per failed check.
"""
import argparse
import csv
import json
import math
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import canlog_dbc  # noqa: E402

NMT_START, NMT_STOP, NMT_PREOP = 0x01, 0x02, 0x80
HB_STOPPED, STATE_OPERATION_ENABLED = 4, 4
CW_ENABLE_OPERATION = 0x000F


REST_CYCLES = 10  # the controlled stop's default rest detection (stop.rest_cycles)


def config_number(text, key):
    """A scalar of the joint YAML by key (keys used here are unique in the example configs)."""
    m = re.search(rf"^\s*{re.escape(key)}:\s*([-+0-9.eE]+)\s*(#.*)?$", text, re.M)
    return float(m.group(1)) if m else None


def drive_result(text):
    m = re.search(r"^RESULT (.*)$", text, re.M)
    if not m:
        return {}
    return {k: float(v) for k, v in (w.split("=", 1) for w in m.group(1).split() if "=" in w)}


class Checks:
    def __init__(self):
        self.failures = []
        self.passed = 0

    def expect(self, ok, what):
        if ok:
            self.passed += 1
        else:
            self.failures.append(what)
        return ok


def of_id(frames, can_id):
    return [f for f in frames if f.id == can_id]


def nmt_frames(frames):
    return [f for f in frames if f.id == 0]


def check_nmt_stop(frames, joint, c):
    """The NMT stop/start part of the nmt scenario on decoded frames (also used by the self-test).
    Returns the (stop, start) frame indices into `frames`, or None."""
    controller, drive = 0x40 + joint, joint
    rpdo1, hb = 0x200 + drive, 0x700 + controller
    idx = {id(f): i for i, f in enumerate(frames)}
    addressed = [f for f in nmt_frames(frames) if f.signals["NMT_NodeId"] == controller]
    kinds = [int(f.signals["NMT_Command"]) for f in addressed]
    if not c.expect(kinds == [NMT_STOP, NMT_START],
                    f"NMT commands to node 0x{controller:02X} in the log: {kinds}, "
                    f"expected [stop 2, start 1]"):
        return None
    stop, start = idx[id(addressed[0])], idx[id(addressed[1])]
    window = frames[stop + 1:start]
    preop = [i for i, f in enumerate(window) if f.id == 0 and
             int(f.signals["NMT_Command"]) == NMT_PREOP and f.signals["NMT_NodeId"] == drive]
    if not c.expect(len(preop) == 1,
                    f"{len(preop)} NMT enter-pre-operational frames to drive {drive} between the "
                    f"stop and the start, expected 1 (the firmware quiesces its drive)"):
        return stop, start
    in_flight = sum(1 for f in window[:preop[0]] if f.id == rpdo1)
    after = [f for f in window[preop[0] + 1:] if f.id == rpdo1]
    # NMT stop of a closed loop is a controlled stop first (firmware/app/README.md): a joint at
    # rest ends it after the stop's rest cycles (10 by default), then it quiesces its drive.
    # (Real time in the emulated guest: cycles whose feedback came late are not valid ones, so
    # the rest detection may take up to twice as long.)
    c.expect(in_flight <= 1 + 2 * REST_CYCLES,
             f"{in_flight} RPDO1 between the NMT stop and the firmware's reaction, expected at most "
             f"twice the {REST_CYCLES} cycles of the controlled stop at rest and the one in flight")
    c.expect(not after, f"{len(after)} RPDO1 while stopped (first at log line "
                        f"{after[0].lineno if after else 0})")
    # The drive obeys the firmware's enter-pre-operational: its feedback stops too.
    fb = [f for f in window[preop[0] + 1:] if f.id == 0x180 + drive]
    c.expect(len(fb) <= 1, f"{len(fb)} TPDO1 of drive {drive} after the firmware quiesced it, "
                           f"expected at most the one of the cycle in flight")
    beats = [int(f.signals["HB_State"]) for f in window[preop[0] + 1:] if f.id == hb]
    c.expect(beats and all(b == HB_STOPPED for b in beats),
             f"heartbeats 0x{hb:03X} while stopped: {beats[:10]}, expected at least one, all "
             f"state 4 (stopped)")
    return stop, start


def check_common(c, frames, errors, summary, drive, joint, realtime):
    if realtime:
        # The real-time firmware steps on the drive's SYNC, but in the emulated guest neither
        # process keeps 1 kHz (the stand-in drive's timer overruns by hundreds in a run): a
        # command that goes out after a later SYNC is bound to an earlier cycle: late, counted
        # and refused by the drive. That is timing, reported here; any other violation fails.
        late = [e for e in errors if "bound to the cycle" in e]
        errors = [e for e in errors if "bound to the cycle" not in e]
        print(f"joint_fw_vm_check: {len(late)} commands sent after a later SYNC (real time, refused as late)")
    for e in errors[:20]:
        c.expect(False, f"log: {e}")
    c.expect(not errors, f"{len(errors)} frames of the log violate the DBC/E2E checks")
    c.expect(summary.get("faults") == 0, f"firmware faults: {summary.get('faults')} "
                                         f"({summary.get('faults_by_kind')})")
    rej = summary["frames_rejected"]
    if realtime:
        # A TPDO1 the firmware reads only after a later SYNC (its process not scheduled in
        # time) is judged by the cycle binding (protocol e2e.hpp): 1..7 cycles late it is
        # refused as late, 8..14 as a wrong sequence (counted, never acted on). One exactly 15
        # cycles late carries the counter of the cycle it is read in (the binding's aliasing
        # horizon: the 4-bit counter cannot tell) and is taken for that cycle's frame, whose
        # own frame then counts as repeated. All three come from the guest's timing (a CI run:
        # 23 late, 7 wrong sequence, 1 repeated, with 590 overruns of the drive's timer).
        # Nothing else may be refused.
        timing = rej.get("late", 0) + rej.get("wrong_sequence", 0) + rej.get("repeated", 0)
        c.expect(rej["total"] == timing, f"firmware rejected frames other than late ones: {rej}")
    else:
        c.expect(rej["total"] == 0, f"firmware rejected frames: {rej}")
    c.expect(summary.get("allocations_after_start") == 0,
             f"allocations after start: {summary.get('allocations_after_start')}")
    rpdo1 = of_id(frames, 0x200 + joint)
    tpdo1 = of_id(frames, 0x180 + joint)
    # candump saw every frame each end says it sent.
    c.expect(len(rpdo1) == summary["commands_sent"],
             f"{len(rpdo1)} RPDO1 in the log, the firmware sent {summary['commands_sent']}")
    c.expect(len(tpdo1) == drive.get("tpdo1_sent"),
             f"{len(tpdo1)} TPDO1 in the log, the drive sent {drive.get('tpdo1_sent')}")
    # One command per SYNC (none repeated), none damaged; in real time a command more than 7
    # cycles late reads as a wrong sequence (see above).
    c.expect(drive.get("rpdo1_repeated") == 0 and drive.get("rpdo1_wrong_crc") == 0 and
             (realtime or drive.get("rpdo1_wrong_sequence") == 0),
             f"the drive's RPDO1 checker: repeated {drive.get('rpdo1_repeated')}, wrong_crc "
             f"{drive.get('rpdo1_wrong_crc')}, wrong_sequence {drive.get('rpdo1_wrong_sequence')}")
    return rpdo1, tpdo1


def check_track(c, frames, summary, telemetry, cfg, drive, joint, counts_per_rad_joint, lsb_V):
    rpdo1, tpdo1 = [of_id(frames, 0x200 + joint), of_id(frames, 0x180 + joint)]
    period = cfg["period_s"]
    needed = (cfg["start_s"] + cfg["duration_s"]) / period
    c.expect(summary["running_cycles"] >= needed,
             f"running cycles {summary['running_cycles']}: the trajectory needs {needed:.0f}")
    c.expect(summary["max_abs_error_rad"] < 5e-3, f"max |e| {summary['max_abs_error_rad']} rad")
    c.expect(abs(summary["final_error_rad"]) < 1e-4, f"final e {summary['final_error_rad']} rad")
    syncs = of_id(frames, 0x080)
    c.expect(len(syncs) == drive.get("cycles"),
             f"{len(syncs)} SYNC in the log, the drive ran {drive.get('cycles')} cycles")
    # Positions: every feedback the firmware took in (fresh rows) is a TPDO1 of the log, in
    # order; at most the first TPDO1 after NMT start (the E2E checker's initial frame) is
    # not delivered.
    fresh = [round(float(r["q_rad"]) * counts_per_rad_joint) for r in telemetry if r["fresh"] == "1"]
    logged = [int(f.signals["FB_Position"]) for f in tpdo1]
    c.expect(fresh and 0 <= len(logged) - len(fresh) <= 1 and logged[len(logged) - len(fresh):] == fresh,
             f"firmware positions ({len(fresh)} fresh rows) are not the log's TPDO1 positions "
             f"({len(logged)}) in order")
    if logged:
        q_last = logged[-1] / counts_per_rad_joint
        q_fw = float(telemetry[-1]["q_rad"])
        c.expect(abs(q_last - q_fw) * counts_per_rad_joint <= 1,
                 f"last TPDO1 position {q_last:.6f} rad, the firmware's last q {q_fw:.6f} rad")
        c.expect(abs(q_last - cfg["q1_rad"]) < 2e-3,
                 f"last TPDO1 position {q_last:.6f} rad, the goal is {cfg['q1_rad']} rad")
        c.expect(abs(logged[0] / counts_per_rad_joint - cfg["q0_rad"]) < 2e-3,
                 f"first TPDO1 position {logged[0] / counts_per_rad_joint:.6f} rad, "
                 f"q0 is {cfg['q0_rad']} rad")
    # Voltages: one RPDO1 per telemetry row. The shutdown step sends none: no new SYNC came,
    # and a second command bound to the SYNC answered would be a duplicate.
    c.expect(len(rpdo1) == len(telemetry),
             f"{len(rpdo1)} RPDO1 for {len(telemetry)} telemetry rows (expected one each)")
    worst = 0.0
    for row, f in zip(telemetry, rpdo1):
        worst = max(worst, abs(f.signals["CMD_TargetVoltage"] - float(row["v_c_V"])))
    c.expect(worst <= lsb_V / 2 + 1e-9,
             f"decoded RPDO1 voltage differs from the firmware's v_c by up to {worst:g} V "
             f"(LSB {lsb_V:g} V: is the DBC generated for this voltage_lsb_uV?)")
    peak = max((abs(f.signals["CMD_TargetVoltage"]) for f in rpdo1), default=0.0)
    c.expect(abs(peak - summary["peak_voltage_V"]) <= lsb_V / 2 + 1e-9,
             f"peak decoded voltage {peak:g} V, the firmware's peak {summary['peak_voltage_V']:g} V")
    enabled_cmds = sum(1 for f in rpdo1 if f.signals["CMD_Controlword"] == CW_ENABLE_OPERATION)
    enabled_fb = sum(1 for f in tpdo1 if f.signals["FB_State"] == STATE_OPERATION_ENABLED)
    c.expect(enabled_cmds >= summary["running_cycles"],
             f"{enabled_cmds} RPDO1 with Enable operation for {summary['running_cycles']} running cycles")
    c.expect(enabled_fb >= summary["running_cycles"],
             f"{enabled_fb} TPDO1 in Operation enabled for {summary['running_cycles']} running cycles")


def check_nmt(c, frames, summary, telemetry, joint):
    c.expect(summary["nmt_commands"] == 2, f"nmt_commands {summary['nmt_commands']}, expected 2")
    c.expect(summary["max_abs_error_rad"] < 5e-3, f"max |e| {summary['max_abs_error_rad']} rad")
    found = check_nmt_stop(frames, joint, c)
    if not found:
        return
    _, start = found
    after = frames[start + 1:]
    drive = joint
    restart = [f for f in after if f.id == 0 and int(f.signals["NMT_Command"]) == NMT_START and
               f.signals["NMT_NodeId"] == drive]
    sdo = [f for f in after if f.id == 0x600 + drive]
    c.expect(len(sdo) >= 5, f"{len(sdo)} SDO requests to drive {drive} after the start, "
                            f"expected the configuration again (5 writes)")
    c.expect(len(restart) == 1, f"{len(restart)} NMT start frames to drive {drive} after the start")
    enabled_cmds = [f for f in after if f.id == 0x200 + drive and
                    f.signals["CMD_Controlword"] == CW_ENABLE_OPERATION]
    enabled_fb = [f for f in after if f.id == 0x180 + drive and
                  f.signals["FB_State"] == STATE_OPERATION_ENABLED]
    c.expect(len(enabled_cmds) >= 100 and len(enabled_fb) >= 100,
             f"after the start: {len(enabled_cmds)} RPDO1 with Enable operation, "
             f"{len(enabled_fb)} TPDO1 in Operation enabled (expected >= 100 each)")
    # The firmware's own view: running, then stopped, then running again.
    nodes = [r["node"] for r in telemetry]
    phases = [r["phase"] for r in telemetry]
    first_stop = nodes.index("stopped") if "stopped" in nodes else -1
    c.expect(first_stop > 0 and "running" in phases[:first_stop],
             "telemetry: no running cycle followed by a stopped one")
    c.expect(first_stop > 0 and "running" in phases[first_stop:] and phases[-1] == "running",
             f"telemetry: not running again after the stop (last phase {phases[-1] if phases else None})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", choices=["track", "nmt"], required=True)
    for a in ("dbc", "log", "config", "summary", "telemetry", "drive-log"):
        ap.add_argument(f"--{a}", required=True)
    args = ap.parse_args(argv)
    with open(args.config) as f:
        cfg_text = f.read()
    cfg = {k: config_number(cfg_text, k) for k in
           ("joint", "k_r", "encoder_cpr", "voltage_lsb_uV", "period_s", "q0_rad", "q1_rad",
            "start_s", "duration_s")}
    cfg["encoder_cpr"] = cfg["encoder_cpr"] or 4096
    cfg["voltage_lsb_uV"] = cfg["voltage_lsb_uV"] or 1000
    cfg["period_s"] = cfg["period_s"] or 0.001
    cfg["start_s"] = cfg["start_s"] or 0.0
    joint = int(cfg["joint"])
    with open(args.summary) as f:
        summary = json.load(f)
    with open(args.telemetry) as f:
        telemetry = list(csv.DictReader(f))
    with open(args.drive_log) as f:
        drive = drive_result(f.read())
    _, frames, errors = canlog_dbc.load(args.dbc, args.log)

    c = Checks()
    c.expect(bool(drive), f"no RESULT line in {args.drive_log}")
    c.expect(bool(telemetry), f"no telemetry rows in {args.telemetry}")
    if drive and telemetry:
        check_common(c, frames, errors, summary, drive, joint, args.scenario == "nmt")
        counts_per_rad_joint = cfg["encoder_cpr"] * cfg["k_r"] / (2 * math.pi)
        if args.scenario == "track":
            check_track(c, frames, summary, telemetry, cfg, drive, joint, counts_per_rad_joint,
                        cfg["voltage_lsb_uV"] * 1e-6)
        else:
            check_nmt(c, frames, summary, telemetry, joint)
    ids = sorted({f.id for f in frames})
    print(f"joint_fw_vm_check {args.scenario}: {len(frames)} frames, ids "
          f"{' '.join(f'{i:03X}' for i in ids)}; running_cycles {summary.get('running_cycles')}, "
          f"max_abs_error_rad {summary.get('max_abs_error_rad'):.3g}, nmt_commands "
          f"{summary.get('nmt_commands')}, deadline_misses {summary.get('deadline_misses')}")
    for fail in c.failures:
        print(f"FAIL: {fail}")
    print(f"joint_fw_vm_check {args.scenario}: {c.passed} checks passed, {len(c.failures)} failed")
    return 1 if c.failures else 0


if __name__ == "__main__":
    sys.exit(main())
