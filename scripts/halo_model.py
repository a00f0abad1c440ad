#!/usr/bin/env python3
"""A model of the fluid's halo exchange on N ranks (issue 26): bytes per step per rank against each
rank's own work, for a case at a fine spacing, from a coarse run's particle positions.

    python3 scripts/halo_model.py RUN_DIR --coarse-dx 0.005 --dx 0.001 0.0005 --ranks 16 64 256 1024 \
        [--times 0 0.12]

RUN_DIR holds a fluid run's `fluid/fluid_*.vtu` (a coupled run's `fluid/` folder or a standalone run);
the particles of kind 0 (fluid) and 1 (walls and structure) of the output nearest each time are put on a
voxel grid of the fine spacing (each coarse fluid particle standing for (coarse/fine)^3 fine particles
spread over its coarse cell, each wall particle for (coarse/fine)^2: walls keep their layer count), the
work (the fluid and the walls within one support of it) is split by recursive coordinate bisection
(each cut across the longest side of what the box holds, at the work's share of the ranks on either side:
the decomposition a code balances by particle count), and
each rank's halo is what lies within one kernel support (2h = 2.6 dx) of its box and belongs to another
rank. Per halo particle and step: fluid 28 bytes (position and velocity after the drift, density after
the density pass: the pressure follows from it), wall 20 bytes (the wall's extrapolated pressure and
density and its viscous velocity, after the wall pass), f32 as the solver holds them. The time per step:
the rank's own particles at one core's rate (`--rate`), against three exchanges a step with each
neighbour rank and the step's all-reduce (`--latency` each) plus the halo's bytes (`--bandwidth`), not
overlapped. The continuity density, the corrected gradient and shifting exchange more (their rates and
matrices), and a rank owning walls far from the water pays their empty searches: neither is modelled.
Only numpy is needed.

`--scheme wide --halo-supports S` models what `fluid_solver::ranks` implements instead (docs/ranks.md):
a halo of S supports (2.5 with the default options, one more with Adami walls or moving walls under
the Adami pressure, one more with the corrected gradient) whose particles each rank steps itself, so
that one exchange a step suffices: the rank's work is its own particles and its halo's, each halo
fluid particle costs a full record (56 bytes in 3D: position, velocity, acceleration, density, density
rate, pressure, id, neighbour count), the walls near a rank are held by it and not exchanged, and each
of the step's three collectives (rank 0's command, the exchange, the statistics' reduction) is an
MPI_Alltoall of the byte counts and an MPI_Alltoallv of the bytes: 6 (N - 1) latencies a step. The
rebalancing every 200 steps (every position to every rank, the cuts computed on each) is left out.
"""

import argparse
import os
import re
import struct
import sys

import numpy as np

SUPPORT = 2.6  # kernel support 2h in units of dx (Wendland at h = 1.3 dx)
FLUID_BYTES = 28
WALL_BYTES = 20


def read_vtu(path):
    """Points (n x 3) and the `kind` array of one of the fluid solver's VTU files (raw appended data,
    UInt64 block headers)."""
    raw = open(path, "rb").read()
    head_end = raw.index(b"<AppendedData")
    head = raw[:head_end].decode()
    base = raw.index(b"_", head_end) + 1

    def block(name, dtype):
        m = re.search(r'Name="%s"[^>]*offset="(\d+)"' % name, head)
        if m is None:
            sys.exit(f"{path}: no DataArray {name}")
        off = base + int(m.group(1))
        (nbytes,) = struct.unpack("<Q", raw[off : off + 8])
        return np.frombuffer(raw[off + 8 : off + 8 + nbytes], dtype=dtype)

    pts = block("Points", "<f4").reshape(-1, 3).astype(np.float64)
    kind = block("kind", "<u4")
    return pts, kind


def output_times(run_dir):
    """(time, file) of every output listed in the run's `fluid.pvd`."""
    pvd = os.path.join(run_dir, "fluid.pvd")
    if not os.path.exists(pvd):
        pvd = os.path.join(run_dir, "fluid", "fluid.pvd")
    if not os.path.exists(pvd):
        sys.exit(f"{run_dir}: no fluid.pvd here or in fluid/ (give a fluid run's output folder)")
    text = open(pvd).read()
    out = []
    for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', text):
        out.append((float(t), os.path.join(os.path.dirname(pvd), f)))
    if not out:
        sys.exit(f"{pvd}: no outputs")
    return out


