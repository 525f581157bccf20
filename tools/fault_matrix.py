#!/usr/bin/env python3
"""The fault matrix: runs each row (a fault injected into a `dservo run` of a scenario),
measures from the run's own files what happened, checks it against the row's bounds, and
prints the matrix.

    tools/fault_matrix.py --build build/release                 # every row, a Markdown table
    tools/fault_matrix.py --build build/release --row NAME      # one row; exit 0 iff it passes
    tools/fault_matrix.py --list                                # the rows and their bounds

What a row measures, all from the run's folder (never from the process that failed):
  detection  cycles from the injection to the first fault the joint's summary names
             (fw*-summary.json, first cycle per kind), or, for a killed process, seconds
             from the kill until `dservo run` had exited (every other process stopped);
  reaction   `dservo run`'s exit status, the fault kinds and whether the joint's drive
             ended disabled (sim-summary.json);
  excursion  the largest |q(k) - q(k0)| of the affected joint's TRUE angle (plant.csv) over
             the cycles k >= k0, where k0 is the detection cycle (a fault) or the joint's last
             command on the bus (a killed process; candump.log);
  drift      the same from 0.1 s after its drive left Operation enabled (held: by its brake,
             or by nothing) to the end of the run;
  lag        late commands and missed cycles (the simulator's counts, `dservo run --json`).
A row passes when every bound it states holds. Exit status: 0 every row run passed, 1 a row
failed, 2 bad arguments.
"""
import argparse
import copy
import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT = os.path.join(ROOT, "host_sim", "scenarios", "puma560-scheme3-ff.yaml")
FAULTS = os.path.join(ROOT, "tests", "faults", "scenarios")
PERIOD_S = 0.001  # every scenario of the matrix runs at 1 kHz


class Row:
    """One row: how the fault is made and what must then hold.

    kind: "kill" (SIGKILL of a process `target` once the plant has written `at_cycle`
          cycles), "stop" (SIGSTOP for `pause_s` from then on, then SIGCONT), "scenario"
          (the fault is in the scenario file: faults:, limits:, payload_change:; or the
          bus fault `bus_rule`, made into a scenario of DEFAULT).
    joint: the joint the fault hits; cycle: the cycle it is injected (scenario rows).
    expect_status: `dservo run`'s exit status; fault_kinds: one of them must be reported
    for `joint` (empty: none may); detect_max: cycles (scenario rows) or seconds (kills);
    excursion_max_rad: bound on the excursion after the fault; ended_disabled: the joint's
    drive must end disabled (True), enabled (False) or either (None). cycle "plant-speed" /
    "plant-position": the injection is the first cycle the joint's TRUE speed / angle
    (plant.csv) is beyond `limit` (the limit the scenario gives its firmware).
    not_silent: the bus-fault bound (below). needs: what the row waits for.
    names_joint: `dservo run` must name the joint among its problems; says: and say this of it
        (a regular expression)
    (a text in one of that joint's problem lines). sdo_refused: the SDO
    writes the joint's drive must have refused in motion (abort 0x08000022: sim-summary.json's
    count and the answers in candump.log). true_error_vs_clean: bound on the joint's TRUE
    tracking error (max |q_d - q| of telemetry.csv's q_d against plant.csv's q) as a ratio of
    the clean run's (DEFAULT, run once by the matrix).
    """

    def __init__(self, name, what, kind, joint, expect_status, scenario=DEFAULT, target=None, at_cycle=0,
                 pause_s=0.0, cycle=None, fault_kinds=(), detect_max=None, excursion_max_rad=None,
                 ended_disabled=None, error_max_rad=None, lag_max=None, needs=None, bus_rule=None, not_silent=False, limit=None, drift_max_rad=None,
                 early_ok=False, names_joint=False, sdo_refused=None, true_error_vs_clean=None, says=None):
        self.name, self.what, self.kind, self.joint = name, what, kind, joint
        self.expect_status, self.scenario, self.target, self.at_cycle = expect_status, scenario, target, at_cycle
        self.pause_s, self.cycle, self.fault_kinds = pause_s, cycle, tuple(fault_kinds)
        self.detect_max, self.excursion_max_rad, self.ended_disabled = detect_max, excursion_max_rad, ended_disabled
        self.error_max_rad, self.lag_max, self.needs = error_max_rad, lag_max, needs
        self.bus_rule, self.not_silent, self.limit = bus_rule, not_silent, limit
        self.drift_max_rad = drift_max_rad
        self.early_ok = early_ok
        self.names_joint, self.sdo_refused, self.true_error_vs_clean = names_joint, sdo_refused, true_error_vs_clean
        self.says = says


