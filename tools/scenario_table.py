#!/usr/bin/env python3
"""The README's table of the shipped scenarios' tracking errors, measured: runs `dservo run
--json` (lockstep, loopback bus) on each and prints max |e| per joint in rad, as Markdown.

    tools/scenario_table.py [--build build/release]

Exit status: 0 every run exited 0, 1 a run failed (its output is printed), 2 bad arguments.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENARIOS = os.path.join(ROOT, "host_sim", "scenarios")

# (row title, scenarios: one, or two shown as "first / second")
ROWS = [
    ("textbook case A, no feedforward / (28)", ["textbook-tra4-a-noff", "textbook-tra4-a-ff"]),
    ("textbook case B, no feedforward / (28)", ["textbook-tra4-b-noff", "textbook-tra4-b-ff"]),
    ("textbook scheme 1 (27) / scheme 3 (29)", ["textbook-tra4-scheme1-ff", "textbook-tra4-scheme3-ff"]),
    ("PUMA scheme 1, none / (27) + planned d", ["puma560-scheme1-noff", "puma560-scheme1-ff"]),
    ("PUMA scheme 2, none / (28) + planned d", ["puma560-scheme2-noff", "puma560-scheme2-ff"]),
    ("PUMA scheme 3, none / (29) + planned d", ["puma560-scheme3-noff", "puma560-scheme3-ff"]),
    ("PUMA scheme 3 + 5 kg payload in mid-move", ["puma560-scheme3-payload"]),
]


def run(build, name, out):
    exe = os.path.join(build, "tools", "dservo", "dservo")
    p = subprocess.run([exe, "run", os.path.join(SCENARIOS, name + ".yaml"), "--json", "--no-plot", "--quiet",
                        "--mode", "lockstep", "--out", os.path.join(out, name)], capture_output=True, text=True)
    if p.returncode != 0:
        sys.stderr.write(f"scenario_table.py: {name}: exit {p.returncode}\n{p.stdout}{p.stderr}")
        return None
    j = json.loads(p.stdout[p.stdout.index("{"):])
    return {x["joint"]: x["max_abs_error_rad"] for x in j["joints"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build", "release"))
    a = ap.parse_args()
    if not os.path.exists(os.path.join(a.build, "tools", "dservo", "dservo")):
        print(f"scenario_table.py: --build {a.build}: no tools/dservo/dservo there", file=sys.stderr)
        return 2
    ok = True
    lines = ["| scenario | joint 1 | joint 2 | joint 3 |", "|---|---|---|---|"]
    with tempfile.TemporaryDirectory(prefix="dservo-table-") as out:
        for title, names in ROWS:
            results = [run(a.build, n, out) for n in names]
            if any(r is None for r in results):
                ok = False
                continue
            cells = []
            for joint in (1, 2, 3):
                vals = [r.get(joint) for r in results]
                cells.append(" / ".join(f"{v:.3g}" for v in vals) if all(v is not None for v in vals) else "")
            lines.append(f"| {title} | " + " | ".join(cells) + " |")
    print("\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
