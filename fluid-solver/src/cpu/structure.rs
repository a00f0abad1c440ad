//! Structure particles: wall particles that move, their motion given by the solid in a coupled run
//! (physics.md, "Fluid-structure coupling"). They sit at the end of the wall arrays, after the fixed
//! walls, in the interface's stable order, and are walls in every sense: summation (or continuity)
//! density, EOS or Adami pressure (with their own acceleration `a_w`), no-slip velocity. Because they
//! move, the wall cell list and the wall-wall density sums are rebuilt whenever they are set.
//!
//! Mass and density: on the fluid side a structure particle is a wall particle of the fluid's
//! reference density, whatever the solid's own density, with the mass of its own volume `V_s` (sent by
//! the solid at the handshake): `m_s = m V_s / dx^d`, `m` the fluid's lattice-sum particle mass
//! (docs/physics.md: `m_s = rho0_f V_s`), so `m_s = m` where the solid has the fluid's spacing and the
//! two sides need not share one. Every structure term (density sums, momentum, viscosity, the force
//! returned) is linear in `m_s`; the Adami pressure takes no mass.
//!
//! The force on each is the fluid's pressure and viscous force `f_s = -sum_f m (a_f from s)`: exactly
//! the opposite of what the wall terms of the momentum equation give the fluid, so momentum is conserved
//! across the interface.

use rayon::prelude::*;
use sph_core::grid::permute;
use sph_core::lattice::Aabb;
use sph_core::{Real, Vect};

use super::{wall_pair, CpuFluid, PairConsts};
use crate::backend::{CoupledFluid, MovingWalls, StepStats};
use crate::case::{DensityMethod, StructurePressure, WallPressure};
use crate::physics::params::FluidParams;
use crate::state::{FluidState, StructureMotion, WallState};

/// The structure's cell list: over `fluid.structure_region`, or the domain.
pub(crate) fn structure_grid<const D: usize>(
    p: &FluidParams<D>,
    domain: &Aabb<D>,
) -> sph_core::grid::CellGrid<D> {
    let b = p.structure_region.unwrap_or(*domain);
    sph_core::grid::CellGrid::with_reach(b.min, b.max, p.kernel.support(), super::GRID_REACH)
}

/// With a `fluid.structure_region`, the fixed walls within two kernel supports of it: the only fixed
/// walls whose wall sums the structure changes, since the participant keeps the structure inside the
/// region at every window's start and within a support of it at every window's end; without one, of
/// the moving walls' swept box (`moving_reach`, standalone runs). `None` (all) without either. (A
/// fixed wall beyond the structure's reach gets `+ 0.0` from it: the set changes no bit.)
pub(crate) fn near_fixed_walls<const D: usize>(
    p: &FluidParams<D>,
    fixed: &[Vect<D>],
) -> Option<Vec<u32>> {
    let r = p
        .structure_region
        .or(p.moving_reach)?
        .grown(2.0 * p.kernel.support());
    Some(
        (0..fixed.len() as u32)
            .filter(|&i| r.contains(&fixed[i as usize], 0.0))
            .collect(),
    )
}

/// Whether any wall particle's pressure comes from a summation density (EOS fixed walls or `paper`
/// structure, summation methods), so the wall-wall sums must follow the moving structure.
pub(crate) fn needs_wall_sums<const D: usize>(p: &FluidParams<D>) -> bool {
    p.density != DensityMethod::Continuity
        && (p.wall_pressure == WallPressure::Eos
            || p.structure_pressure == StructurePressure::Paper)
}

/// The walls' mass scales: 1 for the `start` fixed walls, `scale` for the `n` structure particles
/// after them; `None` (all 1) when `scale` is empty or all ones.
pub(crate) fn structure_scale(start: usize, n: usize, scale: &[Real]) -> Option<Vec<Real>> {
    if scale.iter().all(|&s| s == 1.0) {
        return None;
    }
    assert_eq!(scale.len(), n, "one mass scale per structure particle");
    let mut all = vec![1.0; start];
    all.extend_from_slice(scale);
    Some(all)
}

