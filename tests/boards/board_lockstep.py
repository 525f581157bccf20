#!/usr/bin/env python3
"""Board firmware in the loop: the cross-built dservo-fw of a Linux board, run under qemu-user,
drives the native simulator over the loopback bus in lockstep, and must give the same run as the
native dservo-fw: the simulator's telemetry (plant.csv) and each firmware's telemetry byte for
byte.

Why byte for byte can hold: the firmware computes in double; the board builds use
-ffp-contract=off (no fused multiply-add, which x86-64's baseline ISA does not have either), so
every operation rounds as on the host; the per-cycle path calls no transcendental libm function
whose last bit could differ between glibc's x86-64 and Arm builds. Where a run differs anyway,
the report gives the largest difference of every column before failing.

Usage: board_lockstep.py --dservo D --sim S --canbus C --native-fw F --scenario Y --model M
                         --joints 1,2 --initial-q Q --duration-s T --work DIR
                         --board NAME=FW=EMULATOR[;ARG...] [--board ...]
"""
import argparse
import csv
import os
import shlex
import subprocess
import sys
import time


def spawn(cmd, log):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def run_once(a, tag, fw_cmd, gen_dir, out):
    os.makedirs(out, exist_ok=True)
    name = f"boards-{os.getpid()}-{tag}"
    spec = f"loopback:{name}?wait_ms=5000"
    joints = [int(j) for j in a.joints.split(",")]
    procs = []
    logs = []

    def log(n):
        f = open(os.path.join(out, n), "w")
        logs.append(f)
        return f

    t0 = time.monotonic()
    try:
        broker = spawn([a.canbus, name, "--idle-exit-ms", "20000"], log("canbus.log"))
        procs.append(broker)
        time.sleep(0.3)
        sim = spawn([a.sim, "run", "--model", a.model, "--bus", spec, "--joints", a.joints,
                     "--mode", "lockstep", "--duration-s", a.duration_s, "--initial-q", a.initial_q,
                     "--start-timeout-s", "60", "--cycle-deadline-ms", "5000",
                     "--telemetry", os.path.join(out, "plant.csv"),
                     "--summary", os.path.join(out, "sim-summary.json")], log("sim.log"))
        procs.append(sim)
        fws = []
        for j in joints:
            cmd = fw_cmd + ["--config", os.path.join(gen_dir, f"joint{j}.yaml"), "--bus", spec,
                            "--mode", "lockstep",
                            "--telemetry", os.path.join(out, f"fw{j}.csv"),
                            "--summary", os.path.join(out, f"fw{j}-summary.json")]
            fws.append(spawn(cmd, log(f"fw{j}.log")))
        procs += fws
        rc_sim = sim.wait(timeout=600)
        # As `dservo run` does: the firmware waits for the next SYNC until told to stop
        # (SIGTERM: it disables its drive, writes its summary and exits 0 or by the signal).
        rcs = []
        for fw in fws:
            if fw.poll() is None:
                fw.terminate()
            rc = fw.wait(timeout=30)
            rcs.append(0 if rc in (0, -15, 143) else rc)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    p.kill()
        for f in logs:
            f.close()
    wall = time.monotonic() - t0
    if rc_sim != 0 or any(rcs):
        for n in ["sim.log"] + [f"fw{j}.log" for j in joints]:
            sys.stderr.write(f"--- {tag}: {n}\n" + open(os.path.join(out, n)).read()[-3000:])
        raise SystemExit(f"{tag}: simulator exit {rc_sim}, firmware exits {rcs}")
    print(f"{tag}: {len(joints)} joint(s), {a.duration_s} s simulated in {wall:.2f} s wall")
    return [os.path.join(out, "plant.csv")] + [os.path.join(out, f"fw{j}.csv") for j in joints]


def differences(ref, got):
    """Largest absolute difference per numeric column, and the text columns that differ."""
    with open(ref) as f:
        r = list(csv.reader(f))
    with open(got) as f:
        g = list(csv.reader(f))
    if len(r) != len(g):
        return {"rows": f"{len(r)} vs {len(g)}"}
    head = r[0]
    out = {}
    for row_r, row_g in zip(r[1:], g[1:]):
        for h, x, y in zip(head, row_r, row_g):
            if x == y:
                continue
            try:
                d = abs(float(x) - float(y))
                out[h] = max(out.get(h, 0.0), d)
            except ValueError:
                out[h] = "text differs"
    return out


def main():
    p = argparse.ArgumentParser()
    for o in ["dservo", "sim", "canbus", "native-fw", "scenario", "model", "joints", "initial-q",
              "duration-s", "work"]:
        p.add_argument("--" + o, required=True)
    p.add_argument("--board", action="append", required=True)
    p.add_argument("--scalar", choices=["double", "float", "fixed"],
                   help="run the firmware with this scalar set (rewrites the configs' `scalar`)")
    a = p.parse_args()

    # The joints' configurations as `dservo run` writes them (its own run is not compared).
    gen = os.path.join(a.work, "gen")
    r = subprocess.run([a.dservo, "run", a.scenario, "--out", gen, "--no-plot", "--quiet",
                        "--bus", f"loopback:boards-gen-{os.getpid()}"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit("dservo run failed:\n" + r.stdout + r.stderr)
    if a.scalar:
        for j in a.joints.split(","):
            path = os.path.join(gen, f"joint{j}.yaml")
            lines = open(path).read().splitlines()
            lines = [ln for ln in lines if not ln.startswith("scalar:")] + [f"scalar: {a.scalar}"]
            open(path, "w").write("\n".join(lines) + "\n")

    ref = run_once(a, "native", [a.native_fw], gen, os.path.join(a.work, "native"))
    failed = False
    for b in a.board:
        name, fw, emu = b.split("=", 2)
        emu_cmd = emu.split(";") if emu else []
        got = run_once(a, name, emu_cmd + [fw], gen, os.path.join(a.work, name))
        for fr, fg in zip(ref, got):
            same = open(fr, "rb").read() == open(fg, "rb").read()
            what = os.path.basename(fr)
            if same:
                print(f"{name}: {what}: byte for byte the native run's")
            else:
                failed = True
                print(f"{name}: {what}: DIFFERS from the native run: {differences(fr, fg)}")
    if failed:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
