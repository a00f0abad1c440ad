"""Time series helpers shared by the validation plots (plot_buchner.py, plot_spheric2.py): read a CSV of
columns (`#` comment lines, a header), interpolate a run at a reference's samples, RMS over a window,
the peak in a window. A NaN sample (an elevation probe over a dry line) counts as `dry` in the RMS and
is skipped by the peak.
"""
import csv
import math


def columns(path):
    """The CSV at `path` as {header: [values]}, `#` lines skipped."""
    with open(path) as f:
        rows = list(csv.reader(l for l in f if not l.startswith("#")))
    cols = list(zip(*[[float(x) for x in r] for r in rows[1:]]))
    return {h: list(c) for h, c in zip(rows[0], cols)}


def interp(t, v, x):
    """Linear interpolation of (t, v) at x (t ascending), clamped to the ends; NaN stays NaN."""
    lo, hi = 0, len(t) - 1
    if x <= t[0]:
        return v[0]
    if x >= t[hi]:
        return v[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if t[mid] <= x:
            lo = mid
        else:
            hi = mid
    a = (x - t[lo]) / (t[hi] - t[lo])
    return v[lo] + a * (v[hi] - v[lo])


def rms(te, ve, ts, vs, lo, hi, dry=0.0):
    """RMS of the run (ts, vs) against the reference (te, ve) at the reference's samples in [lo, hi]."""
    d = []
    for t, v in zip(te, ve):
        if lo <= t <= hi:
            s = interp(ts, vs, t)
            d.append(((dry if math.isnan(s) else s) - v) ** 2)
    return math.sqrt(sum(d) / len(d)) if d else float("nan")


def peak(t, v, lo, hi):
    """The largest value in t in [lo, hi] and its time."""
    k = max((i for i in range(len(t)) if lo <= t[i] <= hi and not math.isnan(v[i])), key=lambda i: v[i])
    return v[k], t[k]


def first_above(t, v, level):
    """The first time at which v exceeds `level` (None if it never does; a NaN sample, a dry elevation
    probe, exceeds nothing)."""
    return next((a for a, b in zip(t, v) if b > level), None)
