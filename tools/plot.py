#!/usr/bin/env python3
"""Plot of a dservo run: q_d, q and the tracking error e per joint (telemetry.csv).

Exit status: 0 drawn; 2 the telemetry file is missing, empty or malformed (the message names
the file, the line and the column); 3 matplotlib is not installed. No traceback for either.
"""
import csv
import sys

import figure_output

NAME = "dservo plot"
COLUMNS = ("joint", "t_s", "q_d_rad", "q_rad", "e_rad")


def fail(code, msg):
    figure_output.fail(NAME, code, msg)


def read(csv_path):
    data = {}
    try:
        with open(csv_path, newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                fail(2, f"{csv_path}:1: header: missing column(s) {', '.join(missing)}")
            for row in reader:
                line = reader.line_num
                try:
                    j = int(row["joint"])
                    vals = [float(row[c]) for c in COLUMNS[1:]]
                except (TypeError, ValueError):
                    fail(2, f"{csv_path}:{line}: row: not a telemetry row (joint, t_s, q_d_rad, q_rad, e_rad)")
                d = data.setdefault(j, {"t": [], "qd": [], "q": [], "e": []})
                d["t"].append(vals[0])
                d["qd"].append(vals[1])
                d["q"].append(vals[2])
                d["e"].append(vals[3])
    except OSError as e:
        fail(2, f"{csv_path}: cannot read: {e.strerror}")
    except (UnicodeDecodeError, csv.Error):
        fail(2, f"{csv_path}: not a telemetry file (not CSV text)")
    if not data:
        fail(2, f"{csv_path}: no telemetry rows (the run wrote none)")
    return data


def main(csv_path, png_path):
    data = read(csv_path)
    plt = figure_output.pyplot(NAME)
    joints = sorted(data)
    fig, axes = plt.subplots(len(joints), 2, figsize=(11, 2.6 * len(joints)), squeeze=False)
    for r, j in enumerate(joints):
        d = data[j]
        a, b = axes[r]
        a.plot(d["t"], d["qd"], label="q_d", lw=1.2)
        a.plot(d["t"], d["q"], "--", label="q", lw=1.0)
        a.set_ylabel(f"joint {j} [rad]")
        a.legend(loc="best", fontsize=8)
        a.grid(alpha=0.3)
        b.plot(d["t"], [1e3 * x for x in d["e"]], color="tab:red", lw=1.0)
        b.set_ylabel("e = q_d - q [mrad]")
        b.grid(alpha=0.3)
    axes[-1][0].set_xlabel("t [s]")
    axes[-1][1].set_xlabel("t [s]")
    fig.tight_layout()
    figure_output.save(NAME, fig, png_path, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        fail(2, "usage: plot.py telemetry.csv out.png")
    main(sys.argv[1], sys.argv[2])
