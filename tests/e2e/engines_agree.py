#!/usr/bin/env python3
"""The two engines of `dservo run` give the same run, byte for byte.

    engines_agree.py --dservo BUILD/tools/dservo/dservo --scenario SCENARIO.yaml --work DIR

Runs the scenario with `--engine processes` (the bus broker, dservo-sim, one dservo-fw per
joint) and with `--engine inproc` (all of it in one process), then compares:
  - telemetry.csv, plant.csv and every fw<j>.csv byte for byte;
  - candump.log from the first SYNC on, line for line, in the same order (the bus name, which
    differs, replaced): both are on the bus's virtual time;
  - the exit status and the table of `--json` (errors, voltages, faults, lag, end state).
Before comparing it checks that the comparison itself notices a change: a copy of plant.csv
with one character changed must differ. Exit 0 when everything agrees, 1 otherwise (one line
per difference), 77 (skipped, with the reason) for a scenario the in-process engine refuses.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys

SKIPPED = 77  # the CTest SKIP_RETURN_CODE
# Scenarios whose run with processes is not one run: the wall clock decides between outcomes
# the lockstep contract allows. Compared, they would test the machine's scheduling.
PROCESS_RACES = {
    "nmt-reset-all.yaml":
        "the injected NMT reset of cycle 800 follows the drives' feedback on the bus, so with "
        "processes a controller takes it before or after its step of cycle 800 as its reads "
        "happen to fall (a fresh-clone CI run at -j2: joint 3 one cycle later than in process), "
        "and the controllers that then step on expired feedback waits reach the bus in their "
        "timeouts' order (three runs here: three orders)",
}
TABLE_KEYS = ("joint", "max_abs_error_rad", "rms_error_rad", "final_error_rad", "peak_voltage_V",
              "missed_cycles", "late_commands", "frames_rejected", "faults", "emcy",
              "ended_disabled", "final_drive_state")


def run(dservo, scenario, engine, out):
    if os.path.isdir(out):
        shutil.rmtree(out)
    p = subprocess.run([dservo, "run", scenario, "--engine", engine, "--out", out, "--json",
                        "--no-plot", "--quiet"], capture_output=True, text=True, timeout=900)
    try:
        result = json.loads(p.stdout)
    except json.JSONDecodeError:
        result = None
    return p.returncode, result, p.stderr


def read(path):
    with open(path, "rb") as f:
        return f.read()


def cycle_lines(path):
    """The candump log from the first SYNC (id 080) on, the interface name taken out. In the
    first cycle a controller's heartbeat (0x741..0x77F) counts once, where it is last: before
    the first SYNC each controller announces itself every 100 ms of the wall clock, and with
    processes an announcement sent before the controller saw the SYNC may reach the bus after
    it. Every later line counts, in its order."""
    lines = [re.sub(r"^(\(\S+\)) \S+ ", r"\1 BUS ", x) for x in read(path).decode().splitlines()]
    first = next((i for i, x in enumerate(lines) if " 080#" in x), None)
    if first is None:
        return []
    lines = lines[first:]
    t0 = lines[0].split()[0]
    cycle0 = [x for x in lines if x.split()[0] == t0]
    rest = lines[len(cycle0):]

    def controller_heartbeat(x):
        frame = x.split()[2]
        return 0x741 <= int(frame.split("#")[0], 16) <= 0x77F

    kept = [x for i, x in enumerate(cycle0) if not (controller_heartbeat(x) and x in cycle0[i + 1:])]
    return kept + rest


def first_difference(a, b):
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return i
    return min(len(a), len(b)) if len(a) != len(b) else -1


def compare(dir_a, dir_b, problems):
    names = ["telemetry.csv", "plant.csv"] + sorted(
        f for f in os.listdir(dir_a) if re.fullmatch(r"fw\d+\.csv", f))
    for name in names:
        pa, pb = os.path.join(dir_a, name), os.path.join(dir_b, name)
        if not os.path.exists(pb):
            problems.append(f"{name}: missing from the inproc run")
            continue
        a, b = read(pa), read(pb)
        if not a:
            problems.append(f"{name}: empty in the processes run")
        if a != b:
            at = first_difference(a.splitlines(), b.splitlines())
            problems.append(f"{name}: differs ({len(a)} vs {len(b)} bytes), first at line {at + 1}")
    ca, cb = cycle_lines(os.path.join(dir_a, "candump.log")), cycle_lines(os.path.join(dir_b, "candump.log"))
    if not ca:
        problems.append("candump.log: no SYNC in the processes run")
    if ca != cb:
        at = first_difference(ca, cb)
        problems.append(f"candump.log: differs from the first SYNC on ({len(ca)} vs {len(cb)} lines), "
                        f"first at line {at + 1} of the cycles: {ca[at] if at < len(ca) else '-'} vs "
                        f"{cb[at] if at < len(cb) else '-'}")


def lag_counters(d):
    """What a wall-clock wait leaves in the summaries: cycles the simulator closed at its
    deadline, SYNCs a firmware skipped, steps a firmware took without new feedback."""
    out = {}
    try:
        sim = json.loads(read(os.path.join(d, "sim-summary.json")))
        for j in sim.get("joints", []):
            out[f"joint {j.get('joint')} missed_cycles"] = j.get("missed_cycles")
        for f in sorted(os.listdir(d)):
            if re.fullmatch(r"fw\d+-summary\.json", f):
                fw = json.loads(read(os.path.join(d, f)))
                out[f"{f} deadline_misses"] = fw.get("deadline_misses")
                out[f"{f} feedback.no_new_data"] = fw.get("feedback", {}).get("no_new_data")
    except (OSError, ValueError):
        out["summaries"] = "unreadable"
    return out


def waited_on_the_wall_clock(dir_p, dir_i):
    """The lag counters in which the processes run differs from the in-process one ("" none)."""
    a, b = lag_counters(dir_p), lag_counters(dir_i)
    return ", ".join(f"{k}: {a.get(k)} vs {b.get(k)}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dservo", required=True)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--work", required=True)
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    dir_p, dir_i = os.path.join(a.work, "processes"), os.path.join(a.work, "inproc")
    rc_i, res_i, err_i = run(a.dservo, a.scenario, "inproc", dir_i)
    if rc_i == 2 and "in-process engine" in err_i:
        # A scenario the in-process engine refuses (bus faults, realtime): reported as skipped.
        print(f"skipped: {err_i.strip()}")
        return SKIPPED
    race = PROCESS_RACES.get(os.path.basename(a.scenario))
    if race:
        print(f"skipped: {os.path.basename(a.scenario)}: the in-process run is one of the process runs' "
              f"outcomes, not the only one: {race}")
        return SKIPPED
    rc_p, res_p, err_p = run(a.dservo, a.scenario, "processes", dir_p)
    # A process run on a machine too loaded to schedule its processes within the lockstep's
    # wall-clock waits (the simulator's cycle deadline, a firmware's feedback wait) depends on
    # the load: run it again (up to twice more), saying so, when its lag counters say it hit one.
    for attempt in (2, 3):
        if not waited_on_the_wall_clock(dir_p, dir_i):
            break
        print(f"the processes run hit a wall-clock wait ({waited_on_the_wall_clock(dir_p, dir_i)}): run {attempt}")
        rc_p, res_p, err_p = run(a.dservo, a.scenario, "processes", dir_p)
    problems = []
    if res_p is None or res_i is None:
        print(f"no JSON result: processes exit {rc_p}: {err_p[-500:]}\ninproc exit {rc_i}: {err_i[-500:]}")
        return 1
    if res_p.get("outcome", {}).get("process_failure"):
        problems.append(f"the processes run failed: {res_p['outcome']}")
    if rc_p != rc_i:
        problems.append(f"exit status: processes {rc_p}, inproc {rc_i}")
    for jp, ji in zip(res_p.get("joints", []), res_i.get("joints", [])):
        for k in TABLE_KEYS:
            if jp.get(k) != ji.get(k):
                problems.append(f"joint {jp.get('joint')}: {k}: processes {jp.get(k)}, inproc {ji.get(k)}")
    if len(res_p.get("joints", [])) != len(res_i.get("joints", [])):
        problems.append("the tables have different joints")
    compare(dir_p, dir_i, problems)

    # The comparison must notice one changed character.
    dir_x = os.path.join(a.work, "changed")
    if os.path.isdir(dir_x):
        shutil.rmtree(dir_x)
    shutil.copytree(dir_i, dir_x)
    plant = os.path.join(dir_x, "plant.csv")
    data = bytearray(read(plant))
    at = data.rfind(b"\n", 0, len(data) - 1) + 3  # a character of the last row
    data[at] = ord("7") if data[at] != ord("7") else ord("8")
    with open(plant, "wb") as f:
        f.write(data)
    check = []
    compare(dir_p, dir_x, check)
    if not any(c.startswith("plant.csv") for c in check):
        problems.append("the comparison did not notice a changed plant.csv")

    for p in problems:
        print(p)
    if not problems:
        print(f"{os.path.basename(a.scenario)}: the engines agree (exit {rc_p}; telemetry.csv, plant.csv, "
              f"fw*.csv byte for byte, candump.log from the first SYNC line for line)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