def f(name):
    return os.path.join(FAULTS, name)


# The rows. `needs` names what a row waits for: such a row is run and shown, but it is not
# one of the fault tier's tests until that lands (tests/faults/CMakeLists.txt lists the
# tier's rows).
# The shipped brakes hold twice the motor's peak torque (host_sim/README.md, the sizing rule):
# 20 kg on the PUMA (8x its rating) pulls the elbow harder than its motor can push (74.1 N m
# peak: the joint saturates at its 6 A and is dragged off, the saturation fault), and its
# 150 N m brake holds it once the drive is off.
ROWS = [
    # A killed process: the run ends within 1 s; the joint moves on for at most the cycles the
    # plant runs before the simulator is stopped: 2 cycles at the move's peak speed, 1.9 rad/s.
    Row("firmware-killed", "SIGKILL of joint 2's dservo-fw mid-move", "kill", 2, 1, target="fw2", at_cycle=800,
        detect_max=1.0, excursion_max_rad=2 * 1.9e-3),
    Row("simulator-killed", "SIGKILL of dservo-sim mid-move", "kill", 2, 1, target="sim", at_cycle=800,
        detect_max=1.0),
    Row("broker-killed", "SIGKILL of dservo-canbus mid-move", "kill", 2, 1, target="broker", at_cycle=800,
        detect_max=1.0, excursion_max_rad=2 * 1.9e-3),
    Row("velocity-limit", "joint 2 configured to 1.0 rad/s, its move peaks at 1.3 rad/s", "scenario", 2, 3,
        scenario=f("velocity-limit.yaml"), fault_kinds=("velocity_limit",), ended_disabled=True,
        cycle="plant-speed", limit=1.0, detect_max=2),
    Row("velocity-limit-expected", "the same, the scenario's expect: names the fault and its window", "scenario", 2, 0,
        scenario=f("velocity-limit-expected.yaml"), fault_kinds=("velocity_limit",), ended_disabled=True,
        cycle="plant-speed", limit=1.0, detect_max=2),
    Row("velocity-limit-stop", "the same; the joint's stop once it faulted", "scenario", 2, 3,
        scenario=f("velocity-limit.yaml"), fault_kinds=("velocity_limit",), ended_disabled=True,
        cycle="plant-speed", limit=1.0, detect_max=2, drift_max_rad=3e-3),
    Row("firmware-stopped-1s", "SIGSTOP of joint 2's dservo-fw for 1 s mid-move", "stop", 2, 3, target="fw2",
        at_cycle=800, pause_s=1.0),
    Row("firmware-stopped-50ms", "SIGSTOP of joint 2's dservo-fw for 50 ms mid-move", "stop", 2, 0, target="fw2",
        at_cycle=800, pause_s=0.05, error_max_rad=1.01 * 0.000449, lag_max=0),
    # Only a load beyond the drive can pull a tracking joint past its limit, so the saturation
    # supervision may fire before the true angle crosses q_max: detection is "no later than 2
    # cycles after the crossing" (a negative count: before it).
    Row("position-limit", "joint 3 configured to q_max = -0.4 rad, a 20 kg payload at 1.0 s pulls it past", "scenario", 3, 3,
        scenario=f("position-limit.yaml"), fault_kinds=("position_limit", "saturation"), ended_disabled=True,
        cycle="plant-position", limit=-0.4, detect_max=2, early_ok=True),
    Row("position-limit-stop", "the same; the joint's stop once it faulted", "scenario", 3, 3,
        scenario=f("position-limit.yaml"), fault_kinds=("position_limit", "saturation"), ended_disabled=True,
        cycle="plant-position", limit=-0.4, detect_max=2, early_ok=True, drift_max_rad=3e-3),
    Row("frozen-encoder", "joint 2's encoder frozen for 200 cycles from cycle 800", "scenario", 2, 3,
        scenario=f("frozen-encoder.yaml"), fault_kinds=("feedback_frozen", "implausible_feedback"), cycle=800,
        detect_max=50, ended_disabled=True, drift_max_rad=3e-3,
        needs=None),
    Row("jumping-encoder", "joint 2's encoder 0.117 rad off in cycle 800", "scenario", 2, 3,
        scenario=f("jumping-encoder.yaml"), fault_kinds=("implausible_feedback", "feedback_jump"), cycle=800,
        detect_max=1, ended_disabled=True, drift_max_rad=3e-3,
        needs=None),
    Row("stall", "joint 2's motor blocked from cycle 800", "scenario", 2, 3,
        scenario=f("stall.yaml"), fault_kinds=("following_error", "saturation", "feedback_frozen"), cycle=800,
        detect_max=100, ended_disabled=True, drift_max_rad=3e-3,
        needs=None),
    Row("drive-fault", "joint 2's drive to Fault (0x2310) in cycle 800", "scenario", 2, 3,
        scenario=f("drive-fault.yaml"), fault_kinds=("drive_fault",), cycle=800,
        detect_max=2, ended_disabled=True, drift_max_rad=3e-3,
        needs=None),
    Row("drive-reset", "joint 2's drive resets in cycle 800", "scenario", 2, 3,
        scenario=f("drive-reset.yaml"), fault_kinds=("drive_reset", "drive_heartbeat"), cycle=800,
        detect_max=5, ended_disabled=True, drift_max_rad=3e-3,
        needs=None),
    # A broadcast NMT reset node (000#8100) mid-move from another node resets every drive and
    # every controller at once: each drive opens its power stage and engages its brake (the drive
    # reset is an STO: no drive is left to decelerate along a ramp), each firmware sees its
    # feedback stop within feedback_missing_cycles (5), brings its drive up again and holds where
    # the joint came to rest, never rejoining the moving trajectory. Excursion: the joint coasts
    # at its speed at the reset (<= 1.9 rad/s, the moves' peak) for the brake's 20 ms engage
    # delay (<= 38 mrad), then the brake stops it within 40 ms (measured 31..36 ms on the three
    # joints, 2026-12-15), at most 1.9 rad/s x 40 ms / 2 = 38 mrad more: 76 mrad. Drift once
    # held <= 3 mrad (rejoining the trajectory would move it by hundreds of mrad). The NMT frame
    # comes from another node during cycle 800: a firmware that has already stepped cycle 800
    # when it arrives takes it with the next SYNC's frames, in cycle 801 (seen once in 2 runs of
    # the whole tier on 2026-12-15, joint 1); so the stop begins in cycle 800 or 801.
    *[Row(f"nmt-reset-all-joint{j}", f"a broadcast NMT reset node (000#8100) by another node in cycle 800; joint {j}", "scenario", j, 3,
          scenario=f("nmt-reset-all.yaml"), fault_kinds=("feedback_missing", "drive_reset", "drive_heartbeat"), cycle=800,
          detect_max=5, names_joint=True, says=r"its stop began with an NMT reset node \(0x81\) at cycle 80[01]:",
          excursion_max_rad=2 * 1.9 * 0.020, drift_max_rad=3e-3) for j in (1, 2, 3)],
    # An SDO write of 0x2012 (the voltage resolution: 10x the commands) to joint 2's drive in
    # Operation enabled mid-move: refused with 0x08000022, counted, and the motion unchanged.
    Row("sdo-write-in-motion", "an SDO write of 0x2012 (1000 -> 100 uV per LSB) to joint 2's drive in cycle 800, mid-move", "scenario", 2, 0,
        scenario=f("sdo-write-in-motion.yaml"), sdo_refused=1, true_error_vs_clean=1.01, lag_max=0,
        error_max_rad=1.01 * 0.000449, ended_disabled=False),
    Row("payload-20kg", "a 20 kg payload at 1.0 s, beyond the arm's rating", "scenario", 3, 3,
        scenario=f("payload-20kg.yaml"), fault_kinds=("following_error", "saturation"), cycle=1000,
        detect_max=250, ended_disabled=True, drift_max_rad=3e-3,
        needs=None),
]


