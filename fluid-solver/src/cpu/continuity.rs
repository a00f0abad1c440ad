//! The continuity density (`density = "continuity"`):
//!
//! `drho_i/dt = sum_j m v_ij . gradW_ij + delta h c0 sum_j 2 (rho_j - rho_i) (r_ji . gradW_ij)/r_ij^2 m/rho_j`
//!
//! (the delta-SPH term of Molteni & Colagrossi 2009 between fluid particles only), and for EOS walls the
//! DBC rate `drho_w/dt = sum_f m (v_w - v_f) . gradW_wf`.
//!
//! Density is advanced like a position, in the drift of kick-drift-kick, from the half-step velocities:
//! `rho_{n+1} = rho_n + dt drho(x_n, v_{n+1/2})`, so the pressure of the force evaluation at `n+1` is that
//! of `rho_{n+1}`. (Kicking density alongside velocity lags the pressure half a step behind the
//! positions, which feeds energy into the particle-scale acoustic modes: a free block with random
//! velocities blew up; see `stability_tests`.)

use rayon::prelude::*;
use sph_core::Real;

use super::density::CHUNK;
use super::CpuFluid;
use crate::case::{StructurePressure, WallPressure};

impl<const D: usize> CpuFluid<D> {
    /// `rho += dt drho/dt` for fluid and EOS walls, from the current velocities and the neighbour lists
    /// of the last evaluation (whose positions have not moved yet).
    pub(crate) fn advance_density(&mut self, dt: Real) {
        let prm = &self.params;
        let m = prm.mass;
        let delta_term = 2.0 * prm.delta * prm.h() * prm.c0 * m;
        let rho0 = prm.rho0;
        let k = prm.kernel;
        let s2 = k.support() * k.support();
        let f = &mut self.fluid;
        let (pos, vel, rho) = (&f.pos, &f.vel, &f.rho);
        let inv_rho = &self.inv_rho;
        let w = &self.walls;
        f.drho
            .par_chunks_mut(CHUNK)
            .zip(self.lists.par_iter())
            .enumerate()
            .for_each(|(ci, (drho_c, list))| {
                for (kk, out) in drho_c.iter_mut().enumerate() {
                    let i = ci * CHUNK + kk;
                    let (xi, vi, rhoi) = (pos[i], vel[i], rho[i]);
                    let (fluid, walls) = list.ranges(kk);
                    let mut dr: Real = 0.0;
                    for (&j, &gf) in list.j[fluid.clone()].iter().zip(&list.gf[fluid]) {
                        let j = j as usize;
                        let grad = (xi - pos[j]) * gf;
                        dr += m * (vi - vel[j]).dot(&grad)
                            + delta_term * (rho[j] - rhoi) * (-gf) * inv_rho[j];
                    }
                    for (&j, &gf) in list.j[walls.clone()].iter().zip(&list.gf[walls]) {
                        let j = j as usize;
                        dr += m * w.scale(j) * (vi - w.vel[j]).dot(&((xi - w.pos[j]) * gf));
                    }
                    *out = dr;
                }
            });
        f.rho
            .par_iter_mut()
            .zip(f.drho.par_iter())
            .with_min_len(4096)
            .for_each(|(r, d)| *r += d * dt);

        // EOS walls integrate their density: the fixed walls with `wall_pressure = "eos"`, the
        // structure with `structure_pressure = "paper"`
        let eos_fixed = prm.wall_pressure == WallPressure::Eos;
        let eos_structure = prm.structure_pressure == StructurePressure::Paper;
        let start = self.structure_start;
        if eos_fixed || eos_structure {
            let fg = &self.fluid_grid;
            let (fpos, fvel) = (&self.fluid.pos, &self.fluid.vel);
            let wl = &mut self.walls;
            let (wpos, wvel) = (&wl.pos, &wl.vel);
            wl.drho
                .par_iter_mut()
                .zip(wl.rho.par_iter_mut())
                .enumerate()
                .with_min_len(256)
                .for_each(|(i, (drho, rho))| {
                    if !(if i < start { eos_fixed } else { eos_structure }) {
                        return;
                    }
                    let (xw, vw) = (wpos[i], wvel[i]);
                    let mut dr: Real = 0.0;
                    fg.for_each_candidate(&xw, |j| {
                        let r = xw - fpos[j];
                        let r2 = r.norm_squared();
                        if r2 < s2 {
                            dr += m * (vw - fvel[j]).dot(&(r * k.grad_factor(r2.sqrt())));
                        }
                    });
                    *drho = dr;
                    *rho = (*rho + dr * dt).max(rho0);
                });
        }
    }
}
