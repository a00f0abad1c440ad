//! Kick-drift-kick leapfrog: `v += dt/2 a; x += dt v; (evaluate); v += dt/2 a`. With the continuity
//! density, density is advanced in the drift (see `continuity.rs`).

use rayon::prelude::*;
use sph_core::Real;

use super::CpuFluid;

impl<const D: usize> CpuFluid<D> {
    /// `v += dt a`.
    pub(crate) fn kick(&mut self, dt: Real) {
        let f = &mut self.fluid;
        f.vel
            .par_iter_mut()
            .zip(f.acc.par_iter())
            .with_min_len(4096)
            .for_each(|(v, a)| *v += a * dt);
    }

    /// `x += dt v`.
    pub(crate) fn drift(&mut self, dt: Real) {
        let f = &mut self.fluid;
        f.pos
            .par_iter_mut()
            .zip(f.vel.par_iter())
            .with_min_len(4096)
            .for_each(|(x, v)| *x += v * dt);
    }
}
