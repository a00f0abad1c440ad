//! Particle shifting (`numerics.shifting = "delta-plus"`), the delta-plus SPH law of Sun, Colagrossi,
//! Marrone & Zhang 2017 (Comput. Methods Appl. Mech. Engrg. 315:25-49), applied in the drift:
//!
//! `x_i += v_i dt + dr_i`, `dr_i = -A h u_max dt sum_j [1 + R (W_ij / W(dx))^n] gradW_ij V_j`,
//!
//! over fluid and wall neighbours (`V_j = m_j / rho_j`; a wall's `m_w / rho_i`, below), `R = 0.2`, `n = 4`, `u_max` the flow's largest
//! speed after the step's first half kick. Sun et al. write the step's shift as `CFL Ma (2h)^2 sum(...)` with their
//! step `dt = CFL h / c0` and `Ma = u_max / c0`, that is `4 h u_max dt`: `A = 4`
//! (`numerics.shifting_coefficient`) keeps their shift per unit time whatever our step.
//!
//! The free surface (Marrone et al. 2010's indicator `lambda`, the smallest eigenvalue of the moment
//! matrix `M_i` of `physics::correction`, here with the walls as ghosts, as in the sum above): a particle with `lambda < 0.4` (at the surface) is not
//! shifted, one with `0.4 <= lambda < 0.75` (within about a support of it) is shifted along the surface
//! only, `dr - n (n . dr)` with `n` the direction of `sum_j gradW_ij V_j`; inside the fluid the whole
//! `dr`. The shift moves a particle without changing its velocity or density (the continuity density
//! is not corrected for it). The two tests use `physics::correction::min_eigenvalue_below`
//! (Sylvester's criterion), which the GPU's `shifting.wgsl` computes alike.

use rayon::prelude::*;
use sph_core::{Real, Vect};

use super::density::CHUNK;
use super::CpuFluid;
use crate::physics::correction::{add_moment, min_eigenvalue_below, Mat};

/// Sun et al.'s `R`.
const R: Real = 0.2;
/// `lambda` below which a particle is at the free surface (not shifted).
pub const SURFACE: Real = 0.4;
/// `lambda` below which a particle is near the free surface (shifted along it).
pub const NEAR_SURFACE: Real = 0.75;

impl<const D: usize> CpuFluid<D> {
    /// `shift[i] = dr_i` for a drift of `dt` at the flow's largest speed `u_max`, from the neighbour
    /// lists, densities and wall densities of the last evaluation.
    pub(crate) fn compute_shift(&mut self, dt: Real, u_max: Real) {
        let prm = &self.params;
        let k = prm.kernel;
        let m = prm.mass;
        let w_dx = k.w(prm.dx);
        let scale = -prm.shifting_coefficient * prm.h() * u_max * dt;
        let f = &self.fluid;
        let (pos, inv_rho) = (&f.pos, &self.inv_rho);
        let w = &self.walls;
        self.shift.resize(f.len(), Vect::<D>::zeros());
        self.shift
            .par_chunks_mut(CHUNK)
            .zip(self.lists.par_iter())
            .enumerate()
            .for_each(|(ci, (out, list))| {
                for (kk, dr) in out.iter_mut().enumerate() {
                    let i = ci * CHUNK + kk;
                    let xi = pos[i];
                    let (fluid, walls) = list.ranges(kk);
                    let mut mm = Mat::<D>::zeros();
                    let mut s = Vect::<D>::zeros();
                    let mut g = Vect::<D>::zeros();
                    let mut add = |r: Vect<D>, gf: Real, v: Real| {
                        let grad = r * gf;
                        let q = k.w(r.norm()) / w_dx;
                        let q2 = q * q;
                        add_moment(&mut mm, &r, v, gf);
                        g += grad * v;
                        s += grad * (v * (1.0 + R * q2 * q2));
                    };
                    for (&j, &gf) in list.j[fluid.clone()].iter().zip(&list.gf[fluid]) {
                        let j = j as usize;
                        add(xi - pos[j], gf, m * inv_rho[j]);
                    }
                    // a wall neighbour counts as a ghost of the fluid particle (its volume at the
                    // fluid particle's density, as Sun et al.'s mirrored ghosts): the walls' own
                    // densities (the EOS walls' summation at rest density) would read the
                    // compressed fluid beside them as a concentration gradient
                    for (&j, &gf) in list.j[walls.clone()].iter().zip(&list.gf[walls]) {
                        let j = j as usize;
                        add(xi - w.pos[j], gf, m * w.scale(j) * inv_rho[i]);
                    }
                    let mut d = s * scale;
                    // (a NaN matrix: no shift)
                    if min_eigenvalue_below(&mm, SURFACE) {
                        d = Vect::<D>::zeros();
                    } else if min_eigenvalue_below(&mm, NEAR_SURFACE) {
                        let gn = g.norm();
                        if gn > 0.0 {
                            let n = g / gn;
                            d -= n * n.dot(&d);
                        }
                    }
                    *dr = d;
                }
            });
    }

    /// `x += dt v + shift`.
    pub(crate) fn drift_shifted(&mut self, dt: Real) {
        let f = &mut self.fluid;
        f.pos
            .par_iter_mut()
            .zip(f.vel.par_iter())
            .zip(self.shift.par_iter())
            .with_min_len(4096)
            .for_each(|((x, v), d)| *x += v * dt + d);
    }
}
