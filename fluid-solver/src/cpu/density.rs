//! Summation density (K-2): `rho_i = sum_j m_j W_ij` over fluid and wall neighbours, self included;
//! with `summation-corrected`, `rho_i = max(rho_i, rho0)` (free-surface particles, whose kernel is
//! truncated, are not left in tension; SPHinXsys's free-surface re-initialisation).

use rayon::prelude::*;

use super::CpuFluid;
use crate::case::DensityMethod;

impl<const D: usize> CpuFluid<D> {
    pub(crate) fn summation_density(&mut self) {
        let k = self.params.kernel;
        let m = self.params.mass;
        let rho0 = self.params.rho0;
        let corrected = self.params.density == DensityMethod::SummationCorrected;
        let (pos, wpos) = (&self.fluid.pos, &self.walls.pos);
        let (fg, wg) = (&self.fluid_grid, &self.wall_grid);
        self.fluid
            .rho
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, rho)| {
                let xi = pos[i];
                let mut sum = 0.0;
                // Branch-free over candidates: W is zero outside the support.
                fg.for_each_candidate(&xi, |j| {
                    sum += k.w((xi - pos[j]).norm());
                });
                wg.for_each_candidate(&xi, |j| {
                    sum += k.w((xi - wpos[j]).norm());
                });
                let r = m * sum;
                *rho = if corrected { r.max(rho0) } else { r };
            });
    }

    /// The wall-wall part of each wall particle's summation density (walls are fixed: computed once).
    pub(crate) fn init_wall_sums(&mut self) {
        let k = self.params.kernel;
        let s2 = k.support() * k.support();
        let wpos = &self.walls.pos;
        let wg = &self.wall_grid;
        self.walls
            .wall_sum
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, out)| {
                let xi = wpos[i];
                let mut sum = 0.0;
                wg.for_each_candidate(&xi, |j| {
                    let r2 = (xi - wpos[j]).norm_squared();
                    if r2 < s2 {
                        sum += k.w(r2.sqrt());
                    }
                });
                *out = sum;
            });
    }
}