def split_held(rows):
    """A row that bounds the drift once held becomes two: its detection and reaction, and
    NAME-held, the drift bound (what the brake holds)."""
    out = []
    for r in rows:
        if r.drift_max_rad is None or r.needs or r.name.endswith("-stop") or r.name.startswith("nmt-reset-all"):
            out.append(r)
            continue
        held = copy.copy(r)
        held.name, held.what = r.name + "-held", r.what + "; the drift once held"
        r.drift_max_rad = None
        out += [r, held]
    return out


ROWS = split_held(ROWS)


# The bus's faults on each cyclic frame, every kind at 1, 10 and 50 %: joint 2's frames (SYNC:
# everyone's). Bound: nothing silent. Either the run stays within the default scenario's
# tracking bound (2 mrad, tests/e2e) with no lag and exits 0 (damaged frames are counted in the
# table's `rejected`), or it says what happened: exit 3, naming the joint (a fault or the lag).
# Duplicated and delayed commands at 1 and 10 %: the clean run (max |e| within 1 % of it).
# A delayed frame is held 1.5 periods: it arrives in the next cycle, late.
CLEAN_MAX_ERROR_RAD = {1: 0.000937, 2: 0.000449, 3: 0.000596}  # the clean run's, `dservo run` of DEFAULT (2026-12-15)
TRACKING_BOUND_RAD = 2e-3
OPERATION_ENABLED = 4  # CiA 402 state code in plant.csv's drive_state
HOLD_CYCLES = 100      # 0.1 s after the drive left Operation enabled: at rest, the brake engaged
for frame in ("rpdo1", "tpdo1", "sync"):
    for kind in ("drop", "corrupt", "duplicate", "delay"):
        for pct in (1, 10, 50):
            rule = {"kind": kind, "rate": pct / 100.0, "frame": frame}
            if frame != "sync":
                rule["joint"] = 2
            if kind == "delay":
                rule["us"] = 1500
            whose = "the SYNCs" if frame == "sync" else f"joint 2's {frame.upper()}"
            done = {"drop": "dropped", "corrupt": "corrupted", "duplicate": "duplicated", "delay": "delayed 1.5 ms"}[kind]
            # A duplicated or (within the cycle) delayed command is never acted on twice nor
            # late: at 1 and 10 % the run must be the clean one, no lag, exit 0.
            strict = frame == "rpdo1" and kind in ("duplicate", "delay") and pct <= 10
            ROWS.append(Row(f"{frame}-{kind}-{pct}", f"{pct} % of {whose} {done} by the bus", "scenario", 2,
                            0 if strict else None, scenario=None, bus_rule=rule, not_silent=not strict,
                            error_max_rad=1.01 * CLEAN_MAX_ERROR_RAD[2] if strict else None, lag_max=0 if strict else None,
                            needs=None))


