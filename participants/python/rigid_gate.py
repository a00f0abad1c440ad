#!/usr/bin/env python3
"""rigid-gate: a rigid gate on a hinge with a rotational spring (and damper), as a Spillway solid
participant written in Python on ``spillway_participant``.

Geometry: the case's ``[solid]``: ``dx`` and ``[[solid.blocks]]`` (``min``, ``max``), filled exactly as
``fake-solid`` fills them (the f32 lattice ``min + (i + 1/2) dx``, x fastest, ``floor(len / dx + 1e-4)``
points per axis, boxes in case order; ids 0..N-1 in that order; every particle on the interface, volume
``dx^dimension``). ``solid.density`` gives each particle the mass ``density dx^dimension``.

Its own keys, in ``[solid.python_gate]`` (or a top-level ``[python_gate]``, which today's coupler and
fluid-solver refuse: see README.md):

``motion``     ``"spring"`` (default) or ``"fixed"`` (the lattice, at rest, as ``fake-solid`` with
               ``motion = "fixed"``)
``hinge``      point on the hinge axis, m (``dimension`` components; required for ``"spring"``)
``axis``       3D only: the hinge's direction (normalised; default ``[0, 1, 0]``); in 2D the gate turns
               in the x-y plane, angle positive counter-clockwise
``stiffness``  rotational spring ``k``, N m/rad (per metre of depth in 2D), >= 0; required for
               ``"spring"``; the spring is relaxed at the initial angle 0
``damping``    rotational damper ``c``, N m s/rad (per metre of depth in 2D), >= 0, default 0
``inertia``    moment of inertia about the hinge, kg m^2 (per metre of depth in 2D); default from the
               particles: ``sum m (r_perp^2 + dx^2 / 6)`` (each lattice cell's own inertia included, so a
               full box gets the continuum value)
``weight``     include the gate's weight (the case's ``gravity``) in the moment, default true

Dynamics, once per window with the window's fluid forces held constant:
``I theta'' = M_fluid + M_weight(theta) - k theta - c theta'``, ``M_fluid = sum (x_i - hinge) x F_i``
(about the axis, at the window's start positions), integrated with velocity Verlet in
``max(plan substeps, ceil(dt_w / own stable step))`` sub-steps (own stable step: 1/50 of the natural
period, and ``0.1 I / c``).

``probes.csv``: ``gate_angle`` (rad), ``gate_omega`` (rad/s), ``gate_moment`` (the fluid's moment about
the hinge, N m per m in 2D), ``gate_force_x``, ``gate_force_y`` (``gate_force_z``): the fluid's total
force (at ``t = 0`` the forces read in window 0, at the end of window ``n`` those used in window ``n``,
as ``fake-solid``).
"""

import math
import os
import sys
from array import array

sys.dont_write_bytecode = True  # keep the source folder clean
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import spillway_participant as sp  # noqa: E402

WHO = "rigid-gate"
GATE_KEYS = {"motion", "hinge", "axis", "stiffness", "damping", "inertia", "weight"}


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _rotation(u, theta):
    """The rotation matrix by ``theta`` about the unit vector ``u`` (Rodrigues)."""
    c, s = math.cos(theta), math.sin(theta)
    x, y, z = u
    t = 1.0 - c
    return ((c + x * x * t, x * y * t - z * s, x * z * t + y * s),
            (y * x * t + z * s, c + y * y * t, y * z * t - x * s),
            (z * x * t - y * s, z * y * t + x * s, c + z * z * t))


def _apply(m, v):
    return (m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2])