impl<const D: usize> CpuFluid<D> {
    /// A solver for fluid particles at rest at `fluid`, fixed walls at `walls` and moving structure
    /// particles with the initial `motion`; evaluated at t = 0.
    ///
    /// `mass_scale` holds each structure particle's `V_s / dx^d` (empty: all 1, the fluid's spacing).
    pub fn with_structure(
        params: FluidParams<D>,
        fluid: Vec<Vect<D>>,
        walls: Vec<Vect<D>>,
        motion: &StructureMotion<D>,
        mass_scale: &[Real],
        domain: Aabb<D>,
    ) -> Self {
        let mut grid = sph_core::grid::CellGrid::with_reach(
            domain.min,
            domain.max,
            params.kernel.support(),
            super::GRID_REACH,
        );
        grid.build(&walls);
        let mut walls = walls;
        permute(&mut walls, grid.sorted());
        let start = walls.len();
        walls.extend_from_slice(&motion.pos);
        let rho0 = params.rho0;
        let mut ws = WallState::fixed(walls, rho0);
        ws.mass_scale = structure_scale(start, motion.len(), mass_scale);
        ws.vel[start..].copy_from_slice(&motion.vel);
        ws.acc[start..].copy_from_slice(&motion.acc);
        ws.vel_visc[start..].copy_from_slice(&motion.vel);
        let mut s = Self::with_grids(
            params,
            FluidState::at_rest(fluid, rho0),
            ws,
            u32::MAX,
            domain,
            motion.len(),
        );
        s.structure_base = motion.clone();
        s.evaluate();
        s
    }

    /// From a full state whose last `motion.len()` wall particles are the structure, at `motion` (the
    /// window's start state; their mass scales as `walls` holds them), evaluated afresh (the fluid on
    /// ranks).
    pub(crate) fn from_state_with_structure(
        params: FluidParams<D>,
        fluid: FluidState<D>,
        walls: WallState<D>,
        motion: &StructureMotion<D>,
        domain: Aabb<D>,
    ) -> Self {
        let mut s = Self::with_grids(params, fluid, walls, u32::MAX, domain, motion.len());
        s.structure_base = motion.clone();
        s.evaluate();
        s
    }

    /// Resumes a coupled run exactly from a checkpointed state whose last `n_structure` wall particles
    /// are the structure (as [`CpuFluid::restore`]), their mass scales `mass_scale` (as
    /// [`CpuFluid::with_structure`]).
    pub fn restore_with_structure(
        params: FluidParams<D>,
        fluid: FluidState<D>,
        walls: WallState<D>,
        n_structure: usize,
        mass_scale: &[Real],
        steps_since_reorder: u32,
        domain: Aabb<D>,
    ) -> Self {
        let start = walls.len() - n_structure;
        let mut walls = walls;
        walls.mass_scale = structure_scale(start, n_structure, mass_scale);
        Self::restore_split(
            params,
            fluid,
            walls,
            steps_since_reorder,
            domain,
            n_structure,
        )
    }

    /// Number of structure particles.
    pub fn structure_count(&self) -> usize {
        self.walls.len() - self.structure_start
    }

    /// Moves the structure particles to `motion` (interface order); the next step's evaluation sees
    /// them there. Rebuilds the structure's cell list and (where a wall takes the EOS pressure of a
    /// summation density) the wall-wall density sums.
    pub fn set_structure(&mut self, motion: &StructureMotion<D>) {
        let s = self.structure_start;
        assert_eq!(
            motion.len(),
            self.walls.len() - s,
            "structure particle count"
        );
        self.walls.pos[s..].copy_from_slice(&motion.pos);
        self.walls.vel[s..].copy_from_slice(&motion.vel);
        self.walls.acc[s..].copy_from_slice(&motion.acc);
        self.structure_grid.build(&self.walls.pos[s..]);
        if needs_wall_sums(&self.params) {
            self.init_wall_sums();
        }
    }

