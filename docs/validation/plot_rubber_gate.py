#!/usr/bin/env python3
"""Plots the rubber-gate validation runs against Antoci et al. 2007 (docs/validation/rubber_gate_2d.png,
rubber_gate_3d.png).

Usage: plot_rubber_gate.py [--title TEXT] OUT.png LABEL=RUN_DIR [LABEL=RUN_DIR ...]  (split at the last "=")
Each RUN_DIR is a `coupler run` output folder: its merged probes.csv has gate_tip_dx and the vertical
displacement, gate_tip_dy (2D cases) or gate_tip_dz (3D, rubber_gate_3d.toml), so 2D and 3D runs plot
together.
"""
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

REF = Path(__file__).resolve().parents[2] / "cases" / "reference"


def read_ref(name):
    rows = [l for l in (REF / name).read_text().splitlines() if l and not l.startswith("#")]
    data = [r.split(",") for r in rows[1:]]
    return [float(r[0]) for r in data], [float(r[1]) for r in data]


def read_run(d):
    with open(Path(d) / "probes.csv") as f:
        rows = list(csv.DictReader(f))
    # The vertical displacement: y up in 2D, z up in 3D.
    up = "gate_tip_dy" if rows and "gate_tip_dy" in rows[0] else "gate_tip_dz"
    # The merged file is an outer join: a row the solid did not sample has empty gate cells.
    rows = [r for r in rows if r["gate_tip_dx"] and r[up]]
    t = [float(r["t"]) for r in rows]
    return t, [float(r["gate_tip_dx"]) for r in rows], [float(r[up]) for r in rows], up


def main():
    args = sys.argv[1:]
    title = "Dam break through an elastic gate (Antoci et al. 2007), 2D; fluid and solid dx = 1 mm unless labelled"
    if args and args[0] == "--title":
        title, args = args[1], args[2:]
    out = args[0]
    runs = [a.rsplit("=", 1) for a in args[1:]]
    data = [(label, read_run(d)) for label, d in runs]
    any3d = any(r[3] == "gate_tip_dz" for _, r in data)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, comp in zip(axes, ["dx", "dy"]):
        t, v = read_ref(f"antoci2007_gate_experiment_{comp}.csv")
        ax.plot(t, [1e3 * x for x in v], "ko", label="Antoci et al. 2007, experiment")
        t, v = read_ref(f"antoci2007_gate_sph_{comp}.csv")
        ax.plot(t, [1e3 * x for x in v], "k--", label="Antoci et al. 2007, SPH")
        for label, (t, dx, dy, _) in data:
            ax.plot(t, [1e3 * x for x in (dx if comp == "dx" else dy)], label=f"Spillway, {label}")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"gate free end {comp} [mm]" + (" (dz in 3D)" if comp == "dy" and any3d else ""))
        ax.set_xlim(0, 0.4)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
