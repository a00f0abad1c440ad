#!/usr/bin/env python3
"""hydrostatic-fluid: a water column at rest as a Spillway fluid participant, written in Python on
``spillway_participant`` (``run_fluid``). It solves nothing: it pushes the hydrostatic pressure
``p = rho |g| depth`` of a still water column onto the wetted face of the solid, a load test for a solid
(``solid-solver``, ``fem-solid``, a Python solid) without a fluid solver, and the minimal example of the
fluid's side of ``docs/interface.md``.

What it reads from the case:

``[fluid]``             ``dx`` (m, required, > 0): the fluid's spacing, part of the contract: the solids
                        (``fem-solid``'s interface spacing) and the coupler's spacing report read it. It
                        has no particles of its own; other ``[fluid]`` keys are ignored.
``[fluid.hydrostatic]`` its own keys (unknown ones refused):

``surface``     m, required: the level of the free surface along "up" (``-gravity / |gravity|``)
``normal``      required, ``dimension`` components: the wetted face's outward normal (from the solid into
                the water; normalised)
``density``     kg/m^3, default 1000: the water's
``region``      ``{ min, max }``, default everything: only interface particles whose reference position
                lies in this box (boundary included) can be wetted (e.g. the span between two clamps)
``follow``      default ``false``: the depth of each particle at its reference position (a dead load,
                the load a beam formula assumes); ``true``: at its current position (the water's
                surface stays, the face moves in it)
``stable_dt``   s, default ``probe_interval`` (else ``output_interval``): the window it suggests in the
                hello (any window suits a static load; ``coupling.time_window`` wins)

The wetted face: of the interface particles inside ``region`` (reference positions: the solid's state at
the first window of a fresh run, kept in the checkpoints), those whose coordinate along ``normal`` is
within half their own spacing ``s_i = V_i^(1/d)`` of the largest (a flat face normal to ``normal``;
``V_i`` the volume the solid sends in its geometry). Each gets the force ``-p_i A_i normal``, with the
area ``A_i = V_i^((d-1)/d)`` (per metre of depth in 2D) and the pressure ``p_i = rho |g| max(0, surface -
up . (x_i + s_i/2 normal))`` at the face, half a spacing out from the particle. The solid applies gravity
to itself in a coupled run: the load is the water's only, not the structure's weight.

``probes.csv``: ``load_x``, ``load_y`` (``load_z``): the total force it sends, N (N per metre in 2D),
at ``t = 0`` and at the end of each probe window. ``summary.json``: ``hydrostatic``: the wetted
particles, their area, the largest pressure, the total force.
"""

import math
import os
import sys
from array import array

sys.dont_write_bytecode = True  # keep the source folder clean
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import spillway_participant as sp  # noqa: E402

WHO = "hydrostatic-fluid"
KEYS = {"surface", "normal", "density", "region", "follow", "stable_dt"}