def scenario_with_bus_fault(row, workdir):
    """DEFAULT with the row's bus fault (bus_faults:) and a short cycle deadline."""
    lines = []
    with open(DEFAULT) as fh:
        for line in fh:
            if line.startswith("name:"):
                line = f"name: fault-{row.name}\n"
            elif line.startswith("model:"):
                model = line.split(":", 1)[1].strip()
                line = f"model: {os.path.normpath(os.path.join(os.path.dirname(DEFAULT), model))}\n"
            lines.append(line)
    rule = ", ".join(f"{k}: {v}" for k, v in row.bus_rule.items())
    # A lost cycle closes after 20 ms (the simulator's default 200 ms would make a run of
    # 1000 lost cycles take 200 s); its count is the same.
    lines += [f"bus_faults:\n  - {{{rule}}}\n", "cycle_deadline_ms: 20\n"]
    path = os.path.join(workdir, row.name + ".yaml")
    os.makedirs(workdir, exist_ok=True)
    with open(path, "w") as fh:
        fh.writelines(lines)
    return path


def pids_of(pattern_parts):
    """Processes whose command line holds every part (ours: they name our output folder)."""
    out = []
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            with open(f"/proc/{p}/cmdline", "rb") as fh:
                cmd = fh.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if all(x in cmd for x in pattern_parts):
            out.append(int(p))
    return out


