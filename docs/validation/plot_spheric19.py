#!/usr/bin/env python3
"""SPHERIC Test 19 (docs/validation/spheric19_2d.md): the three markers' horizontal displacement of
coupled runs against the experiment (cases/reference/spheric19_exp_marker*_dx.csv); prints each run's
RMS error at the experiment's times (the run interpolated linearly) and its peaks.

Usage: plot_spheric19.py OUT.png LABEL=RUN_DIR...   (RUN_DIR: a `coupler run cases/spheric19_2d.toml`
folder; its solid/probes.csv holds marker1_dx, marker2_dx, marker3_dx)
"""
import bisect
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REF = os.path.join(HERE, "..", "..", "cases", "reference")


def experiment(m):
    rows = []
    with open(os.path.join(REF, f"spheric19_exp_marker{m}_dx.csv")) as f:
        for line in f:
            if line.startswith("#") or line.startswith("t,") or not line.strip():
                continue
            t, d = line.split(",")
            rows.append((float(t), float(d)))
    return rows


def read(run):
    with open(os.path.join(run, "solid", "probes.csv")) as f:
        rows = list(csv.reader(f))
    head = rows[0]
    return {h: [float(r[i]) for r in rows[1:]] for i, h in enumerate(head)}


def at(t, y, x):
    i = bisect.bisect_left(t, x)
    if i <= 0:
        return y[0]
    if i >= len(t):
        return float("nan")
    w = (x - t[i - 1]) / (t[i] - t[i - 1])
    return y[i - 1] * (1 - w) + y[i] * w


def main():
    out = sys.argv[1]
    runs = [a.split("=", 1) for a in sys.argv[2:]]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for m in (1, 2, 3):
        e = experiment(m)
        ax[m - 1].plot([t for t, _ in e], [d * 1e3 for _, d in e], "ko", ms=3, label="Liao et al. 2015 (experiment)")
    for label, run in runs:
        c = read(run)
        t = c["t"]
        line = [f"{label}:"]
        for m in (1, 2, 3):
            y = c[f"marker{m}_dx"]
            ax[m - 1].plot(t, [v * 1e3 for v in y], lw=1, label=label)
            e = experiment(m)
            d = [at(t, y, te) - de for te, de in e]
            d = [v for v in d if not math.isnan(v)]
            rms = math.sqrt(sum(v * v for v in d) / len(d))
            k = max(range(len(y)), key=lambda i: y[i])
            line.append(f"marker {m} RMS {rms * 1e3:.2f} mm, peak {y[k] * 1e3:.1f} mm at {t[k]:.3f} s")
        print("  ".join(line))
    for m in (1, 2, 3):
        ax[m - 1].set_title(f"marker {m} ({[87.5, 65, 40][m - 1]} mm above the clamp)", fontsize=10)
        ax[m - 1].set_xlabel("t [s]")
        ax[m - 1].set_ylabel("dx [mm]")
        ax[m - 1].set_xlim(0.2, 0.5)
        ax[m - 1].grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
