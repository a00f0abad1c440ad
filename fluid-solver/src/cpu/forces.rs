//! Accelerations (K-3..K-5) and, with the continuity density, density rates with delta-SPH:
//!
//! `dv_i/dt = -sum_j m (p_i + p_j)/(rho_i rho_j) gradW_ij`
//! `        + sum_j 4 m nu (r_ij . gradW_ij) / ((rho_i + rho_j)(r_ij^2 + eta^2)) v_ij`
//! `        - sum_j m Pi_ij gradW_ij + g`,
//! `Pi_ij = -alpha c0 mu_ij / rho_avg`, `mu_ij = h (v_ij . r_ij)/(r_ij^2 + eta^2)` when `v_ij . r_ij < 0`;
//! `drho_i/dt = sum_j m v_ij . gradW_ij + delta h c0 sum_j 2 (rho_j - rho_i) (r_ji . gradW_ij)/r_ij^2 m/rho_j`
//! (the delta term between fluid particles only).
//!
//! The pairs are those of the neighbour lists of [`super::density`] (true neighbours, with `W'(r)/r`).
//! Wall neighbours enter the same sums with their own pressure and density; the viscous term sees their
//! `vel_visc`, the artificial viscosity and continuity their real velocity.

use rayon::prelude::*;
use sph_core::{Real, Vect};

use super::density::CHUNK;
use super::CpuFluid;
use crate::case::DensityMethod;

/// Per-pair constants hoisted out of the loops.
#[derive(Clone, Copy)]
struct PairConsts {
    m: Real,
    nu4m: Real,
    eta2: Real,
    /// `2 m alpha c0 h`
    av2mh: Real,
    delta_term: Real,
}

impl<const D: usize> CpuFluid<D> {
    pub(crate) fn compute_forces(&mut self) {
        let prm = &self.params;
        let c = PairConsts {
            m: prm.mass,
            nu4m: 4.0 * prm.mass * prm.nu,
            eta2: prm.eta2,
            av2mh: 2.0 * prm.mass * prm.alpha * prm.c0 * prm.h(),
            delta_term: 2.0 * prm.delta * prm.h() * prm.c0 * prm.mass,
        };
        let continuity = prm.density == DensityMethod::Continuity;
        let g = prm.gravity;
        let f = &mut self.fluid;
        let (pos, vel, rho, p) = (&f.pos, &f.vel, &f.rho, &f.p);
        let inv_rho = &self.inv_rho;
        let w = &self.walls;
        f.acc
            .par_chunks_mut(CHUNK)
            .zip(f.drho.par_chunks_mut(CHUNK))
            .zip(f.neighbours.par_chunks_mut(CHUNK))
            .zip(self.lists.par_iter())
            .enumerate()
            .for_each(|(ci, (((acc_c, drho_c), nbrs_c), list))| {
                for kk in 0..acc_c.len() {
                    let i = ci * CHUNK + kk;
                    let xi = pos[i];
                    let vi = vel[i];
                    let rhoi = rho[i];
                    let pi = p[i];
                    let inv_rhoi = inv_rho[i];
                    let mut a = Vect::<D>::zeros();
                    let mut dr: Real = 0.0;
                    let (f0, f1, w1) = (
                        list.offs[2 * kk] as usize,
                        list.offs[2 * kk + 1] as usize,
                        list.offs[2 * kk + 2] as usize,
                    );
                    for (&j, &gf) in list.j[f0..f1].iter().zip(&list.gf[f0..f1]) {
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
                        // rho_avg = (rho_i + rho_j)/2, mu_ij = h min(v_ij . r_ij, 0)/(r^2 + eta^2)
                        let scal = -c.m * (pi + p[j]) * inv_rhoi * inv_rhoj
                            + c.av2mh * vr.min(0.0) * inv_r2e * inv_sum;
                        a += grad * scal;
                        a += vij * (c.nu4m * gf * r2 * inv_sum * inv_r2e);
                        if continuity {
                            dr += c.m * vij.dot(&grad)
                                + c.delta_term * (rhoj - rhoi) * (-gf) * inv_rhoj;
                        }
                    }
                    for (&j, &gf) in list.j[f1..w1].iter().zip(&list.gf[f1..w1]) {
                        let j = j as usize;
                        let r = xi - w.pos[j];
                        let r2 = r.norm_squared();
                        let grad = r * gf;
                        let rhoj = w.rho[j];
                        let vij = vi - w.vel[j];
                        let vr = vij.dot(&r);
                        let inv_sum = 1.0 / (rhoi + rhoj);
                        let inv_r2e = 1.0 / (r2 + c.eta2);
                        let scal = -c.m * (pi + w.p[j]) * inv_rhoi / rhoj
                            + c.av2mh * vr.min(0.0) * inv_r2e * inv_sum;
                        a += grad * scal;
                        let vij_visc = vi - w.vel_visc[j];
                        a += vij_visc * (c.nu4m * gf * r2 * inv_sum * inv_r2e);
                        if continuity {
                            dr += c.m * vij.dot(&grad);
                        }
                    }
                    acc_c[kk] = a + g;
                    drho_c[kk] = dr;
                    nbrs_c[kk] = (f1 - f0) as u32;
                }
            });
    }
}