def voxel_counts(pts, lo, shape, coarse, fine, surface=False):
    """Fine-particle counts on the fine voxel grid, in units of 1/r particle (r = coarse / fine) so
    that every count and sum is an exact integer: a coarse cell holding k coarse fluid particles holds
    k r^3 fine ones, k in each of its r^3 fine voxels (k r units each), so the totals are kept. With
    `surface` (walls: as many layers at any spacing, so their count goes as the area) k r^2, k / r in
    each (k units)."""
    r = int(round(coarse / fine))
    cshape = tuple(-(-s // r) for s in shape)
    idx = np.floor((pts - lo) / coarse).astype(np.int64)
    idx = np.clip(idx, 0, np.array(cshape) - 1)
    c = np.zeros(cshape, dtype=np.int64)
    np.add.at(c, (idx[:, 0], idx[:, 1], idx[:, 2]), 1 if surface else r)
    f = np.repeat(np.repeat(np.repeat(c, r, 0), r, 1), r, 2)
    return f[: shape[0], : shape[1], : shape[2]]


def prefix(a):
    """Summed-volume table with a zero first plane on each axis."""
    s = np.zeros(tuple(n + 1 for n in a.shape), dtype=np.int64)
    s[1:, 1:, 1:] = a.cumsum(0).cumsum(1).cumsum(2)
    return s


def box_sum(s, b):
    (x0, x1), (y0, y1), (z0, z1) = b
    return (
        s[x1, y1, z1] - s[x0, y1, z1] - s[x1, y0, z1] - s[x1, y1, z0]
        + s[x0, y0, z1] + s[x0, y1, z0] + s[x1, y0, z0] - s[x0, y0, z0]
    )


def lower(s, box, d, m):
    """The count in planes `lo..m` of `box` along axis `d`."""
    part = list(box)
    part[d] = (box[d][0], m)
    return box_sum(s, tuple(part))


def first_plane(s, box, d, a, b, enough):
    """The smallest `m` in `a..=b` with `enough(lower(s, box, d, m))` (monotone in `m`); `b + 1` if none."""
    while a <= b:
        m = (a + b) // 2
        if enough(lower(s, box, d, m)):
            b = m - 1
        else:
            a = m + 1
    return a


def tight(s, box):
    """The smallest box inside `box` holding all of its count."""
    total = box_sum(s, box)
    out = []
    for d in range(3):
        lo, hi = box[d]
        first = first_plane(s, box, d, lo + 1, hi, lambda c: c > 0) - 1
        last = first_plane(s, box, d, lo, hi, lambda c: c >= total)
        out.append((first, max(last, first + 1)))
    return out


def rcb(s, box, ranks):
    """Boxes of `ranks` parts of `box`, cut across the longest side at the count's share."""
    if ranks == 1:
        return [box]
    left = ranks // 2
    total = box_sum(s, box)
    # cut across the longest side of what the box holds (its own sides may span empty tank)
    ext = [hi - lo for lo, hi in tight(s, box)]
    axis = int(np.argmax(ext))
    lo, hi = box[axis]
    target = total * left / ranks
    # the smallest cut whose lower part holds the target share
    best = first_plane(s, box, axis, lo + 1, hi - 1, lambda c: c >= target)
    if best > hi - 1:
        best = lo + 1
    low, high = list(box), list(box)
    low[axis] = (lo, best)
    high[axis] = (best, hi)
    return rcb(s, tuple(low), left) + rcb(s, tuple(high), ranks - left)


def grow(b, w, shape):
    return tuple((max(lo - w, 0), min(hi + w, n)) for (lo, hi), n in zip(b, shape))


def near(fluid, w):
    """Voxels within `w` voxels (a cube) of a fluid voxel."""
    s = prefix(fluid)
    nx, ny, nz = fluid.shape
    x0 = np.clip(np.arange(nx) - w, 0, nx)
    x1 = np.clip(np.arange(nx) + w + 1, 0, nx)
    y0 = np.clip(np.arange(ny) - w, 0, ny)
    y1 = np.clip(np.arange(ny) + w + 1, 0, ny)
    z0 = np.clip(np.arange(nz) - w, 0, nz)
    z1 = np.clip(np.arange(nz) + w + 1, 0, nz)
    # box_sum with arrays of bounds: every voxel's cube at once
    cubes = ((x0[:, None, None], x1[:, None, None]), (y0[None, :, None], y1[None, :, None]),
             (z0[None, None, :], z1[None, None, :]))
    return box_sum(s, cubes) > 0


def model(fluid, walls, ranks, unit, support=SUPPORT):
    """Per rank: own fluid, own walls, halo fluid, halo walls (particles; the counts are in units of
    1 / `unit` particle) and the neighbour ranks."""
    shape = fluid.shape
    sf, sw = prefix(fluid), prefix(walls)
    whole = tuple((0, n) for n in shape)
    boxes = rcb(sf + sw, whole, ranks)  # balanced on the work: the fluid and the walls near it
    w = int(np.ceil(support))
    rows = []
    for b in boxes:
        g = grow(b, w, shape)
        own_f, own_w = box_sum(sf, b), box_sum(sw, b)
        halo_f = box_sum(sf, g) - own_f
        halo_w = box_sum(sw, g) - own_w
        nbrs = sum(
            1
            for c in boxes
            if c is not b
            and all(c[d][0] < g[d][1] and g[d][0] < c[d][1] for d in range(3))
        )
        rows.append((own_f / unit, own_w / unit, halo_f / unit, halo_w / unit, nbrs))
    return np.array(rows, dtype=np.float64)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir")
    ap.add_argument("--coarse-dx", type=float, required=True)
    ap.add_argument("--dx", type=float, nargs="+", default=[0.001, 0.0005])
    ap.add_argument("--ranks", type=int, nargs="+", default=[16, 64, 256, 1024])
    ap.add_argument("--times", type=float, nargs="+", default=[0.0])
    ap.add_argument("--rate", type=float, default=0.97e6,
                    help="particle-steps/s of one core (fluid and walls; docs/benchmarks.md, 3D)")
    ap.add_argument("--latency", type=float, default=2e-6, help="s per message")
    ap.add_argument("--bandwidth", type=float, default=0.39e9,
                    help="bytes/s per rank (12.5 GB/s, EDR InfiniBand, shared by 32 ranks of a node)")
    ap.add_argument("--end-time", type=float, default=0.4, help="s of flow for the last column")
    ap.add_argument("--dt-per-dx", type=float, default=1.111e-2,
                    help="fluid step per metre of dx (the 3D gate: 5.56e-5 s at 5 mm)")
    ap.add_argument("--scheme", choices=["thin", "wide"], default="thin",
                    help="thin: one support, three exchanges a step (the model above); wide: what "
                         "fluid_solver::ranks implements (see --halo-supports)")
    ap.add_argument("--halo-supports", type=float, default=2.5,
                    help="the wide scheme's halo in kernel supports")
    args = ap.parse_args()
    wide = args.scheme == "wide"
    halo_w = args.halo_supports * SUPPORT if wide else SUPPORT
    outs = output_times(args.run_dir)
    print("| dx | t (s) | ranks | fluid / rank | walls near water / rank | halo, fluid + walls (max) | "
          "halo / own there | neighbour ranks (max) | bytes / step (max) | compute / step | exchange / step | "
          "exchange / compute | 0.4 s of flow |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for t in args.times:
        tt, path = min(outs, key=lambda o: abs(o[0] - t))
        pts, kind = read_vtu(path)
        lo = pts.min(0) - 0.5 * args.coarse_dx
        hi = pts.max(0) + 0.5 * args.coarse_dx
        for dx in args.dx:
            shape = tuple(int(np.ceil((hi[d] - lo[d]) / dx)) for d in range(3))
            fluid = voxel_counts(pts[kind == 0], lo, shape, args.coarse_dx, dx)
            walls = voxel_counts(pts[kind != 0], lo, shape, args.coarse_dx, dx, surface=True)
            # only the walls within one support of the water do work or need exchanging
            walls = walls * near(fluid, int(np.ceil(SUPPORT)))
            steps = args.end_time / (args.dt_per_dx * dx)
            for n in args.ranks:
                r = model(fluid, walls, n, int(round(args.coarse_dx / dx)), halo_w)
                own = r[:, 0] + r[:, 1]
                halo = r[:, 2] + r[:, 3]
                i = int(np.argmax(halo))
                if wide:
                    # the rank steps its halo too; only the fluid's full records travel, in three
                    # collectives (the command, the records, the statistics), each two all-to-alls
                    bytes_ = 56 * r[:, 2]
                    comp = (own + halo).max() / args.rate
                    comm = 6 * (n - 1) * args.latency + bytes_.max() / args.bandwidth
                else:
                    bytes_ = FLUID_BYTES * r[:, 2] + WALL_BYTES * r[:, 3]
                    comp = own.max() / args.rate
                    # three exchanges a step (positions and velocities after the drift, densities
                    # after the density pass, the walls' state after the wall pass), each a message
                    # to every neighbour rank, and the time step's all-reduce (2 log2 N latencies)
                    comm = (3 * r[:, 4].max() + 2 * np.log2(n)) * args.latency + bytes_.max() / args.bandwidth
                run_h = steps * (comp + comm) / 3600
                print(f"| {dx * 1e3:g} mm | {tt:.2f} | {n} | {r[:, 0].mean():,.0f} | {r[:, 1].mean():,.0f} | "
                      f"{halo.max():,.0f} | {halo[i] / own[i]:.2f} | {r[:, 4].max():.0f} | "
                      f"{bytes_.max() / 1e6:.2f} MB | {comp * 1e3:.2f} ms | {comm * 1e3:.3f} ms | "
                      f"{comm / comp:.2f} | {run_h:.2f} h |")


if __name__ == "__main__":
    main()
