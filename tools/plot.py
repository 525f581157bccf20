#!/usr/bin/env python3
"""Plot of a dservo run: q_d, q and the tracking error e per joint (telemetry.csv)."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(csv_path, png_path):
    data = {}
    with open(csv_path, newline="") as f:
        for row in csv.DictReader(f):
            j = int(row["joint"])
            d = data.setdefault(j, {"t": [], "qd": [], "q": [], "e": []})
            d["t"].append(float(row["t_s"]))
            d["qd"].append(float(row["q_d_rad"]))
            d["q"].append(float(row["q_rad"]))
            d["e"].append(float(row["e_rad"]))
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
    fig.savefig(png_path, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: plot.py telemetry.csv out.png")
    main(sys.argv[1], sys.argv[2])