class RigidGate:
    """The solver object ``spillway_participant.run_solid`` drives."""

    def __init__(self, case: dict, args):
        ck = sp.Checker(args.case)
        dim = sp.check_header(ck, case)
        solid = ck.table("solid", case.get("solid"))
        if "solid" not in case:
            ck.error("solid", "missing table (the gate's geometry: dx, blocks)")
        dx = solid.get("dx")
        ok = ck.positive("solid.dx", dx, "m")
        blocks = solid.get("blocks")
        if not isinstance(blocks, list) or not blocks:
            ck.error("solid.blocks", "at least one block is required")
            blocks = []
        for i, b in enumerate(blocks):
            if not isinstance(b, dict):
                ck.error(f"solid.blocks[{i}]", "expected a table with min and max")
                ok = False
                continue
            for k in b:
                if k not in ("min", "max"):
                    ck.error(f"solid.blocks[{i}].{k}", "unknown key; valid keys here: max, min")
            good = bool(dim) and ck.vector(f"solid.blocks[{i}].min", b.get("min"), dim)
            good = good and ck.vector(f"solid.blocks[{i}].max", b.get("max"), dim)
            if good and any(b["max"][d] <= b["min"][d] for d in range(dim)):
                ck.error(f"solid.blocks[{i}]", "max must exceed min on every axis")
                good = False
            ok = ok and good

        top = case.get("python_gate")
        nested = solid.get("python_gate")
        if top is not None and nested is not None:
            ck.error("python_gate", "given twice: keep one of [python_gate] and [solid.python_gate]")
        where = "python_gate" if top is not None else "solid.python_gate"
        gate = ck.table(where, top if top is not None else nested)
        ck.known_keys(where, gate, GATE_KEYS)
        motion = gate.get("motion", "spring")
        if motion not in ("spring", "fixed"):
            ck.error(f"{where}.motion", f"expected \"spring\" or \"fixed\", got {motion!r}")
            motion = "fixed"
        self.motion = motion
        self.dimension = dim
        self.hinge = (0.0, 0.0, 0.0)
        self.axis = (0.0, 0.0, 1.0)
        self.k = 0.0
        self.c = 0.0
        self.use_weight = True
        inertia = gate.get("inertia")
        density = solid.get("density")
        if motion == "spring":
            if dim and ck.vector(f"{where}.hinge", gate.get("hinge"), dim):
                self.hinge = tuple(float(v) for v in gate["hinge"]) + (0.0,) * (3 - dim)
            if ck.non_negative(f"{where}.stiffness", gate.get("stiffness"), "N m/rad"):
                self.k = float(gate["stiffness"])
            if ck.non_negative(f"{where}.damping", gate.get("damping"), "N m s/rad", required=False):
                self.c = float(gate.get("damping", 0.0))
            if "axis" in gate:
                if dim == 2:
                    ck.error(f"{where}.axis", "2D gates turn in the x-y plane (about z): no axis")
                elif dim == 3 and ck.vector(f"{where}.axis", gate["axis"], 3):
                    norm = math.sqrt(sum(float(v) ** 2 for v in gate["axis"]))
                    if norm == 0:
                        ck.error(f"{where}.axis", "must not be zero")
                    else:
                        self.axis = tuple(float(v) / norm for v in gate["axis"])
            elif dim == 3:
                self.axis = (0.0, 1.0, 0.0)
            w = gate.get("weight", True)
            if not isinstance(w, bool):
                ck.error(f"{where}.weight", f"expected true or false, got {w!r}")
            else:
                self.use_weight = w
            if inertia is not None:
                ck.positive(f"{where}.inertia", inertia, "kg m^2")
            if inertia is None or self.use_weight:
                ck.positive("solid.density", density, "kg/m^3")
        # [[solid.probes]] of kind "displacement" (as solid-solver's: the particle nearest `point`,
        # one component); other kinds and keys of [solid] are solid-solver's and left alone.
        self.disp_probes = []
        for i, pr in enumerate(solid.get("probes") or []):
            if not isinstance(pr, dict) or pr.get("kind") != "displacement":
                continue
            comp = {"x": 0, "y": 1, "z": 2}.get(pr.get("component"))
            if comp is None or comp >= (dim or 3):
                ck.error(f"solid.probes[{i}].component", "expected \"x\", \"y\" (or \"z\" in 3D)")
                continue
            if not (dim and ck.vector(f"solid.probes[{i}].point", pr.get("point"), dim)):
                continue
            self.disp_probes.append((str(pr.get("name")), [float(v) for v in pr["point"]], comp))
        ck.finish()

        # the lattice, exactly fake-solid's (f32), each point as 3 floats (z = 0 in 2D)
        self.x0 = []
        for b in blocks:
            for p in sp.lattice_box(b["min"], b["max"], dx, dim):
                self.x0.append(tuple(p) + (0.0,) * (3 - dim))
        if not self.x0:
            ck.error("solid.blocks", "the blocks hold no lattice point of spacing dx")
            ck.finish()
        self.n = len(self.x0)
        # each displacement probe's particle: the nearest to its point
        self.disp_probes = [
            (name, min(range(self.n), key=lambda k: sum((self.x0[k][d] - pt[d]) ** 2
                                                         for d in range(dim))), comp)
            for name, pt, comp in self.disp_probes
        ]
        self.dx = float(dx)
        self.volume = self.dx * self.dx * (self.dx if dim == 3 else 1.0)  # as Rust's dx.powi(dim)
        self.gravity = sp.gravity_of(case, dim)
        self.mass_each = float(density) * self.volume if isinstance(density, (int, float)) else 0.0

        self.theta = 0.0
        self.omega = 0.0
        self.alpha = 0.0
        self.angle_min = 0.0
        self.angle_max = 0.0
        self.steps = 0
        self._loads = (0.0, (0.0, 0.0, 0.0))
        self._loads_of = None
        self.inertia = None
        self.natural_period = None
        if motion == "spring":
            h, u = self.hinge, self.axis
            rel = [tuple(x[d] - h[d] for d in range(3)) for x in self.x0]
            self.rel0 = rel
            if inertia is None:
                own = self.dx * self.dx / 6.0
                self.inertia = self.mass_each * sum(_dot(r, r) - _dot(r, u) ** 2 + own for r in rel)
            else:
                self.inertia = float(inertia)
            total_mass = self.mass_each * self.n
            self.com0 = tuple(sum(r[d] for r in rel) / self.n for d in range(3))
            self.weight = tuple(total_mass * g for g in self.gravity) if self.use_weight else (0.0,) * 3
            # a bound on the weight's stiffness: |r_com x W|
            k_weight = math.sqrt(_dot(self.com0, self.com0) * _dot(self.weight, self.weight))
            k_eff = self.k + k_weight
            stable = 1.0
            if k_eff > 0:
                self.natural_period = 2 * math.pi * math.sqrt(self.inertia / k_eff)
                stable = self.natural_period / 50.0
            if self.c > 0:
                stable = min(stable, 0.1 * self.inertia / self.c)
            self._stable = stable
        else:
            self._stable = 1.0

    # -- what run_solid asks for -------------------------------------------------------------------

    def describe(self):
        s = f", {self.n} interface particles, motion {self.motion}"
        if self.motion == "spring":
            s += (f", I = {self.inertia:.6g} kg m^2, k = {self.k:g} N m/rad, c = {self.c:g} N m s/rad, "
                  f"hinge {list(self.hinge[:self.dimension])}")
            if self.natural_period:
                s += f", natural period {self.natural_period:.4g} s"
        return s

    def interface_positions(self):
        return [x[:self.dimension] for x in self.x0]

    def volumes(self):
        return array("f", [self.volume] * self.n)

    def stable_dt(self):
        return self._stable

    def state(self, t):
        n = self.n
        out = array("f", bytes(4 * 9 * n))
        if self.motion == "fixed" or (self.theta == 0.0 and self.omega == 0.0 and self.alpha == 0.0):
            for i, x in enumerate(self.x0):
                out[9 * i], out[9 * i + 1], out[9 * i + 2] = x
            return out
        h, u = self.hinge, self.axis
        rot = _rotation(u, self.theta)
        w, a = self.omega, self.alpha
        for i, r0 in enumerate(self.rel0):
            r = _apply(rot, r0)
            ur = _cross(u, r)
            ru = _dot(r, u)
            j = 9 * i
            out[j], out[j + 1], out[j + 2] = h[0] + r[0], h[1] + r[1], h[2] + r[2]
            out[j + 3], out[j + 4], out[j + 5] = w * ur[0], w * ur[1], w * ur[2]
            # a = alpha u x r - omega^2 r_perp
            out[j + 6] = a * ur[0] - w * w * (r[0] - ru * u[0])
            out[j + 7] = a * ur[1] - w * w * (r[1] - ru * u[1])
            out[j + 8] = a * ur[2] - w * w * (r[2] - ru * u[2])
        return out

    def _fluid_loads(self, forces):
        """The fluid's moment about the hinge axis at the current positions, and its total force."""
        fx = sum(forces[0::3])
        fy = sum(forces[1::3])
        fz = sum(forces[2::3])
        moment = 0.0
        if self.motion == "spring":
            rot = _rotation(self.axis, self.theta)
            u = self.axis
            for i, r0 in enumerate(self.rel0):
                r = _apply(rot, r0) if self.theta != 0.0 else r0
                f = (forces[3 * i], forces[3 * i + 1], forces[3 * i + 2])
                moment += _dot(_cross(r, f), u)
        return moment, (fx, fy, fz)

    def _torque(self, m_fluid, theta, omega):
        tau = m_fluid - self.k * theta - self.c * omega
        if self.use_weight:
            r = _apply(_rotation(self.axis, theta), self.com0)
            tau += _dot(_cross(r, self.weight), self.axis)
        return tau

    def step(self, forces, dt, substeps):
        self._loads = self._fluid_loads(forces)
        self._loads_of = forces
        if self.motion == "fixed":
            return
        m_f = self._loads[0]
        n = max(int(substeps), math.ceil(dt / self._stable - 1e-9), 1)
        h = dt / n
        inv_i = 1.0 / self.inertia
        th, om = self.theta, self.omega
        acc = self._torque(m_f, th, om) * inv_i
        for _ in range(n):
            om_half = om + 0.5 * h * acc
            th += h * om_half
            acc = self._torque(m_f, th, om_half) * inv_i
            om = om_half + 0.5 * h * acc
        self.theta, self.omega = th, om
        self.alpha = self._torque(m_f, th, om) * inv_i
        self.angle_min = min(self.angle_min, th)
        self.angle_max = max(self.angle_max, th)
        self.steps += n
        if not all(math.isfinite(v) for v in (th, om, self.alpha)):
            raise FloatingPointError(f"the gate's rotation diverged (angle {th}, rate {om})")

    def probe_names(self):
        return ["gate_angle", "gate_omega", "gate_moment"] + \
            ["gate_force_x", "gate_force_y", "gate_force_z"][:self.dimension] + \
            [name for name, _, _ in self.disp_probes]

    def _position(self, k):
        """Particle k's current position (the rigid rotation of its reference one)."""
        if self.motion == "fixed" or self.theta == 0.0:
            return self.x0[k]
        r = _apply(_rotation(self.axis, self.theta), self.rel0[k])
        return tuple(self.hinge[d] + r[d] for d in range(3))

    def probes(self, t, forces):
        loads = self._loads if forces is self._loads_of else self._fluid_loads(forces)
        moment, f = loads
        disp = [self._position(k)[c] - self.x0[k][c] for _, k, c in self.disp_probes]
        return [self.theta, self.omega, moment] + list(f[:self.dimension]) + disp

    def save(self):
        return {"theta": self.theta, "omega": self.omega, "alpha": self.alpha,
                "angle_min": self.angle_min, "angle_max": self.angle_max, "steps": self.steps,
                "n": self.n, "motion": self.motion}

    def restore(self, s):
        if not isinstance(s, dict) or s.get("n") != self.n or s.get("motion") != self.motion:
            raise ValueError("the checkpoint is of another gate (particle count or motion differ)")
        self.theta = float(s["theta"])
        self.omega = float(s["omega"])
        self.alpha = float(s["alpha"])
        self.angle_min = float(s["angle_min"])
        self.angle_max = float(s["angle_max"])
        self.steps = int(s["steps"])

    def summary(self):
        g = {"motion": self.motion}
        if self.motion == "spring":
            g.update({"hinge": list(self.hinge[:self.dimension]), "stiffness": self.k,
                      "damping": self.c, "inertia": self.inertia,
                      "natural_period_s": self.natural_period, "angle": self.theta,
                      "omega": self.omega, "angle_min": self.angle_min, "angle_max": self.angle_max,
                      "substeps_total": self.steps})
            if self.dimension == 3:
                g["axis"] = list(self.axis)
        return {"gate": g}


def build(case, args):
    return RigidGate(case, args)


if __name__ == "__main__":
    sys.exit(sp.solid_main(build, WHO))
