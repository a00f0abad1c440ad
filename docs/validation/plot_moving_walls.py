#!/usr/bin/env python3
"""Plots the accelerated tanks (docs/validation/moving_walls.png) and prints the numbers of
docs/validation/moving_walls.md.

Left: `cases/accelerated_tank_2d.toml` (upward, a = g/2): the water's vertical load on the tank over
-m g (1 at rest, 1.5 accelerated) and the pressure moving with the tank over its mean at rest.
Right: `cases/sloshing_tank_2d.toml` (sideways, a = g/10): the free-surface slope between the two
elevation probes against a/g, and the horizontal load over -m a.

Usage: plot_moving_walls.py OUT.png acc:DX=RUN_DIR... slosh:DX=RUN_DIR...
"""
import csv
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

G = 9.81


def read(run):
    with open(f"{run}/probes.csv") as f:
        rows = list(csv.reader(f))
    head = rows[0]
    cols = {h: [float(r[i]) for r in rows[1:]] for i, h in enumerate(head)}
    s = json.load(open(f"{run}/summary.json"))
    return cols, s["fluid_particles"] * s["particle_mass"]


def mean(c, k, t0, t1):
    v = [x for t, x in zip(c["t"], c[k]) if t0 - 1e-9 <= t <= t1 + 1e-9]
    return sum(v) / len(v)


def main():
    out = sys.argv[1]
    fig, ax = plt.subplots(2, 2, figsize=(12, 7), sharex="col")
    for arg in sys.argv[2:]:
        kind, rest = arg.split(":", 1)
        dx, run = rest.split("=", 1)
        c, m = read(run)
        t = c["t"]
        lab = f"dx = {float(dx) * 1000:g} mm"
        if kind == "acc":
            a = G / 2
            ax[0][0].plot(t, [f / (-m * G) for f in c["f_tank_y"]], lw=1, label=lab)
            p0 = mean(c, "p_bottom", 0.8, 1.0)
            ax[1][0].plot(t, [p / p0 for p in c["p_bottom"]], lw=1, label=lab)
            f0, f1 = mean(c, "f_tank_y", 0.8, 1.0), mean(c, "f_tank_y", 1.4, 1.6)
            p1 = mean(c, "p_bottom", 1.4, 1.6)
            print(f"accelerated, {lab}: load at rest {f0:.3f} N/m vs {-m * G:.3f} ({100 * (f0 / (-m * G) - 1):+.3f}%), "
                  f"accelerated {f1:.3f} vs {-m * (G + a):.3f} ({100 * (f1 / (-m * (G + a)) - 1):+.3f}%); "
                  f"p_bottom at rest {p0:.1f} Pa ({100 * (p0 / (1000 * G * 0.09) - 1):+.2f}% of rho g 0.09 m), "
                  f"ratio {p1 / p0:.4f} ({100 * (p1 / p0 / 1.5 - 1):+.2f}%)")
        else:
            a = G / 10
            sl = [(l - r) / 0.1 for l, r in zip(c["eta_left"], c["eta_right"])]
            ax[0][1].plot(t, [s / (a / G) for s in sl], lw=1, label=lab)
            ax[1][1].plot(t, [f / (-m * a) for f in c["f_tank_x"]], lw=1, label=lab)
            c["slope"] = sl
            parts = []
            for t0, t1 in [(1.8, 3.0), (1.8, t[-1]), (t[-1] - 1.0, t[-1])]:
                if t1 > t0 + 0.1:
                    parts.append(f"slope [{t0:g}, {t1:g}] s {mean(c, 'slope', t0, t1):.4f} "
                                 f"({100 * (mean(c, 'slope', t0, t1) / (a / G) - 1):+.2f}%), load "
                                 f"{100 * (mean(c, 'f_tank_x', t0, t1) / (-m * a) - 1):+.2f}%")
            print(f"sloshing, {lab}: " + "; ".join(parts))
    titles = [["upward a = g/2: load on the tank / (m g)", "sideways a = g/10: surface slope / (a/g)"],
              ["pressure 10 mm above the floor / its mean at rest", "horizontal load on the tank / (-m a)"]]
    for i in range(2):
        for j in range(2):
            ax[i][j].set_title(titles[i][j], fontsize=10)
            ax[i][j].grid(alpha=0.3)
            ax[i][j].legend(fontsize=8)
    ax[0][0].axhline(1.0, color="k", lw=0.8, ls="--")
    ax[0][0].axhline(1.5, color="k", lw=0.8, ls="--")
    ax[1][0].axhline(1.5, color="k", lw=0.8, ls="--")
    ax[0][1].axhline(1.0, color="k", lw=0.8, ls="--")
    ax[1][1].axhline(1.0, color="k", lw=0.8, ls="--")
    ax[0][0].set_ylim(0.8, 1.7)
    ax[1][0].set_ylim(0.8, 1.7)
    ax[0][1].set_ylim(-0.2, 1.3)
    ax[1][1].set_ylim(-0.5, 2.0)
    ax[1][0].set_xlabel("t [s]")
    ax[1][1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
