//! Accelerations (K-3..K-5):
//!
//! `dv_i/dt = -sum_j m (p_i + p_j)/(rho_i rho_j) gradW_ij`
//! `        + sum_j 4 m nu (r_ij . gradW_ij) / ((rho_i + rho_j)(r_ij^2 + eta^2)) v_ij`
//! `        - sum_j m Pi_ij gradW_ij + g`,
//! `Pi_ij = -alpha c0 mu_ij / rho_avg`, `mu_ij = h (v_ij . r_ij)/(r_ij^2 + eta^2)` when `v_ij . r_ij < 0`;
//!
//! With `pressure_gradient = "corrected"` the pressure term is
//! `-sum_j m (p_i B_j + p_j B_i)/(rho_i rho_j) gradW_ij` (walls: `(p_i + p_w) B_i`), see
//! [`crate::physics::correction`]; the viscous terms are unchanged. With `riemann =
//! "low-dissipation"` a fluid pair's artificial viscosity gives way to the Riemann solver's `D_ij` in
//! its pressure sum ([`crate::physics::riemann`]; along the plain `gradW_ij` with the corrected
//! gradient); wall and structure pairs keep the artificial viscosity.
//!
//! The pairs are those of the neighbour lists of [`super::density`] (true neighbours, with `W'(r)/r`).
//! Wall neighbours enter the same sums with their own pressure and density; the viscous term sees their
//! `vel_visc`, the artificial viscosity their real velocity.

use rayon::prelude::*;
use sph_core::{Real, Vect};

use super::density::CHUNK;
use super::CpuFluid;
use crate::physics::correction::Mat;
use crate::physics::params::FluidParams;
use crate::physics::riemann::dissipation;

/// Per-pair constants hoisted out of the loops.
#[derive(Clone, Copy)]
pub(crate) struct PairConsts {
    m: Real,
    nu4m: Real,
    eta2: Real,
    /// `2 m alpha c0 h`
    av2mh: Real,
    rho0: Real,
    c0: Real,
}

impl PairConsts {
    pub(crate) fn new<const D: usize>(prm: &FluidParams<D>) -> Self {
        Self {
            m: prm.mass,
            nu4m: 4.0 * prm.mass * prm.nu,
            eta2: prm.eta2,
            av2mh: 2.0 * prm.mass * prm.alpha * prm.c0 * prm.h(),
            rho0: prm.rho0,
            c0: prm.c0,
        }
    }
}

/// Adds to `a` the acceleration of fluid particle `i` due to wall particle `w` (pressure, artificial
/// viscosity, laminar viscosity with the wall's `vel_visc`); `r = x_i - x_w`, `gf = W'(|r|)/|r|`,
/// `sw` the wall particle's mass over the fluid's (1 but for structure particles of another volume:
/// every term is linear in the neighbour's mass), `bi` the fluid particle's correction matrix
/// (`None`: the standard gradient); the artificial viscosity acts here with the Riemann solver too
/// (it has no wall term, see [`crate::physics::riemann`]). The wall feels `-m_i` times it (the
/// fluid-on-structure force of docs/physics.md, so momentum is conserved).
#[inline(always)]
pub(crate) fn wall_pair<const D: usize>(
    a: &mut Vect<D>,
    c: &PairConsts,
    r: Vect<D>,
    gf: Real,
    (vi, rhoi, pi, inv_rhoi): (Vect<D>, Real, Real, Real),
    (vw, vw_visc, rhow, pw, sw): (Vect<D>, Vect<D>, Real, Real, Real),
    bi: Option<&Mat<D>>,
) {
    let r2 = r.norm_squared();
    let grad = r * gf;
    let vr = (vi - vw).dot(&r);
    let inv_sum = 1.0 / (rhoi + rhow);
    let inv_r2e = 1.0 / (r2 + c.eta2);
    let pres = -c.m * (pi + pw) * inv_rhoi / rhow;
    let visc = c.av2mh * vr.min(0.0) * inv_r2e * inv_sum;
    match bi {
        None => *a += grad * ((pres + visc) * sw),
        Some(b) => {
            *a += (b * grad) * (pres * sw);
            *a += grad * (visc * sw);
        }
    }
    *a += (vi - vw_visc) * (c.nu4m * gf * r2 * inv_sum * inv_r2e * sw);
}

