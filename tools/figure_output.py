"""What the plotting scripts (tools/plot.py, tools/studies/xr_plot.py) share at their ends:
matplotlib set to draw into files, and the figure saved; where either cannot be, one line on
stderr starting with the script's name as its user knows it, and the exit status both scripts
promise: 3 matplotlib is missing for this python3, 1 the figure cannot be written. Never a
traceback.
"""
import sys


def fail(name, code, msg):
    sys.stderr.write(f"{name}: {msg}\n")
    sys.exit(code)


def pyplot(name):
    """matplotlib.pyplot on the Agg backend (files only, no display needed)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        fail(name, 3, "matplotlib is missing for this python3: apt-get install python3-matplotlib")
    return plt


def save(name, fig, path, dpi):
    try:
        fig.savefig(path, dpi=dpi)
    except OSError as e:
        fail(name, 1, f"{path}: cannot write: {e.strerror}")