    /// The fluid's force on each structure particle (N, N/m in 2D), in interface order, from the last
    /// evaluation.
    pub fn structure_forces(&self, out: &mut Vec<Vect<D>>) {
        let prm = &self.params;
        let k = prm.kernel;
        let s2 = k.support() * k.support();
        let c = PairConsts::new(prm);
        let m = prm.mass;
        let (f, w, fg) = (&self.fluid, &self.walls, &self.fluid_grid);
        let start = self.structure_start;
        let corr = self.corrected().then_some(&self.corr);
        (start..w.len())
            .into_par_iter()
            .with_min_len(64)
            .map(|s| {
                let xw = w.pos[s];
                let mut a = Vect::<D>::zeros();
                fg.for_each_candidate(&xw, |i| {
                    let r = f.pos[i] - xw;
                    let r2 = r.norm_squared();
                    if r2 < s2 {
                        let rho = f.rho[i];
                        wall_pair(
                            &mut a,
                            &c,
                            r,
                            k.grad_factor(r2.sqrt()),
                            (f.vel[i], rho, f.p[i], 1.0 / rho),
                            (w.vel[s], w.vel_visc[s], w.rho[s], w.p[s], w.scale(s)),
                            corr.map(|b| &b[i]),
                        );
                    }
                });
                -a * m
            })
            .collect_into_vec(out);
    }
}

impl<const D: usize> MovingWalls<D> for CpuFluid<D> {
    fn structure_count(&self) -> usize {
        CpuFluid::structure_count(self)
    }

    fn begin_structure_window(&mut self, base: &StructureMotion<D>) {
        assert_eq!(
            base.len(),
            self.structure_count(),
            "structure particle count"
        );
        self.structure_base.clone_from(base);
    }

    fn step_coupled(&mut self, dt: Real, tau: Real) -> StepStats {
        let mut now = std::mem::take(&mut self.structure_now);
        self.structure_base.predict(tau, &mut now);
        let st = self.step_moving(dt, Some(&now));
        self.structure_now = now;
        st
    }

    fn structure_forces(&mut self, out: &mut Vec<Vect<D>>) {
        CpuFluid::structure_forces(self, out)
    }
}

impl<const D: usize> CoupledFluid<D> for CpuFluid<D> {
    type Snapshot = CpuFluid<D>;

    fn save_snapshot(&mut self) -> Self::Snapshot {
        self.clone()
    }

