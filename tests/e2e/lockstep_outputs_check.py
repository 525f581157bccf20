#!/usr/bin/env python3
"""integration tier: tools/lockstep_outputs.py on this build. Two recordings (a scenario and
the stand-in runs) must agree; a recording changed in one place of each kind the comparison
knows (a telemetry value, a summary value, the order of one sender's frames on the bus, a
RESULT line) must not.

    lockstep_outputs_check.py BUILD_DIR SOURCE_DIR WORK_DIR
"""
import os
import shutil
import subprocess
import sys

build, src, work = sys.argv[1:4]
tool = [sys.executable, os.path.join(src, "tools", "lockstep_outputs.py")]
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)
failures = []


def record(name):
    out = os.path.join(work, name)
    r = subprocess.run(tool + ["record", "--build", build, "--source", src, "--out", out,
                               "--scenario", "textbook-tra4-b-ff"],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        sys.exit(f"FAIL: record {name}:\n{r.stdout}")
    return out


def compare(a, b):
    r = subprocess.run(tool + ["compare", a, b], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True)
    return r.returncode, r.stdout


a, b = record("a"), record("b")
rc, out = compare(a, b)
print(out, end="")
if rc != 0:
    failures.append(f"two lockstep recordings of one build differ (exit {rc})")


def changed(what, rel, edit):
    """A copy of b with `edit` applied to one file must be reported as differing there."""
    c = os.path.join(work, "changed")
    shutil.rmtree(c, ignore_errors=True)
    shutil.copytree(b, c)
    path = os.path.join(c, rel)
    with open(path) as f:
        text = f.read()
    new = edit(text)
    if new == text:
        failures.append(f"{what}: the edit changed nothing (test broken)")
        return
    with open(path, "w") as f:
        f.write(new)
    rc, out = compare(a, c)
    if rc != 1 or rel not in out:
        failures.append(f"{what}: not reported (exit {rc}):\n{out}")
    else:
        print(f"{what}: reported")


scen = os.path.join("scenarios", "textbook-tra4-b-ff")


def last_digit_of_row(text, row=100):
    lines = text.split("\n")
    l = lines[row]
    d = l[-1]
    lines[row] = l[:-1] + ("1" if d != "1" else "2")
    return "\n".join(lines)


def swap_rpdo1_order(text):
    # Two consecutive RPDO1 of joint 1: the same frames per cycle, one sender's order changed.
    lines = text.split("\n")
    idx = [i for i, l in enumerate(lines) if " 201#" in l]
    i, j = idx[500], idx[501]
    ti, fi = lines[i].split(" ", 1)
    tj, fj = lines[j].split(" ", 1)
    lines[i], lines[j] = ti + " " + fj, tj + " " + fi
    return "\n".join(lines)


changed("a telemetry value", os.path.join(scen, "plant.csv"), last_digit_of_row)
changed("a firmware telemetry value", os.path.join(scen, "fw1.csv"), last_digit_of_row)
changed("a summary value", os.path.join(scen, "fw2-summary.json"),
        lambda t: t.replace('"commands_sent": ', '"commands_sent": 1', 1))
changed("one sender's frame order", os.path.join(scen, "candump.log"), swap_rpdo1_order)
changed("a RESULT line", os.path.join("standin", "sim-vs-controller", "controller.log"),
        lambda t: t.replace("RESULT joint=1 cycles=", "RESULT joint=1 cycles=9", 1))

if failures:
    print("\n".join("FAIL: " + f for f in failures))
    sys.exit(1)
print("lockstep_outputs_check: two recordings agree; every change was reported")
