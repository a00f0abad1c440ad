#!/usr/bin/env python3
"""Plots and measures SPHERIC Test 2 (Kleefsman et al. 2005), docs/validation/spheric2_3d.png: the box's
pressures P1, P3 (front face) and P5, P7 (top) and the water heights H1-H4 of runs against the experiment.

Prints, for every run: each pressure sensor's impact peak (value and time: P1-P4 in t = [0.3, 0.8] s, the
first impact on the front face; P5-P8 in [0.8, 2.5] s, the top's first wetting), the RMS of the pressure against the experiment over the impact
(t = [0.38, 0.6] s) and after it (the quasi-static phase, t = [0.6, 6] s), all in kPa; each water gauge's
RMS over t = [0, 6] s (mm) and its arrival time (first height above 20 mm) against the experiment's.
The experiment is compared at its own samples (about 1 kHz), the run interpolated linearly to them.

Usage: plot_spheric2.py OUT.png LABEL=RUN_DIR...   (RUN_DIR: a `fluid-solver run cases/spheric2_3d.toml` folder)
"""
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from series import columns as read, first_above, peak, rms  # noqa: E402

REF = "cases/reference/spheric2_kleefsman2005_exp.csv"
IMPACT, QUASI, HEIGHTS = (0.38, 0.6), (0.6, 6.0), (0.0, 6.0)
# Where each sensor's impact peak is sought: the front face's first impact; the top's first wetting.
PEAK = {**{f"P{k}": (0.3, 0.8) for k in range(1, 5)}, **{f"P{k}": (0.8, 2.5) for k in range(5, 9)}}
WET = 0.02  # m: a gauge's arrival


def arrival(t, v):
    first = first_above(t, v, WET)
    return float("nan") if first is None else first


def main():
    out = sys.argv[1]
    runs = [(label, read(f"{run}/probes.csv")) for label, run in (a.split("=", 1) for a in sys.argv[2:])]
    for _, r in runs:
        r["time"] = r["t"]
    exp = read(REF)
    te = exp["time"]
    for k in range(1, 9):
        s = f"P{k}"
        ve = [p / 1000.0 for p in exp[s]]
        pe, tpe = peak(te, ve, *PEAK[s])
        line = f"{s}: experiment peak {pe:.2f} kPa at {tpe:.3f} s"
        for label, r in runs:
            ts, vs = r["time"], [p / 1000.0 for p in r[s.lower()]]
            ps, tps = peak(ts, vs, *PEAK[s])
            line += (f"\n  {label}: peak {ps:.2f} kPa at {tps:.3f} s ({100 * (ps / pe - 1):+.0f}%, "
                     f"{100 * (tps / tpe - 1):+.1f}% in time); RMS impact {rms(te, ve, ts, vs, *IMPACT):.2f}, "
                     f"quasi-static {rms(te, ve, ts, vs, *QUASI):.2f} kPa")
        print(line)
    for k in range(1, 5):
        s = f"H{k}"
        ve = exp[s]
        line = f"{s}: experiment arrival {arrival(te, ve):.3f} s, max {1000 * max(ve):.0f} mm"
        for label, r in runs:
            ts, vs = r["time"], r[s.lower()]
            # A dry line (NaN) is the floor: height 0.
            line += (f"\n  {label}: RMS {1000 * rms(te, ve, ts, vs, *HEIGHTS):.1f} mm, arrival "
                     f"{arrival(ts, vs):.3f} s")
        print(line)

    fig, axes = plt.subplots(4, 2, figsize=(11, 11), sharex=True)
    for ax, s in zip(axes[:2].flat, ["P1", "P3", "P5", "P7"]):
        ax.plot(te, [p / 1000.0 for p in exp[s]], color="k", lw=0.6, label="Kleefsman et al. 2005 (experiment)")
        for label, r in runs:
            ax.plot(r["time"], [p / 1000.0 for p in r[s.lower()]], lw=1, label=label)
        ax.set_ylabel(f"{s} (kPa)")
        # The first contact's spikes (printed above) would flatten the rest: clipped.
        ax.set_ylim(*((-5, 30) if s in ("P1", "P3") else (-2, 8)))
    for ax, s in zip(axes[2:].flat, ["H1", "H2", "H3", "H4"]):
        ax.plot(te, exp[s], color="k", lw=0.6, label="Kleefsman et al. 2005 (experiment)")
        for label, r in runs:
            ax.plot(r["time"], [0.0 if math.isnan(h) else h for h in r[s.lower()]], lw=1, label=label)
        ax.set_ylabel(f"{s} (m)")
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
        ax.set_xlim(0, 6)
    fig.tight_layout()
    fig.savefig(out, dpi=100)


if __name__ == "__main__":
    main()
