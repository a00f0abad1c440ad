#!/usr/bin/env python3
"""Plots point A of a Turek & Hron CSM3 run (docs/validation/turek_hron_csm3.png) with the published
mean +- amplitude band, and prints the measured mean, amplitude and frequency.

Usage: plot_csm3.py OUT.png RUN_DIR [T0]   (RUN_DIR: a `fem-solid run cases/turek_hron_csm3.toml` folder;
measured from T0, default 1 s)
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# Turek & Hron 2006, CSM3: mean, amplitude (mm), frequency (Hz)
PUBLISHED = {"a_dx": (-14.305, 14.305, 1.0995), "a_dy": (-63.607, 65.160, 1.0995)}


def measure(t, v, t0):
    sel = [(a, b) for a, b in zip(t, v) if a >= t0]
    vs = [b for _, b in sel]
    mx, mn = max(vs), min(vs)
    mean, amp = (mx + mn) / 2, (mx - mn) / 2
    ups = [a0 + (mean - v0) / (v1 - v0) * (a1 - a0) for (a0, v0), (a1, v1) in zip(sel, sel[1:]) if v0 < mean <= v1]
    f = (len(ups) - 1) / (ups[-1] - ups[0]) if len(ups) > 1 else float("nan")
    return mean, amp, f


def main():
    out, run = sys.argv[1], sys.argv[2]
    t0 = float(sys.argv[3]) if len(sys.argv) > 3 else 1.0
    with open(f"{run}/probes.csv") as f:
        rows = list(csv.DictReader(f))
    t = [float(r["t"]) for r in rows]
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for ax, name in zip(axes, ["a_dx", "a_dy"]):
        v = [1e3 * float(r[name]) for r in rows]
        mean, amp, f = measure(t, v, t0)
        pm, pa, pf = PUBLISHED[name]
        print(f"{name}: {mean:.3f} +- {amp:.3f} mm at {f:.4f} Hz (published {pm} +- {pa} at {pf} Hz)")
        ax.plot(t, v, label="Spillway fem-solid")
        for y in (pm - pa, pm + pa):
            ax.axhline(y, color="k", ls="--", lw=0.8)
        ax.axhline(pm, color="k", ls=":", lw=0.8, label="Turek & Hron 2006: mean, mean +- amplitude")
        ax.set_ylabel(f"point A {name[2:]} [mm]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower left")
    axes[1].set_xlabel("t [s]")
    fig.suptitle("Turek & Hron CSM3: beam under gravity, large deflection")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
