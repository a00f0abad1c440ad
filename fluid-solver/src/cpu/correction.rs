//! The kernel-gradient correction matrices `B_i` (`pressure_gradient = "corrected"`; the formulas in
//! [`crate::physics::correction`]), from the neighbour lists of the evaluation, after the walls'
//! densities are known (their volumes `m s_w / rho_w` enter `M_i`).

use rayon::prelude::*;

use super::density::CHUNK;
use super::CpuFluid;
use crate::physics::correction::{add_moment, correction, Mat};

impl<const D: usize> CpuFluid<D> {
    /// `corr[i] = B_i` for every fluid particle.
    pub(crate) fn compute_correction(&mut self) {
        let m = self.params.mass;
        let f = &self.fluid;
        let (pos, inv_rho) = (&f.pos, &self.inv_rho);
        let w = &self.walls;
        self.corr.resize(f.len(), Mat::<D>::identity());
        self.corr
            .par_chunks_mut(CHUNK)
            .zip(self.lists.par_iter())
            .enumerate()
            .for_each(|(ci, (out, list))| {
                for (kk, b) in out.iter_mut().enumerate() {
                    let i = ci * CHUNK + kk;
                    let xi = pos[i];
                    let (fluid, walls) = list.ranges(kk);
                    let mut mm = Mat::<D>::zeros();
                    for (&j, &gf) in list.j[fluid.clone()].iter().zip(&list.gf[fluid]) {
                        let j = j as usize;
                        add_moment(&mut mm, &(xi - pos[j]), m * inv_rho[j], gf);
                    }
                    for (&j, &gf) in list.j[walls.clone()].iter().zip(&list.gf[walls]) {
                        let j = j as usize;
                        add_moment(&mut mm, &(xi - w.pos[j]), m * w.scale(j) / w.rho[j], gf);
                    }
                    *b = correction(&mm);
                }
            });
    }
}