def plant_rows(out):
    rows = {}
    path = os.path.join(out, "plant.csv")
    if not os.path.exists(path):
        return rows
    with open(path) as fh:
        for r in csv.DictReader(fh):
            try:
                rows.setdefault(int(r["joint"]), []).append(
                    (int(r["cycle"]), float(r["q_rad"]), float(r["qd_rad_s"]), int(r["drive_state"])))
            except (KeyError, ValueError, TypeError):
                continue  # a last line cut short
    return rows


def last_command_cycle(out, joint):
    """The cycle of the last RPDO1 (0x200 + node) of `joint` on the bus (lockstep: time/period)."""
    last = None
    path = os.path.join(out, "candump.log")
    if not os.path.exists(path):
        return None
    want = "%03X#" % (0x200 + joint)
    with open(path) as fh:
        for line in fh:
            if want in line.upper():
                try:
                    last = int(round(float(line[1:line.index(")")]) / PERIOD_S))
                except ValueError:
                    pass
    return last


def true_tracking_error(out, joint):
    """max |q_d(k) - q(k)| of `joint`: q_d from the firmware's telemetry.csv, q the TRUE angle
    at the end of the same cycle (plant.csv)."""
    q_d, err = {}, None
    try:
        with open(os.path.join(out, "telemetry.csv")) as fh:
            for r in csv.DictReader(fh):
                if int(r["joint"]) == joint:
                    q_d[int(r["cycle"])] = float(r["q_d_rad"])
    except (OSError, KeyError, ValueError):
        return None
    for c, q, _, _ in plant_rows(out).get(joint, []):
        if c in q_d:
            e = abs(q_d[c] - q)
            err = e if err is None else max(err, e)
    return err


_clean = {}


def clean_true_error(build, workdir, joint):
    """The clean run's (DEFAULT, no fault) true tracking error of `joint`, run once."""
    if "out" not in _clean:
        out = os.path.join(workdir, "clean")
        shutil.rmtree(out, ignore_errors=True)
        dservo = os.path.join(build, "tools", "dservo", "dservo")
        subprocess.run([dservo, "run", DEFAULT, "--no-plot", "--quiet", "--out", out],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600)
        _clean["out"] = out
    return true_tracking_error(_clean["out"], joint)


def sdo_refusals(out, joint):
    """The joint's drive's count of SDO writes refused in motion (sim-summary.json) and the
    abort answers 0x08000022 on its SDO answer id in candump.log."""
    count = None
    try:
        with open(os.path.join(out, "sim-summary.json")) as fh:
            for j in json.load(fh).get("joints", []):
                if j.get("joint") == joint:
                    count = j.get("sdo_refused_in_motion")
    except (OSError, ValueError):
        pass
    aborts = 0
    want = "%03X#80" % (0x580 + joint)
    try:
        with open(os.path.join(out, "candump.log")) as fh:
            for line in fh:
                u = line.upper()
                at = u.find(want)
                # abort: 0x80, index, sub, then the code little-endian: 22 00 00 08
                if at >= 0 and u[at + 12:at + 20] == "22000008":
                    aborts += 1
    except OSError:
        pass
    return count, aborts


