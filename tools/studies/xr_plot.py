#!/usr/bin/env python3
"""Plot of the X_R study (xr_study.sh): max tracking error against the disturbance rejection
factor X_R, per joint, for schemes 1, 2 and 3, payload 0 .. rating, without and with
feedforward, with the linear feedforward alone, and with the model feedforward too; log-log,
with a 1/X_R guide line through each panel's data.

Usage: xr_plot.py STUDY_DIR OUT.png. STUDY_DIR holds one `dservo sweep` folder per scheme and
feedforward, named scheme{1,2,3}-{noff,lff,ff}, each with its sweep.csv. X_R is the firmware's own
design value of each joint (the row's J*_X_R column). A run with a fault is drawn hollow; a
run whose peak |v_c| reached the largest of the whole study for that joint (the amplifier's
limit, where any run reaches it) gets a black cross.
Exit status: 0 drawn; 2 a sweep.csv is missing or malformed; 3 matplotlib is missing.
"""
import csv
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import figure_output  # noqa: E402 (tools/figure_output.py, found through the line above)

NAME = "xr_plot"
SCHEMES = (1, 2, 3)
FF = (("noff", "no feedforward"), ("lff", "linear feedforward (27)-(29) only (d left to the loop)"),
      ("ff", "feedforward (27)-(29) and planned model feedforward (7)"))
COLORS = {1: "tab:blue", 2: "tab:orange", 3: "tab:green"}
MARKERS = ("o", "s", "^", "D", "v")
PAYLOAD_KEY = "payload_change.mass_kg"


def fail(code, msg):
    figure_output.fail(NAME, code, msg)


def read(path):
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        fail(2, f"{path}: cannot read: {e.strerror}")
    if not rows:
        fail(2, f"{path}: no rows")
    return rows


def joints_of(rows):
    return sorted(int(k[1:].split("_")[0]) for k in rows[0] if k.startswith("J") and k.endswith("_X_R"))


def main(study, png):
    data = {}
    for s in SCHEMES:
        for ff, _ in FF:
            data[(s, ff)] = read(os.path.join(study, f"scheme{s}-{ff}", "sweep.csv"))
    joints = joints_of(data[(1, "noff")])
    payloads = sorted({float(r[PAYLOAD_KEY]) for rows in data.values() for r in rows})
    v_top = {j: max(float(r[f"J{j}_peak_voltage_V"]) for rows in data.values() for r in rows if r[f"J{j}_peak_voltage_V"] != "")
             for j in joints}
    plt = figure_output.pyplot(NAME)
    from matplotlib.lines import Line2D
    fig, axes = plt.subplots(len(FF), len(joints), figsize=(4.2 * len(joints), 3.8 * len(FF)), squeeze=False)
    for r, (ff, ff_label) in enumerate(FF):
        for c, j in enumerate(joints):
            ax = axes[r][c]
            xs_all, ys_all = [], []
            for s in SCHEMES:
                for k, m in enumerate(payloads):
                    pts = []
                    for row in data[(s, ff)]:
                        if float(row[PAYLOAD_KEY]) != m or row[f"J{j}_X_R"] == "":
                            continue
                        x, y = float(row[f"J{j}_X_R"]), 1e3 * float(row[f"J{j}_max_abs_error_rad"])
                        saturated = float(row[f"J{j}_peak_voltage_V"]) >= v_top[j] * (1 - 1e-6)
                        pts.append((x, y, row["faults"] != "", saturated))
                    pts.sort()
                    if not pts:
                        continue
                    xs_all += [p[0] for p in pts]
                    ys_all += [p[1] for p in pts]
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], "-", color=COLORS[s], lw=0.9, alpha=0.8)
                    for x, y, faulted, saturated in pts:
                        ax.plot([x], [y], MARKERS[k % len(MARKERS)], color=COLORS[s], ms=4.5,
                                mfc="none" if faulted else COLORS[s])
                        if saturated:
                            ax.plot([x], [y], "x", color="k", ms=6, mew=1.0)
            if xs_all:
                # The guide e = C / X_R through the geometric middle of the panel's points.
                import math

                lx = [math.log(x) for x in xs_all]
                ly = [math.log(y) for y in ys_all]
                x0, y0 = sum(lx) / len(lx), sum(ly) / len(ly)
                gx = [min(xs_all), max(xs_all)]
                ax.plot(gx, [math.exp(y0 - (math.log(x) - x0)) for x in gx], "k--", lw=1.0)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            ax.set_title(f"joint {j}, {ff_label.split(' (')[0]}", fontsize=9)
            if r == len(FF) - 1:
                ax.set_xlabel("X_R (the joint's design)")
            if c == 0:
                ax.set_ylabel("max |e| [mrad]")
    handles = [Line2D([], [], color=COLORS[s], lw=1.5, label=f"scheme {s}") for s in SCHEMES]
    handles += [Line2D([], [], color="grey", marker=MARKERS[k % len(MARKERS)], ls="none", label=f"payload {m:g} kg")
                for k, m in enumerate(payloads)]
    handles += [Line2D([], [], color="k", ls="--", label="1/X_R"),
                Line2D([], [], color="grey", marker="o", mfc="none", ls="none", label="run with a fault"),
                Line2D([], [], color="k", marker="x", ls="none", label="peak |v_c| at the limit")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    figure_output.save(NAME, fig, png, dpi=100)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        fail(2, "usage: xr_plot.py STUDY_DIR OUT.png")
    main(sys.argv[1], sys.argv[2])