impl<const D: usize> CpuFluid<D> {
    pub(crate) fn compute_forces(&mut self) {
        let riemann = self.params.riemann == crate::case::Riemann::LowDissipation;
        match (self.corrected(), riemann) {
            (false, false) => self.forces_with::<false, false>(),
            (true, false) => self.forces_with::<true, false>(),
            (false, true) => self.forces_with::<false, true>(),
            (true, true) => self.forces_with::<true, true>(),
        }
    }

    /// The force pass; `CORR`: the corrected pressure gradient (`self.corr` filled); `RIEM`: the
    /// low-dissipation Riemann solver's term.
    fn forces_with<const CORR: bool, const RIEM: bool>(&mut self) {
        let prm = &self.params;
        let c = PairConsts::new(prm);
        let g = prm.gravity;
        let f = &mut self.fluid;
        let (pos, vel, rho, p) = (&f.pos, &f.vel, &f.rho, &f.p);
        let inv_rho = &self.inv_rho;
        let corr = &self.corr;
        let w = &self.walls;
        f.acc
            .par_chunks_mut(CHUNK)
            .zip(f.neighbours.par_chunks_mut(CHUNK))
            .zip(self.lists.par_iter())
            .enumerate()
            .for_each(|(ci, ((acc_c, nbrs_c), list))| {
                // compiled for x86-64-v3 too, chosen at run time; the same bits (`sph_core::isa`)
                sph_core::isa::fast(
                    #[inline(always)]
                    || {
                        for kk in 0..acc_c.len() {
                            let i = ci * CHUNK + kk;
                            let xi = pos[i];
                            let vi = vel[i];
                            let rhoi = rho[i];
                            let pi = p[i];
                            let inv_rhoi = inv_rho[i];
                            let bi = if CORR { Some(&corr[i]) } else { None };
                            let mut a = Vect::<D>::zeros();
                            let (fluid, walls) = list.ranges(kk);
                            for (&j, &gf) in
                                list.j[fluid.clone()].iter().zip(&list.gf[fluid.clone()])
                            {
                                let j = j as usize;
                                let r = xi - pos[j];
                                let r2 = r.norm_squared();
                                let grad = r * gf;
                                let rhoj = rho[j];
                                let inv_rhoj = inv_rho[j];
                                let vij = vi - vel[j];
                                let vr = vij.dot(&r);
                                let inv_sum = 1.0 / (rhoi + rhoj);
                                let inv_r2e = 1.0 / (r2 + c.eta2);
                                // pressure, then -m Pi_ij with Pi_ij = -alpha c0 mu_ij / rho_avg,
                                // rho_avg = (rho_i + rho_j)/2,
                                // mu_ij = h min(v_ij . r_ij, 0)/(r^2 + eta^2)
                                let visc = if RIEM {
                                    // the Riemann solver's D_ij (along the plain gradient) in
                                    // place of the artificial viscosity
                                    -c.m * dissipation(c.rho0, c.c0, vr, r2) * inv_rhoi * inv_rhoj
                                } else {
                                    c.av2mh * vr.min(0.0) * inv_r2e * inv_sum
                                };
                                if CORR {
                                    // p_i B_j + p_j B_i
                                    let bg = corr[j] * grad * pi + corr[i] * grad * p[j];
                                    a += bg * (-c.m * inv_rhoi * inv_rhoj);
                                    a += grad * visc;
                                } else {
                                    let scal = -c.m * (pi + p[j]) * inv_rhoi * inv_rhoj + visc;
                                    a += grad * scal;
                                }
                                a += vij * (c.nu4m * gf * r2 * inv_sum * inv_r2e);
                            }
                            for (&j, &gf) in list.j[walls.clone()].iter().zip(&list.gf[walls]) {
                                let j = j as usize;
                                wall_pair(
                                    &mut a,
                                    &c,
                                    xi - w.pos[j],
                                    gf,
                                    (vi, rhoi, pi, inv_rhoi),
                                    (w.vel[j], w.vel_visc[j], w.rho[j], w.p[j], w.scale(j)),
                                    bi,
                                );
                            }
                            acc_c[kk] = a + g;
                            nbrs_c[kk] = fluid.len() as u32;
                        }
                    },
                )
            });
    }
}
