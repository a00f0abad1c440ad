#!/usr/bin/env python3
"""Plots the cylinder held under still water (docs/validation/cylinder_at_rest_2d.png): the water's
vertical force on it against Archimedes' buoyancy, and the pressure 2 cm out of its surface against
rho g depth, for runs at several spacings; prints the means over t >= 1 s.

Usage: plot_shapes.py OUT.png DX=RUN_DIR...   (RUN_DIR: a `fluid-solver run cases/cylinder_at_rest_2d.toml
--set fluid.dx=DX` folder)
"""
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

RHO_G = 1000.0 * 9.81
BUOYANCY = RHO_G * math.pi * 0.05**2  # N/m
DEPTH = {"q_top": 0.08, "q_side": 0.15, "q_bottom": 0.22, "p_top": 0.1, "p_side": 0.15, "p_bottom": 0.2}


def read(run):
    with open(f"{run}/probes.csv") as f:
        rows = list(csv.reader(f))
    head = rows[0]
    cols = {h: [float(r[i]) for r in rows[1:]] for i, h in enumerate(head)}
    return cols


def main():
    out = sys.argv[1]
    runs = [a.split("=", 1) for a in sys.argv[2:]]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for dx, run in runs:
        c = read(run)
        t = c["t"]
        a.plot(t, [f / BUOYANCY for f in c["f_cyl_y"]], label=f"dx = {float(dx) * 1000:g} mm", lw=1)
        b.plot(t, [p / (RHO_G * DEPTH["q_bottom"]) for p in c["q_bottom"]], label=f"dx = {float(dx) * 1000:g} mm", lw=1)
        late = [i for i, v in enumerate(t) if v >= 1.0]
        mean = lambda k: sum(c[k][i] for i in late) / len(late)  # noqa: E731
        sd = lambda k: math.sqrt(sum((c[k][i] - mean(k)) ** 2 for i in late) / len(late))  # noqa: E731
        line = [f"dx {float(dx) * 1000:g} mm:", f"F_y {mean('f_cyl_y'):.2f} N/m ({100 * (mean('f_cyl_y') / BUOYANCY - 1):+.2f}%, sd {sd('f_cyl_y'):.2f})",
                f"F_x {mean('f_cyl_x'):+.2f} N/m (sd {sd('f_cyl_x'):.2f})"]
        for k in ["p_top", "p_side", "p_bottom", "q_top", "q_side", "q_bottom"]:
            line.append(f"{k} {100 * (mean(k) / (RHO_G * DEPTH[k]) - 1):+.2f}%")
        print("  ".join(line))
    for ax in (a, b):
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.axvspan(0.0, 0.5, color="0.9")
        ax.set_xlabel("t [s]")
        ax.legend()
    a.set_ylabel("F_y / (rho g pi r^2)")
    a.set_title("force on the cylinder / Archimedes' buoyancy")
    a.set_ylim(0.8, 1.2)
    b.set_ylabel("p / (rho g depth)")
    b.set_title("pressure 2 cm under the cylinder / rho g depth")
    b.set_ylim(0.8, 1.2)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
