#!/usr/bin/env python3
"""Bending convergence of the SPH solid: the clamped plate (span 20 H) and the gravity cantilever
(length 10 H) at n particles through the thickness, static deflection against Euler-Bernoulli.

    python3 docs/validation/bending_convergence.py [--solver target/release/solid-solver]
        [--n 4,6,8,12,16,20] [--set KEY=VALUE ...] [--out /tmp/bending]

Prints a Markdown table (n, particles, measured, analytic, error, residual motion, wall time) and
writes the rows as JSON to OUT/bending.json. Extra `--set` overrides go to every run (e.g. a numerics
option under test).
"""

import argparse
import json
import os
import subprocess
import sys
import time

CASES = [
    # (case file, probe, thickness H)
    ("cases/clamped_plate_2d.toml", "mid_dy", 0.01),
    ("cases/cantilever_gravity_2d.toml", "tip_dy", 0.02),
]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--solver", default="target/release/solid-solver")
    ap.add_argument("--n", default="4,6,8,12,16,20")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default="/tmp/bending")
    ap.add_argument("--cases", default="all", help="all, clamped or cantilever")
    a = ap.parse_args()
    ns = [int(v) for v in a.n.split(",") if v]
    rows = []
    for case, probe, h in CASES:
        if a.cases != "all" and a.cases not in case:
            continue
        for n in ns:
            dx = h / n
            out = os.path.join(a.out, f"{os.path.basename(case)[:-5]}_n{n}")
            cmd = [a.solver, "run", case, "--out", out, "--set", f"solid.dx={dx!r}"]
            for s in a.set:
                cmd += ["--set", s]
            t0 = time.time()
            r = subprocess.run(cmd, capture_output=True, text=True)
            wall = time.time() - t0
            if r.returncode != 0:
                sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr}")
            s = json.load(open(os.path.join(out, "summary.json")))
            c = s["analytic"][probe]
            c = c.get("Static", c)
            row = {
                "case": os.path.basename(case),
                "n": n,
                "particles": s.get("particles"),
                "measured": c["measured"],
                "analytic": c["analytic"],
                "rel_error": c["rel_error"],
                "residual_motion": c["residual_motion"],
                "wall_s": wall,
            }
            rows.append(row)
            print(
                f"| {row['case']} | {n} | {row['particles']} | {row['measured']:.4e} | "
                f"{row['analytic']:.4e} | {100 * row['rel_error']:+.1f}% | "
                f"{row['residual_motion']:.1e} | {wall:.1f} |",
                flush=True,
            )
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "bending.json"), "w") as f:
        json.dump({"set": a.set, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
