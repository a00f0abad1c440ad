#!/usr/bin/env python3
"""Plots the rubber-gate validation runs against Antoci et al. 2007 (docs/validation/rubber_gate_2d.png).

Usage: plot_rubber_gate.py OUT.png LABEL=RUN_DIR [LABEL=RUN_DIR ...]  (split at the last "=")
Each RUN_DIR is a `coupler run` output folder (its merged probes.csv has gate_tip_dx, gate_tip_dy).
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
    # The merged file is an outer join: a row the solid did not sample has empty gate cells.
    rows = [r for r in rows if r["gate_tip_dx"] and r["gate_tip_dy"]]
    t = [float(r["t"]) for r in rows]
    return t, [float(r["gate_tip_dx"]) for r in rows], [float(r["gate_tip_dy"]) for r in rows]


def main():
    out = sys.argv[1]
    runs = [a.rsplit("=", 1) for a in sys.argv[2:]]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, comp in zip(axes, ["dx", "dy"]):
        t, v = read_ref(f"antoci2007_gate_experiment_{comp}.csv")
        ax.plot(t, [1e3 * x for x in v], "ko", label="Antoci et al. 2007, experiment")
        t, v = read_ref(f"antoci2007_gate_sph_{comp}.csv")
        ax.plot(t, [1e3 * x for x in v], "k--", label="Antoci et al. 2007, SPH")
        for label, d in runs:
            t, dx, dy = read_run(d)
            ax.plot(t, [1e3 * x for x in (dx if comp == "dx" else dy)], label=f"Spillway, {label}")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"gate free end {comp} [mm]")
        ax.set_xlim(0, 0.4)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Dam break through an elastic gate (Antoci et al. 2007), 2D; fluid and solid dx = 1 mm unless labelled")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
