//! Kick-drift-kick leapfrog: `v += dt/2 a; x += dt v; (evaluate); v += dt/2 a`. With the continuity
//! density the density is kicked alongside the velocity.

use rayon::prelude::*;
use sph_core::Real;

use super::CpuFluid;
use crate::case::{DensityMethod, WallPressure};

impl<const D: usize> CpuFluid<D> {
    /// `v += dt a` (and `rho += dt drho` with the continuity density).
    pub(crate) fn kick(&mut self, dt: Real) {
        let f = &mut self.fluid;
        f.vel
            .par_iter_mut()
            .zip(f.acc.par_iter())
            .with_min_len(4096)
            .for_each(|(v, a)| *v += a * dt);
        if self.params.density == DensityMethod::Continuity {
            f.rho
                .par_iter_mut()
                .zip(f.drho.par_iter())
                .with_min_len(4096)
                .for_each(|(r, d)| *r += d * dt);
            if self.params.wall_pressure == WallPressure::Eos {
                let rho0 = self.params.rho0;
                let w = &mut self.walls;
                w.rho
                    .par_iter_mut()
                    .zip(w.drho.par_iter())
                    .with_min_len(4096)
                    .for_each(|(r, d)| *r = (*r + d * dt).max(rho0));
            }
        }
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
