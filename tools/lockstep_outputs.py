#!/usr/bin/env python3
"""Records the lockstep outputs of a build and compares two recordings, file by file.

    tools/lockstep_outputs.py record --build build/release --out DIR [--scenario NAME ...]
                                     [--no-standins] [--source TREE]
    tools/lockstep_outputs.py compare DIR_A DIR_B

A lockstep run is deterministic: its outputs depend on the sources, never on the machine's
timing. `record` runs, with the programs of one build folder:
  - `dservo run` of every scenario under host_sim/scenarios (or those named), in lockstep on
    the loopback bus: telemetry.csv, plant.csv, candump.log, fw<j>.csv, fw<j>-summary.json,
    sim-summary.json and the planned feedforward tables plan/*;
  - dservo-fw against the stand-in drive (firmware/app/examples/joint1.yaml, 1500 cycles, the
    control law in double, float and fixed point): the firmware's telemetry and summary and the
    drive's RESULT line;
  - dservo-sim run against the stand-in controller (the two-link arm's joint 1, 3 s):
    telemetry, summary, candump log and the controller's RESULT line.
`record` runs a lockstep run again (up to 3 times) when cycles ended at the simulator's
wall-clock deadline instead of on every joint's command (a machine too loaded to schedule the
processes within 200 ms): such a run depends on the load. `compare` reports it as an error.

`compare` says for every output whether the two recordings agree:
  - CSV files (telemetry, planned tables) byte for byte; RESULT lines word for word;
  - summaries as JSON values, apart from the wall-clock fields (start_wait_s, wall_time_s,
    real_time_factor, sync_to_command_us) and, in the simulator's, the bus traffic counts
    (bus_frames*, bus_bits_per_cycle*, bus_load_percent*), which include the start-up
    announcements: before the first SYNC every node announces itself each 100 ms of wall clock,
    so their number depends on how fast the processes started;
  - candump logs from the first SYNC on: each cycle's frames as a multiset (frames of different
    senders in one cycle reach the bus in an order the operating system decides) and each
    sender's frames in their exact order; in the first cycle a controller heartbeat counts once
    (an announcement sent before the controller saw the first SYNC may arrive after it).
The loopback bus of each run has a name of its own recording and the planned tables name the
source tree; they are replaced by "BUS" and "SRC" before comparing. Exit 0 when everything agrees, 1 otherwise (one line per difference), 2 on bad use.

Use it before and after a change that must not change behaviour: record with the old build,
record with the new one, compare.
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # --source overrides
WALL_CLOCK_KEYS = {"start_wait_s", "wall_time_s", "real_time_factor", "sync_to_command_us"}
START_UP_KEYS = {"bus_frames", "bus_frames_in_cycles", "bus_frames_per_cycle",
                 "bus_frames_per_cycle_max", "bus_bits_per_cycle", "bus_bits_per_cycle_max",
                 "bus_load_percent", "bus_load_percent_max"}
RESULT_FILES = ("drive.log", "controller.log")


def program(build, rel):
    path = os.path.join(build, rel)
    if not os.access(path, os.X_OK):
        sys.exit(f"lockstep_outputs: {path}: not built")
    return path


def start_broker(build, name, out):
    log = os.path.join(out, "broker.log")
    p = subprocess.Popen([program(build, "hal/dservo-canbus"), name, "--die-with-parent"],
                         stdout=open(log, "w"), stderr=subprocess.STDOUT)
    time.sleep(0.3)  # the broker listens well within this (the integration tests wait 0.2 s)
    return p


def stop(p):
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def missed_cycles(summary_path):
    """Cycles of a lockstep run that ended at the simulator's wall-clock deadline instead of on
    every joint's RPDO1: such a run depended on the machine's load and is not a reference."""
    try:
        with open(summary_path) as f:
            return sum(j.get("missed_cycles", 0) for j in json.load(f).get("joints", []))
    except (OSError, ValueError):
        return 0


ATTEMPTS = 3  # a run that missed cycles (an overloaded machine) is run again


def record_scenarios(build, out, prefix, names):
    scen_dir = os.path.join(ROOT, "host_sim", "scenarios")
    files = sorted(f for f in os.listdir(scen_dir) if f.endswith(".yaml"))
    if names:
        files = [f for f in files if f[:-5] in names]
    for i, f in enumerate(files):
        name = f[:-5]
        dest = os.path.join(out, "scenarios", name)
        for attempt in range(1, ATTEMPTS + 1):
            bus = f"loopback:{prefix}-{i}"
            t0 = time.time()
            r = subprocess.run([program(build, "tools/dservo/dservo"), "run",
                                os.path.join(scen_dir, f), "--mode", "lockstep", "--bus", bus,
                                "--no-plot", "--quiet", "--out", dest],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            missed = missed_cycles(os.path.join(dest, "sim-summary.json"))
            print(f"  {name}: exit {r.returncode} in {time.time() - t0:.1f} s"
                  + (f", {missed} cycles missed at the deadline" if missed else ""), flush=True)
            if r.returncode != 0:
                sys.exit(f"lockstep_outputs: dservo run {f} failed:\n{r.stdout}")
            if missed == 0:
                break


def record_fw_standin(build, out, prefix, scalar):
    dest = os.path.join(out, "standin", f"fw-vs-drive-{scalar}")
    os.makedirs(dest, exist_ok=True)
    name = f"{prefix}-fw-{scalar}"
    # The example configuration with the control law's scalar set (it names no other file).
    config = os.path.join(dest, "joint1.yaml")
    with open(os.path.join(ROOT, "firmware", "app", "examples", "joint1.yaml")) as f:
        text = f.read()
    with open(config, "w") as f:
        f.write(text + f"\nscalar: {scalar}\n")
    broker = start_broker(build, name, dest)
    bus = f"loopback:{name}?wait_ms=3000"
    try:
        drive = subprocess.Popen(
            [program(build, "tests/integration/standin_drive"), "--bus", bus, "--mode", "lockstep",
             "--cycles", "1500", "--wait-ms", "50", "--rpdo-timeout-cycles", "100000"],
            stdout=open(os.path.join(dest, "drive.log"), "w"), stderr=subprocess.STDOUT)
        time.sleep(0.1)
        fw = subprocess.Popen(
            [program(build, "firmware/app/dservo-fw"), "--config", config, "--bus", bus,
             "--mode", "lockstep", "--telemetry", os.path.join(dest, "fw.csv"),
             "--summary", os.path.join(dest, "fw-summary.json")],
            stdout=open(os.path.join(dest, "fw.log"), "w"), stderr=subprocess.STDOUT)
        if drive.wait(120) != 0:
            sys.exit("lockstep_outputs: standin_drive failed (see " + dest + "/drive.log)")
        fw.send_signal(signal.SIGTERM)
        if fw.wait(30) != 0:
            sys.exit("lockstep_outputs: dservo-fw failed (see " + dest + "/fw.log)")
    finally:
        stop(broker)
    print(f"  stand-in drive ({scalar}): done", flush=True)


def record_sim_standin(build, out, prefix):
    dest = os.path.join(out, "standin", "sim-vs-controller")
    os.makedirs(dest, exist_ok=True)
    for attempt in range(1, ATTEMPTS + 1):
        run_sim_standin(build, dest, f"{prefix}-sim")
        missed = missed_cycles(os.path.join(dest, "sim-summary.json"))
        if missed == 0:
            break
        print(f"  stand-in controller: {missed} cycles missed at the deadline", flush=True)
    print("  stand-in controller: done", flush=True)


def run_sim_standin(build, dest, name):
    broker = start_broker(build, name, dest)
    bus = f"loopback:{name}?wait_ms=5000"
    try:
        sim = subprocess.Popen(
            [program(build, "host_sim/dservo-sim"), "run", "--model",
             os.path.join(ROOT, "host_sim", "models", "textbook-2link.yaml"), "--bus", bus,
             "--joints", "1", "--mode", "lockstep", "--duration-s", "3", "--initial-q",
             "-1.5707963267948966,0.3", "--telemetry", os.path.join(dest, "plant.csv"),
             "--summary", os.path.join(dest, "sim-summary.json"),
             "--candump", os.path.join(dest, "candump.log")],
            stdout=open(os.path.join(dest, "sim.log"), "w"), stderr=subprocess.STDOUT)
        ctl = subprocess.Popen(
            [program(build, "tests/drive/standin_controller"), "--bus", bus, "--joint", "1",
             "--target-rad", "-1.0"],
            stdout=open(os.path.join(dest, "controller.log"), "w"), stderr=subprocess.STDOUT)
        if sim.wait(120) != 0 or ctl.wait(30) != 0:
            sys.exit("lockstep_outputs: the simulator or the stand-in controller failed (see "
                     + dest + ")")
    finally:
        stop(broker)


def record(args):
    global ROOT
    if args.source:
        ROOT = os.path.abspath(args.source)
    build = os.path.abspath(args.build)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    prefix = args.bus_prefix or f"lso{os.getpid()}"
    with open(os.path.join(out, "recording.json"), "w") as f:
        json.dump({"build": build, "source": ROOT, "bus_prefix": prefix}, f)
    print(f"lockstep_outputs: recording {build} into {out}", flush=True)
    record_scenarios(build, out, prefix, args.scenario)
    if not args.no_standins:
        for scalar in ("double", "float", "fixed"):
            record_fw_standin(build, out, prefix, scalar)
        record_sim_standin(build, out, prefix)
    return 0


def outputs(d):
    """The compared outputs of a recording, as paths relative to it."""
    keep = []
    for base, _, files in os.walk(d):
        for f in files:
            rel = os.path.relpath(os.path.join(base, f), d)
            top = rel.split(os.sep)[0]
            if top not in ("scenarios", "standin"):
                continue
            if f.endswith((".csv", ".json")) or f == "candump.log" or f in RESULT_FILES:
                keep.append(rel)
    return sorted(keep)


def drop_keys(v, keys):
    if isinstance(v, dict):
        return {k: drop_keys(x, keys) for k, x in v.items() if k not in keys}
    if isinstance(v, list):
        return [drop_keys(x, keys) for x in v]
    return v


def sender(can_id, data):
    """Who sent a frame: "sync", "drive<j>" or "ctl<j>" (the controller of joint j)."""
    node = can_id & 0x7F
    if can_id == 0x080:
        return "sync"
    if 1 <= node <= 6 and (can_id & 0x780) in (0x080, 0x180, 0x280, 0x580, 0x700):
        return f"drive{node}"
    if can_id == 0x000:
        return f"ctl{int(data[2:4] or '0', 16) & 0x0F}"  # NMT: byte 1 is the drive addressed
    return f"ctl{node & 0x0F}"


def candump_cycles(text):
    """(per-cycle multisets, per-sender sequences) of a candump log from the first SYNC on."""
    rows = []
    for line in text.splitlines():
        t, _, frame = line.split(" ", 2)
        can_id, data = frame.split("#", 1)
        rows.append((t, int(can_id, 16), data))
    first = next((i for i, r in enumerate(rows) if r[1] == 0x080), len(rows))
    rows = rows[first:]
    t0 = rows[0][0] if rows else ""
    seen, kept = set(), []
    for r in rows:
        if r[0] == t0 and 0x741 <= r[1] <= 0x746:
            if (r[1], r[2]) in seen:
                continue
            seen.add((r[1], r[2]))
        kept.append(r)
    cycles, senders = {}, {}
    for t, can_id, data in kept:
        cycles.setdefault(t, []).append((can_id, data))
        senders.setdefault(sender(can_id, data), []).append((t, can_id, data))
    return {t: sorted(v) for t, v in cycles.items()}, senders


def candump_difference(a, b):
    (ca, sa), (cb, sb) = candump_cycles(a), candump_cycles(b)
    for t in sorted(set(ca) | set(cb)):
        if ca.get(t) != cb.get(t):
            return f"cycle {t}: frames {ca.get(t)} != {cb.get(t)}"
    for s in sorted(set(sa) | set(sb)):
        if sa.get(s) != sb.get(s):
            x, y = sa.get(s, []), sb.get(s, [])
            i = next((k for k, (u, v) in enumerate(zip(x, y)) if u != v), min(len(x), len(y)))
            return f"{s}: frame {i}: {x[i:i + 1]} != {y[i:i + 1]}"
    return ""


def result_line(text):
    return [l for l in text.splitlines() if l.startswith("RESULT ")]


def json_difference(a, b, path=""):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if a.get(k) != b.get(k):
                return json_difference(a.get(k), b.get(k), f"{path}.{k}")
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            if x != y:
                return json_difference(x, y, f"{path}[{i}]")
    return f"{path or '.'}: {a!r} != {b!r}"


def first_difference(a, b):
    la, lb = a.splitlines(), b.splitlines()
    for i, (x, y) in enumerate(zip(la, lb)):
        if x != y:
            return f"line {i + 1}: {x[:100]!r} != {y[:100]!r}"
    return f"{len(la)} lines against {len(lb)}"


def compare(args):
    dirs = [os.path.abspath(args.a), os.path.abspath(args.b)]
    names = []  # what each recording names after itself: its bus names and its source tree
    for d in dirs:
        try:
            with open(os.path.join(d, "recording.json")) as f:
                r = json.load(f)
            names.append([(r["bus_prefix"], "BUS"), (r["source"], "SRC")])
        except (OSError, KeyError, ValueError):
            sys.stderr.write(f"lockstep_outputs: {d}: not a recording (no recording.json)\n")
            return 2
    files = [set(outputs(d)) for d in dirs]
    diffs, same = [], 0
    for d, fs in zip(dirs, files):
        for rel in sorted(fs):
            if os.path.basename(rel) == "sim-summary.json":
                n = missed_cycles(os.path.join(d, rel))
                if n:
                    diffs.append(f"{rel}: {n} cycles in {d} ended at the wall-clock deadline "
                                 f"(an overloaded machine): not a reference, record it again")
    for rel in sorted(files[0] ^ files[1]):
        diffs.append(f"{rel}: only in {dirs[0] if rel in files[0] else dirs[1]}")
    for rel in sorted(files[0] & files[1]):
        texts = []
        for d, subst in zip(dirs, names):
            with open(os.path.join(d, rel), encoding="utf-8", errors="replace") as f:
                text = f.read()
            for name, placeholder in subst:
                text = text.replace(name, placeholder)
            texts.append(text)
        a, b = texts
        if rel.endswith(".json"):
            keys = WALL_CLOCK_KEYS | (START_UP_KEYS if "sim-summary" in rel else set())
            ja, jb = drop_keys(json.loads(a), keys), drop_keys(json.loads(b), keys)
            ok = ja == jb
            why = "" if ok else "JSON: " + json_difference(ja, jb)
        elif os.path.basename(rel) == "candump.log":
            why = candump_difference(a, b)
            ok = not why
        elif os.path.basename(rel) in RESULT_FILES:
            ok = result_line(a) == result_line(b)
            why = f"RESULT {result_line(a)} != {result_line(b)}"
        else:
            ok = a == b
            why = "" if ok else first_difference(a, b)
        if ok:
            same += 1
        else:
            diffs.append(f"{rel}: {why}")
    for d in diffs:
        print(d)
    print(f"lockstep_outputs: {same} outputs identical, {len(diffs)} differ")
    return 1 if diffs else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="run every lockstep output of one build")
    r.add_argument("--build", required=True, help="build folder, e.g. build/release")
    r.add_argument("--out", required=True, help="folder for the recording")
    r.add_argument("--scenario", action="append", default=[],
                   help="scenario name (file name without .yaml); default: all")
    r.add_argument("--no-standins", action="store_true", help="only the scenarios")
    r.add_argument("--source", default="",
                   help="source tree with the scenarios, models and examples (default: this one)")
    r.add_argument("--bus-prefix", default="", help="loopback bus names (default: lso<pid>)")
    c = sub.add_parser("compare", help="compare two recordings")
    c.add_argument("a")
    c.add_argument("b")
    args = ap.parse_args()
    return record(args) if args.cmd == "record" else compare(args)


if __name__ == "__main__":
    sys.exit(main())
