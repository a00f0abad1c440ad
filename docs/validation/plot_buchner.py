#!/usr/bin/env python3
"""Plots and measures the Buchner 2002 dam break's wall pressures (docs/validation/dam_break_buchner_2d.png):
P1 and P2 of runs against the experiment and Marrone et al. 2011's delta-SPH (H/320), in t sqrt(g/H) and
p / (rho g H); prints the impact peak (value, time: P1's first, in t* [2, 4]; P2's run-up, in [2, 7.2]), P1's first
contact (the first time it reads 0.3 rho g H), the RMS over the impact (t* in [2.3, 3.3]: P1's) and over
the quasi-static phase (t* in [4, 6]) against the experiment, each in units of rho g H.

Usage: plot_buchner.py OUT.png LABEL=RUN_DIR...   (RUN_DIR: a `fluid-solver run cases/dam_break_buchner_2d.toml` folder)
"""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from series import columns, first_above, peak, rms  # noqa: E402

H, G = 0.6, 9.81
T = math.sqrt(H / G)
P = 1000.0 * G * H
REF = "cases/reference"
# P1's first contact: the first time it reads this, in rho g H (about half the experiment's plateau;
# a single sample's peak moves by 20-70% under a perturbation of the flow, this time by 4-6%:
# sound_speed.md)
RISE = 0.3


def read_csv(path, tcol, vcol):
    c = columns(path)
    return c[tcol], c[vcol]


def main():
    out = sys.argv[1]
    runs = [a.split("=", 1) for a in sys.argv[2:]]
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    # The impact peak: P1's first (t* in [2, 4]); P2 sees the run-up only (t* in [2, 7.2]).
    window = {"P1": (2.0, 4.0), "P2": (2.0, 7.2)}
    for ax, name, sensor in zip(axes, ["p1", "p2"], ["P1", "P2"]):
        lo, hi = window[sensor]
        te, ve = read_csv(f"{REF}/buchner2002_exp_pressure_{sensor}.csv", "time", sensor)
        tm, vm = read_csv(f"{REF}/marrone2011_sim_pressure_{sensor}.csv", "time", "h320")
        ax.plot(te, ve, "k.", ms=3, label="Buchner 2002 (experiment)")
        ax.plot(tm, vm, color="0.5", lw=1, label="Marrone et al. 2011 (delta-SPH, H/320)")
        pe, tpe = peak(te, ve, lo, hi)
        pm, tpm = peak(tm, vm, lo, hi)
        rise = first_above(te, ve, RISE) if sensor == "P1" else None
        print(f"{sensor}: experiment peak {pe:.3f} at t* {tpe:.3f}"
              + (f", first above {RISE} at t* {rise:.3f}" if rise else "")
              + f"; Marrone H/320 peak {pm:.3f} at {tpm:.3f}, "
              f"RMS impact {rms(te, ve, tm, vm, 2.3, 3.3):.3f}, quasi-static {rms(te, ve, tm, vm, 4.0, 6.0):.3f}")
        for label, run in runs:
            with open(f"{run}/probes.csv") as f:
                rows = list(csv.reader(f))
            i = rows[0].index(name)
            ts = [float(r[0]) / T for r in rows[1:]]
            vs = [float(r[i]) / P for r in rows[1:]]
            ax.plot(ts, vs, lw=1, label=label)
            ps, tps = peak(ts, vs, lo, hi)
            first = first_above(ts, vs, RISE) if rise else None
            print(f"{sensor} {label}: peak {ps:.3f} at t* {tps:.3f} ({100 * (ps / pe - 1):+.1f}%, "
                  f"{100 * (tps / tpe - 1):+.1f}% in time)"
                  + (f", first above {RISE} at t* {first:.3f} ({100 * (first / rise - 1):+.1f}%)" if first else "")
                  + f"; RMS impact {rms(te, ve, ts, vs, 2.3, 3.3):.3f}, "
                  f"quasi-static {rms(te, ve, ts, vs, 4.0, 6.0):.3f}")
        ax.set_ylabel(f"{sensor}: p / (rho g H)")
        ax.set_ylim(-0.2, 1.6)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("t sqrt(g / H)")
    axes[1].set_xlim(1.5, 7.2)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