class HydrostaticFluid:
    """The solver object ``spillway_participant.run_fluid`` drives."""

    def __init__(self, case: dict, args):
        ck = sp.Checker(args.case)
        dim = sp.check_header(ck, case)
        fluid = ck.table("fluid", case.get("fluid"))
        if "fluid" not in case:
            ck.error("fluid", "missing table (dx, and [fluid.hydrostatic])")
        ck.positive("fluid.dx", fluid.get("dx"), "m")
        self.dx = fluid.get("dx")
        h = ck.table("fluid.hydrostatic", fluid.get("hydrostatic"))
        if "hydrostatic" not in fluid:
            ck.error("fluid.hydrostatic", "missing table (surface, normal)")
        ck.known_keys("fluid.hydrostatic", h, KEYS)
        self.dimension = dim
        ck.number("fluid.hydrostatic.surface", h.get("surface"), "m")
        self.surface = h.get("surface", 0.0)
        self.density = h.get("density", 1000.0)
        ck.positive("fluid.hydrostatic.density", self.density, "kg/m^3")
        self.normal = (0.0, 0.0, 1.0)
        if dim and ck.vector("fluid.hydrostatic.normal", h.get("normal"), dim):
            n = [float(v) for v in h["normal"]] + [0.0] * (3 - dim)
            length = math.sqrt(sum(v * v for v in n))
            if length == 0.0:
                ck.error("fluid.hydrostatic.normal", "must not be zero")
            else:
                self.normal = tuple(v / length for v in n)
        self.region = None
        if "region" in h:
            r = h["region"]
            if not isinstance(r, dict) or set(r) != {"min", "max"}:
                ck.error("fluid.hydrostatic.region", f"expected {{ min = [...], max = [...] }}, got {r!r}")
            elif dim and (ck.vector("fluid.hydrostatic.region.min", r["min"], dim)
                          and ck.vector("fluid.hydrostatic.region.max", r["max"], dim)):
                if any(r["max"][d] < r["min"][d] for d in range(dim)):
                    ck.error("fluid.hydrostatic.region", "max must not be below min on any axis")
                self.region = ([float(v) for v in r["min"]], [float(v) for v in r["max"]])
        self.follow = h.get("follow", False)
        if not isinstance(self.follow, bool):
            ck.error("fluid.hydrostatic.follow", f"expected true or false, got {self.follow!r}")
        default_dt = case.get("probe_interval", case.get("output_interval"))
        self._stable_dt = h.get("stable_dt", default_dt)
        ck.positive("fluid.hydrostatic.stable_dt" if "stable_dt" in h else "probe_interval",
                    self._stable_dt, "s")
        g = sp.gravity_of(case, dim or 2)
        self.g = math.sqrt(sum(v * v for v in g))
        if self.g == 0.0:
            ck.error("gravity", "is zero: a water column at rest has no pressure then")
            self.up = (0.0, 0.0, 1.0)
        else:
            self.up = tuple(-v / self.g for v in g)
        ck.finish()
        self.n = 0
        self.reference = array("d")
        self.current = None
        self.wetted = []  # (index, area, half spacing)
        self._forces = None

    # -- run_fluid's interface ----------------------------------------------------------------------

    def stable_dt(self):
        return float(self._stable_dt)

    def start(self, volumes, state):
        """The geometry and the first state: the reference positions and the wetted face."""
        self.n = len(volumes)
        self.reference = array("d", (state[9 * i + d] for i in range(self.n) for d in range(3)))
        self._find_face(volumes)

    def restore(self, saved):
        """A restart: the reference positions of the fresh run (the state at W is deflected)."""
        ref = saved["reference"]
        if len(ref) != 3 * self.n:
            raise ValueError(f"the checkpoint holds {len(ref) // 3} positions, the interface has {self.n}")
        self.reference = array("d", ref)
        self._find_face(self.volumes)
        self._forces = None

    def save(self):
        return {"reference": list(self.reference)}

    def step(self, state, t, dt):
        if self.follow:
            self.current = state
            self._forces = None

    def forces(self):
        if self._forces is None:
            self._forces = self._load()
        return self._forces

    def probe_names(self):
        return ["load_x", "load_y", "load_z"][:self.dimension]

    def probes(self, t):
        return self.total()[:self.dimension]

    def summary(self):
        area = sum(a for _, a, _ in self.wetted)
        return {"hydrostatic": {
            "wetted_particles": len(self.wetted), "wetted_area": area,
            "max_pressure": max((self._pressure(i, s) for i, _, s in self.wetted), default=0.0),
            "total_force": self.total()[:self.dimension] if self.n else None,
            "follow": self.follow}}

    def describe(self):
        return (f", {self.dimension}D, water {self.density:g} kg/m^3, surface at {self.surface:g} m, "
                f"wetted face normal {list(self.normal[:self.dimension])}")

    # -- the load -----------------------------------------------------------------------------------

    def _position(self, i):
        if self.follow and self.current is not None:
            return tuple(self.current[9 * i + d] for d in range(3))
        return tuple(self.reference[3 * i + d] for d in range(3))

    def _find_face(self, volumes):
        self.volumes = volumes
        d = self.dimension
        inside = []
        for i in range(self.n):
            x = self.reference[3 * i:3 * i + 3]
            if self.region is not None and any(
                    not (self.region[0][k] <= x[k] <= self.region[1][k]) for k in range(d)):
                continue
            inside.append(i)
        if not inside:
            raise ValueError("no interface particle lies in fluid.hydrostatic.region")
        along = {i: sum(self.reference[3 * i + k] * self.normal[k] for k in range(3)) for i in inside}
        top = max(along.values())
        self.wetted = []
        for i in inside:
            s = volumes[i] ** (1.0 / d)
            if along[i] >= top - 0.5 * s:
                self.wetted.append((i, volumes[i] / s, 0.5 * s))

    def _pressure(self, i, half):
        x = self._position(i)
        face = [x[k] + half * self.normal[k] for k in range(3)]
        depth = self.surface - sum(face[k] * self.up[k] for k in range(3))
        return self.density * self.g * max(0.0, depth)

    def _load(self):
        f = array("f", bytes(4 * 3 * self.n))
        for i, area, half in self.wetted:
            p = self._pressure(i, half)
            for k in range(3):
                f[3 * i + k] = -p * area * self.normal[k]
        return f

    def total(self):
        f = self.forces()
        return [math.fsum(f[3 * i + k] for i in range(self.n)) for k in range(3)]


def build(case, args):
    return HydrostaticFluid(case, args)


if __name__ == "__main__":
    sys.exit(sp.fluid_main(build, WHO))
