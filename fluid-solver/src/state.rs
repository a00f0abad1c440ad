//! Particle state, structure of arrays, `f32` (the layout both backends share).

use sph_core::grid::permute;
use sph_core::{Real, Vect};

/// Fluid particles. Their storage order changes when the backend reorders them by cell; `id` is each
/// particle's stable identity (its index at creation).
#[derive(Clone, Debug, Default)]
pub struct FluidState<const D: usize> {
    /// Positions, m.
    pub pos: Vec<Vect<D>>,
    /// Velocities, m/s.
    pub vel: Vec<Vect<D>>,
    /// Accelerations, m/s^2.
    pub acc: Vec<Vect<D>>,
    /// Densities, kg/m^3.
    pub rho: Vec<Real>,
    /// Density rates (continuity only), kg/m^3/s.
    pub drho: Vec<Real>,
    /// Pressures, Pa.
    pub p: Vec<Real>,
    /// Stable ids.
    pub id: Vec<u32>,
    /// Fluid neighbours within the support (self excluded), from the last force evaluation.
    pub neighbours: Vec<u32>,
}

impl<const D: usize> FluidState<D> {
    /// Particles at rest at `pos`, density `rho0`.
    pub fn at_rest(pos: Vec<Vect<D>>, rho0: Real) -> Self {
        let n = pos.len();
        Self {
            pos,
            vel: vec![Vect::<D>::zeros(); n],
            acc: vec![Vect::<D>::zeros(); n],
            rho: vec![rho0; n],
            drho: vec![0.0; n],
            p: vec![0.0; n],
            id: (0..n as u32).collect(),
            neighbours: vec![0; n],
        }
    }

    /// Reorders every array so that `new[k] = old[order[k]]` (see `sph_core::grid::permute`).
    pub fn permute(&mut self, order: &[u32]) {
        permute(&mut self.pos, order);
        permute(&mut self.vel, order);
        permute(&mut self.acc, order);
        permute(&mut self.rho, order);
        permute(&mut self.drho, order);
        permute(&mut self.p, order);
        permute(&mut self.id, order);
        permute(&mut self.neighbours, order);
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// Wall (dummy) particles: fixed boundary particles with a density and pressure of their own.
#[derive(Clone, Debug, Default)]
pub struct WallState<const D: usize> {
    /// Positions, m.
    pub pos: Vec<Vect<D>>,
    /// Velocities, m/s (zero for fixed walls).
    pub vel: Vec<Vect<D>>,
    /// Accelerations, m/s^2 (zero for fixed walls; `a_w` of the Adami pressure).
    pub acc: Vec<Vect<D>>,
    /// Densities, kg/m^3.
    pub rho: Vec<Real>,
    /// Density rates (continuity walls), kg/m^3/s.
    pub drho: Vec<Real>,
    /// Pressures, Pa.
    pub p: Vec<Real>,
    /// `sum_k W(x_w - x_k)` over wall particles `k` (self included): the constant wall part of a wall
    /// particle's summation density.
    pub wall_sum: Vec<Real>,
    /// The velocity the viscous terms see (`v_w`, or `2 v_w - v~_w` for no-slip).
    pub vel_visc: Vec<Vect<D>>,
    /// Each wall particle's mass over the fluid's particle mass: `None` when every wall particle
    /// carries the fluid's mass (fixed walls; structure particles at the fluid's spacing). A structure
    /// particle of volume `V_s` has `V_s / dx^d` (the fluid's lattice-sum mass scaled to its volume).
    /// Not part of a checkpoint: the solid resends the volumes at every handshake.
    pub mass_scale: Option<Vec<Real>>,
}

impl<const D: usize> WallState<D> {
    /// Fixed walls at `pos`, density `rho0`.
    pub fn fixed(pos: Vec<Vect<D>>, rho0: Real) -> Self {
        let n = pos.len();
        Self {
            pos,
            vel: vec![Vect::<D>::zeros(); n],
            acc: vec![Vect::<D>::zeros(); n],
            rho: vec![rho0; n],
            drho: vec![0.0; n],
            p: vec![0.0; n],
            wall_sum: vec![0.0; n],
            vel_visc: vec![Vect::<D>::zeros(); n],
            mass_scale: None,
        }
    }

    /// Wall particle `j`'s mass over the fluid's particle mass (see `mass_scale`).
    #[inline(always)]
    pub fn scale(&self, j: usize) -> Real {
        match &self.mass_scale {
            Some(s) => s[j],
            None => 1.0,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// Positions, velocities and accelerations of the structure particles of a coupled run, in interface
/// order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StructureMotion<const D: usize> {
    /// Positions, m.
    pub pos: Vec<Vect<D>>,
    /// Velocities, m/s.
    pub vel: Vec<Vect<D>>,
    /// Accelerations, m/s^2 (the `a_w` of the Adami wall pressure).
    pub acc: Vec<Vect<D>>,
}

impl<const D: usize> StructureMotion<D> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The motion `tau` after this state at constant acceleration: `x + v tau + a tau^2 / 2`,
    /// `v + a tau`, `a` (the structure's motion over a coupling window).
    pub fn predict(&self, tau: Real, out: &mut StructureMotion<D>) {
        out.pos.clear();
        out.vel.clear();
        out.acc.clear();
        for k in 0..self.len() {
            let (x, v, a) = (self.pos[k], self.vel[k], self.acc[k]);
            out.pos.push(x + v * tau + a * (0.5 * tau * tau));
            out.vel.push(v + a * tau);
            out.acc.push(a);
        }
    }
}