def run_row(row, build, workdir):
    out = os.path.join(workdir, row.name)
    shutil.rmtree(out, ignore_errors=True)
    dservo = os.path.join(build, "tools", "dservo", "dservo")
    scenario = row.scenario or scenario_with_bus_fault(row, workdir)
    cmd = [dservo, "run", scenario, "--json", "--no-plot", "--quiet", "--out", out]
    res = {"row": row, "out": out}
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t_fault = None
    if row.kind in ("kill", "stop"):
        # The process by what only its command line holds: the broker's bus is named after
        # dservo run's pid, the simulator writes plant.csv into `out`, a firmware reads its
        # jointN.yaml there.
        if row.target == "broker":
            need = ["dservo-canbus", f"dservo-{proc.pid} "]
        elif row.target == "sim":
            need = ["dservo-sim", os.path.join(out, "plant.csv")]
        else:
            need = ["dservo-fw", os.path.join(out, f"joint{row.target[2:]}.yaml")]
        # Mid-move: once the plant has written `at_cycle` cycles (plant.csv grows as it runs).
        deadline = time.monotonic() + 30
        plant = os.path.join(out, "plant.csv")
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with open(plant, "rb") as fh:
                    if fh.read().count(b"\n") > row.at_cycle * 3:
                        break
            except OSError:
                pass
            time.sleep(0.002)
        victims = pids_of(need)
        if victims:
            t_fault = time.monotonic()
            sig = signal.SIGKILL if row.kind == "kill" else signal.SIGSTOP
            for p in victims:
                os.kill(p, sig)
            if row.kind == "stop":
                time.sleep(row.pause_s)
                for p in victims:
                    try:
                        os.kill(p, signal.SIGCONT)
                    except ProcessLookupError:
                        pass
    stdout, stderr = proc.communicate(timeout=600)
    t_end = time.monotonic()
    res["status"] = proc.returncode
    res["stderr"] = stderr.strip()
    with open(os.path.join(out, "dservo-run.txt"), "w") as fh:
        fh.write(" ".join(cmd) + f"\nexit {proc.returncode}\n" + stderr)
    res["ended_after_kill_s"] = (t_end - t_fault) if (t_fault is not None and row.kind == "kill") else None
    time.sleep(0.05)
    # Every process the run started: the simulator and the firmware name `out`, the broker
    # names the bus after dservo run's pid.
    res["orphans"] = len(set(pids_of(["dservo", out]) + pids_of(["dservo-canbus", f"dservo-{proc.pid} "])))
    if row.true_error_vs_clean is not None:
        res["true_error_rad"] = true_tracking_error(out, row.joint)
        res["clean_true_error_rad"] = clean_true_error(build, workdir, row.joint)
    try:
        res["json"] = json.loads(stdout[stdout.index("{"):])
    except ValueError:
        res["json"] = {}
    measure(row, res)
    return res


def measure(row, res):
    out, js = res["out"], res["json"]
    joint = next((j for j in js.get("joints", []) if j.get("joint") == row.joint), {})
    res["joint"] = joint
    faults = [x for x in joint.get("faults", []) if not x.get("after_run")]
    res["faults"] = faults
    if row.sdo_refused is not None:
        res["sdo_refused"], res["sdo_aborts"] = sdo_refusals(out, row.joint)
    res["lag"] = (joint.get("late_commands", 0) or 0) + max(joint.get("missed_cycles", 0) or 0,
                                                            joint.get("joint_missed_cycles", 0) or 0)
    rows = plant_rows(out).get(row.joint, [])
    res["plant_cycles"] = len(rows)
    # The injection cycle: given, or (speed limit) the first cycle the TRUE speed is over the
    # configured limit (plant.csv, the simulator's state, not the firmware's estimate).
    inject = row.cycle
    if inject == "plant-speed":
        inject = next((c for c, _, qd, _ in rows if abs(qd) > row.limit), None)
    elif inject == "plant-position":
        inject = next((c for c, q, _, _ in rows if q > row.limit), None)
    res["inject_cycle"] = inject
    first = [x["first_cycle"] for x in faults if x.get("first_cycle") is not None and
             (not row.fault_kinds or x["kind"] in row.fault_kinds)]
    res["fault_cycle"] = min(first) if first else None
    res["detect_cycles"] = (res["fault_cycle"] - inject) if (first and inject is not None) else None
    k0 = None
    if row.kind == "kill" and row.target == "sim":
        k0 = None  # the plant is the simulator: nothing moves after it
    elif row.kind == "kill":
        k0 = last_command_cycle(out, row.joint)
    elif res["fault_cycle"] is not None:
        k0 = res["fault_cycle"]
    res["k0"] = k0
    if k0 is not None and rows:
        after = [q for c, q, _, _ in rows if c >= k0]
        # No plant cycle at or after k0: the plant did not run on once the joint's last command
        # came (lockstep: it waits for every joint), so nothing moved.
        res["excursion_rad"] = max(abs(q - after[0]) for q in after) if after else 0.0
    else:
        res["excursion_rad"] = None
    # Drift once held: from HOLD_CYCLES after the joint's drive left Operation enabled (after
    # the fault) to the end of the run: what the brake (or nothing) holds.
    res["drift_rad"] = None
    if k0 is not None:
        off = next((c for c, _, _, st in rows if c >= k0 and st != OPERATION_ENABLED), None)
        held = [q for c, q, _, _ in rows if off is not None and c >= off + HOLD_CYCLES]
        if held:
            res["drift_rad"] = max(abs(q - held[0]) for q in held)
    check(row, res)