    fn restore_snapshot(&mut self, s: &Self::Snapshot) {
        self.clone_from(s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::FluidBackend;
    use crate::case::{StructurePressure, WallVelocity};
    use sph_core::lattice::fill_box;
    use sph_core::Real;

    fn params(sp: StructurePressure) -> FluidParams<2> {
        FluidParams {
            gravity: Vect::<2>::new(0.0, -9.81),
            structure_pressure: sp,
            wall_velocity: WallVelocity::NoSlip,
            ..crate::physics::params::testing::params_2d()
        }
    }

    /// Newton's third law across the interface (docs/physics.md: "the fluid particle feels the
    /// opposite force"): with no fixed walls, the fluid's total momentum rate less gravity plus the
    /// force on the structure vanishes (to f32 round-off), for a compressed, moving fluid against a
    /// moving, accelerating structure: with either structure pressure at the fluid's spacing, and with
    /// the Adami pressure for a structure lattice `ratio` = 2 and 3 times finer, each particle with its
    /// own volume (mass scale `1 / ratio^2`), and the corrected pressure gradient at ratio 2 (the
    /// structure's terms along the fluid particle's `B_i` both ways), and the Riemann solver at ratio 2
    /// (`D_ij` within the fluid, the artificial viscosity against the structure). (The load itself differs between ratios here, by 45% from
    /// 1 to 2 and 8% from 2 to 3: this squeezed cloud sits 0.9 dx off the wall, where the wall sums are
    /// a coarse quadrature of the kernel's tail; the load at rest is checked in
    /// `tests/coupled_resting_plate.rs`.)
    #[test]
    fn interface_forces_conserve_momentum() {
        let fluid_box = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.2, 0.2));
        let sbox = Aabb::new(Vect::<2>::new(0.2, -0.05), Vect::<2>::new(0.25, 0.25));
        let domain = fluid_box.union(&sbox).grown(0.1);
        use crate::case::PressureGradient::{Corrected, Standard};
        use crate::case::Riemann::{LowDissipation, None as Central};
        for (sp, ratio, gradient, riemann) in [
            (StructurePressure::Adami, 1u32, Standard, Central),
            (StructurePressure::Paper, 1, Standard, Central),
            (StructurePressure::Adami, 2, Standard, Central),
            (StructurePressure::Adami, 3, Standard, Central),
            (StructurePressure::Adami, 2, Corrected, Central),
            (StructurePressure::Adami, 2, Standard, LowDissipation),
        ] {
            let p = FluidParams {
                pressure_gradient: gradient,
                riemann,
                ..params(sp)
            };
            // squeeze the fluid a little so it has pressure
            let fluid: Vec<Vect<2>> = fill_box(&fluid_box, p.dx)
                .into_iter()
                .map(|x| x * 0.98)
                .collect();
            let spos = fill_box(&sbox, p.dx / ratio as Real);
            let n = spos.len();
            let motion = StructureMotion {
                pos: spos,
                vel: vec![Vect::<2>::new(-0.3, 0.1); n],
                acc: vec![Vect::<2>::new(2.0, 0.0); n],
            };
            let scale = vec![1.0 / (ratio * ratio) as Real; n];
            let s = CpuFluid::with_structure(p.clone(), fluid, Vec::new(), &motion, &scale, domain);
            assert_eq!(s.structure_count(), n);
            let mut forces = Vec::new();
            s.structure_forces(&mut forces);
            let on_fluid: Vect<2> = s.fluid.acc.iter().map(|a| (a - p.gravity) * p.mass).sum();
            let on_structure: Vect<2> = forces.iter().sum();
            let total: Real = forces.iter().map(|f| f.norm()).sum();
            let err = (on_fluid + on_structure).norm() / total;
            eprintln!(
                "{sp:?}, ratio {ratio}, {gradient:?}, {riemann:?}: {n} structure particles, load ({:.3}, {:.3}), conservation error {err:.2e}",
                on_structure[0], on_structure[1]
            );
            assert!(on_structure.norm() > 1.0, "the structure feels the fluid");
            assert!(
                err < 1e-4,
                "{sp:?}, ratio {ratio}, {gradient:?}, {riemann:?}: fluid {on_fluid}, structure {on_structure}"
            );
        }
    }

    /// Moving the structure moves its wall neighbours: a structure shifted away from the fluid by
    /// more than the kernel support feels no force.
    #[test]
    fn moved_structure_is_seen_where_it_is() {
        let p = params(StructurePressure::Adami);
        let fluid_box = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.2, 0.2));
        let sbox = Aabb::new(Vect::<2>::new(0.2, 0.0), Vect::<2>::new(0.25, 0.2));
        let mut motion = StructureMotion {
            pos: fill_box(&sbox, p.dx),
            ..Default::default()
        };
        let n = motion.pos.len();
        motion.vel = vec![Vect::<2>::zeros(); n];
        motion.acc = vec![Vect::<2>::zeros(); n];
        let domain = fluid_box.union(&sbox).grown(0.3);
        let mut s = CpuFluid::with_structure(
            p.clone(),
            fill_box(&fluid_box, p.dx),
            Vec::new(),
            &motion,
            &[],
            domain,
        );
        let mut f = Vec::new();
        s.structure_forces(&mut f);
        assert!(f.iter().map(|v| v.norm()).sum::<Real>() > 0.0);
        for x in motion.pos.iter_mut() {
            x[0] += 0.1;
        }
        s.set_structure(&motion);
        s.step(1e-5);
        s.structure_forces(&mut f);
        assert_eq!(f.iter().map(|v| v.norm()).sum::<Real>(), 0.0);
    }
}
