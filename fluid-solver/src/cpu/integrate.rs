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

    /// `v += dt_kick a; x += dt v`, one pass (the step's first kick and its drift: the same arithmetic
    /// as [`Self::kick`] then [`Self::drift`], one fork-join and one pass over memory fewer).
    pub(crate) fn kick_drift(&mut self, dt_kick: Real, dt: Real) {
        let f = &mut self.fluid;
        f.vel
            .par_iter_mut()
            .zip(f.pos.par_iter_mut())
            .zip(f.acc.par_iter())
            .with_min_len(4096)
            .for_each(|((v, x), a)| {
                *v += a * dt_kick;
                *x += *v * dt;
            });
    }

    /// `v += dt a`, returning the largest `|v|^2` and `|a|^2` after it (the step's last kick and its
    /// statistics in one pass; NaN propagates).
    pub(crate) fn kick_stats(&mut self, dt: Real) -> (Real, Real) {
        let f = &mut self.fluid;
        f.vel
            .par_iter_mut()
            .zip(f.acc.par_iter())
            .with_min_len(4096)
            .map(|(v, a)| {
                *v += a * dt;
                (v.norm_squared(), a.norm_squared())
            })
            .reduce(|| (0.0, 0.0), super::max_pair)
    }
}