def check(row, res):
    bad = []
    if row.not_silent:
        e = res["joint"].get("max_abs_error_rad")
        # The row is about joint 2: exit 3 for another joint's problem alone does not make it silent.
        clean = res["status"] in (0, 3) and res["lag"] == 0 and not res["faults"] and e is not None and e <= TRACKING_BOUND_RAD
        said = res["status"] == 3 and any(f"joint {row.joint}" in p for p in res["json"].get("outcome", {}).get("problems", []))
        if not (clean or said):
            bad.append(f"silent: exit {res['status']}, lag {res['lag']}, max |e| {e} rad (bound {TRACKING_BOUND_RAD} rad)")
    if row.expect_status is not None and res["status"] != row.expect_status:
        bad.append(f"exit {res['status']}, expected {row.expect_status}")
    if res["orphans"]:
        bad.append(f"{res['orphans']} processes left running")
    kinds = [x["kind"] for x in res["faults"]]
    if row.fault_kinds and not any(k in row.fault_kinds for k in kinds):
        bad.append(f"no fault {' or '.join(row.fault_kinds)} (reported: {', '.join(kinds) or 'none'})")
    if row.kind == "kill":
        t = res["ended_after_kill_s"]
        if t is None:
            bad.append("the process to kill was not found")
        elif row.detect_max is not None and t > row.detect_max:
            bad.append(f"the run ended {t:.3f} s after the kill (bound {row.detect_max} s)")
        if res["plant_cycles"] == 0:
            bad.append("plant.csv lost")
    elif row.detect_max is not None:
        d = res["detect_cycles"]
        if d is None:
            bad.append("not detected")
        elif (d < 0 and not row.early_ok) or d > row.detect_max:
            bad.append(f"detected {d} cycles after the injection (bound {'..' if row.early_ok else '0..'}{row.detect_max})")
    if row.ended_disabled is not None and bool(res["joint"].get("ended_disabled")) != row.ended_disabled:
        bad.append("the drive ended " + ("enabled" if row.ended_disabled else "disabled"))
    if row.excursion_max_rad is not None:
        x = res["excursion_rad"]
        if x is None:
            bad.append("no excursion measured")
        elif x > row.excursion_max_rad:
            bad.append(f"excursion {x * 1e3:.1f} mrad > {row.excursion_max_rad * 1e3:.1f} mrad")
    if row.drift_max_rad is not None:
        x = res["drift_rad"]
        if x is None:
            bad.append("no drift measured (the drive never left Operation enabled)")
        elif x > row.drift_max_rad:
            bad.append(f"drift once held {x * 1e3:.1f} mrad > {row.drift_max_rad * 1e3:.1f} mrad")
    if row.error_max_rad is not None:
        e = res["joint"].get("max_abs_error_rad")
        if e is None or e > row.error_max_rad:
            bad.append(f"max |e| {e} rad > {row.error_max_rad:.6g} rad")
    if row.names_joint and not any(p.startswith(f"joint {row.joint}:") for p in res["json"].get("outcome", {}).get("problems", [])):
        bad.append(f"dservo run did not name joint {row.joint} among its problems")
    if row.says and not any(p.startswith(f"joint {row.joint}:") and re.search(row.says, p)
                            for p in res["json"].get("outcome", {}).get("problems", [])):
        bad.append(f"dservo run did not say of joint {row.joint}: {row.says}")
    if row.sdo_refused is not None and (res["sdo_refused"] != row.sdo_refused or res["sdo_aborts"] != row.sdo_refused):
        bad.append(f"SDO writes refused in motion: counted {res['sdo_refused']}, 0x08000022 answers {res['sdo_aborts']} (expected {row.sdo_refused})")
    if row.true_error_vs_clean is not None:
        e, e0 = res.get("true_error_rad"), res.get("clean_true_error_rad")
        if e is None or e0 is None or e > row.true_error_vs_clean * e0:
            bad.append(f"true tracking error {e} rad, the clean run's {e0} rad (bound {row.true_error_vs_clean}x)")
    if row.lag_max is not None and res["lag"] > row.lag_max:
        bad.append(f"lag {res['lag']} cycles > {row.lag_max}")
    res["problems"] = bad
    res["passed"] = not bad


def table(results):
    lines = ["| row | fault | detection | reaction (exit, faults, drive at the end) | excursion after the fault | drift once held | lag (late + missed) | bounds |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results:
        row = r["row"]
        if row.kind == "kill":
            det = f"run ended {r['ended_after_kill_s']:.3f} s after the kill" if r["ended_after_kill_s"] is not None else "-"
        else:
            det = f"{r['detect_cycles']} cycles (fault at {r['fault_cycle']})" if r["detect_cycles"] is not None else (
                f"fault at {r['fault_cycle']}" if r["fault_cycle"] is not None else "none")
        kinds = ", ".join(f"{x['kind']}@{x['first_cycle']}" for x in r["faults"]) or "no fault"
        if row.sdo_refused is not None:
            kinds += f", {r['sdo_refused']} SDO write refused (0x08000022 answers: {r['sdo_aborts']})"
        if row.true_error_vs_clean is not None and r.get("true_error_rad") is not None and r.get("clean_true_error_rad"):
            kinds += (f", true max \\|e\\| {r['true_error_rad'] * 1e3:.4f} mrad vs the clean run's "
                      f"{r['clean_true_error_rad'] * 1e3:.4f} mrad")
        end = "disabled" if r["joint"].get("ended_disabled") else ("enabled" if r["joint"] else "?")
        exc = f"{r['excursion_rad'] * 1e3:.2f} mrad" if r["excursion_rad"] is not None else "-"
        drift = f"{r['drift_rad'] * 1e3:.2f} mrad" if r["drift_rad"] is not None else "-"
        verdict = "pass" if r["passed"] else "FAIL: " + "; ".join(r["problems"])
        if row.needs:
            verdict += f" (waits for {row.needs})"
        lines.append(f"| {row.name} | {row.what} | {det} | exit {r['status']}, {kinds}, {end} | {exc} | {drift} | {r['lag']} | {verdict} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build", "release"), help="the build folder")
    ap.add_argument("--row", action="append", help="run only this row (repeatable)")
    ap.add_argument("--out", help="folder for the runs (default: a temporary one, removed)")
    ap.add_argument("--list", action="store_true", help="list the rows and exit")
    ap.add_argument("--tier-rows", action="store_true", help="print the rows the fault tier runs (those that wait for nothing)")
    a = ap.parse_args()
    names = [r.name for r in ROWS]
    if a.tier_rows:
        print("\n".join(r.name for r in ROWS if not r.needs))
        return 0
    if a.list:
        for r in ROWS:
            print(f"{r.name}: {r.what}" + (f" (waits for {r.needs})" if r.needs else ""))
        return 0
    for n in a.row or []:
        if n not in names:
            print(f"fault_matrix.py: --row {n}: no such row (rows: {', '.join(names)})", file=sys.stderr)
            return 2
    if not os.path.exists(os.path.join(a.build, "tools", "dservo", "dservo")):
        print(f"fault_matrix.py: --build {a.build}: no tools/dservo/dservo there (build it first)", file=sys.stderr)
        return 2
    work = a.out or tempfile.mkdtemp(prefix="dservo-faults-")
    rows = [r for r in ROWS if not a.row or r.name in a.row]
    results = []
    for r in rows:
        res = run_row(r, a.build, work)
        results.append(res)
        if a.row:
            print(f"{r.name}: {'pass' if res['passed'] else 'FAIL'}: " + ("; ".join(res["problems"]) or "every bound holds"))
            print(f"  exit {res['status']}, faults {res['faults']}, detection {res['detect_cycles']} cycles / "
                  f"{res['ended_after_kill_s']} s, excursion {res['excursion_rad']} rad, lag {res['lag']}")
            if res["stderr"]:
                print("  dservo run said: " + res["stderr"].replace("\n", "\n    "))
    print(table(results))
    if not a.out:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if all(r["passed"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
