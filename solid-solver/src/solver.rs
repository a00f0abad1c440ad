//! The solid's particles and its step (physics.md, "Solid"; K-7..K-12).
//!
//! Total Lagrangian: the neighbour list of every particle is built once, from the reference positions
//! `X`, with [`CellGrid`], and kept; the corrected kernel gradients `gW_ij = L_i grad_i W(X_ij)` and
//! `gW_ji = L_j grad_j W(X_ji)` depend on `X` only and are stored with each pair. A step then needs per
//! particle: `F_i`, the rotation `R_i` (warm-started quaternion), `F*_i`, `eps_i`, `P_i`, and per pair the
//! force `V_i V_j (P_i R_i gW_ij - P_j R_j gW_ji)`. Everything is `f64`; the state is stored in
//! 3-vectors and 3x3 matrices, in 2D with zero z components of positions and gradients and the z row and
//! column of `F` those of the identity (plane strain). The step's loops work on the `D x D` blocks and
//! `D` components (in 2D, the sums of the 3x3 forms less their zero terms, in the same order: the same
//! values for a third of the arithmetic).

use nalgebra::{Matrix2, Matrix3, Quaternion, SMatrix, SVector, UnitQuaternion, Vector3, Vector4};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sph_core::grid::CellGrid;
use sph_core::kernel::Kernel;
use sph_core::{Real, Vect};

use crate::rotation::{extract_rotation, planar_rotation};
use solid_core::material::Material;

/// Resolved parameters of a solid.
#[derive(Clone, Debug)]
pub struct SolidParams {
    /// Particle spacing, m.
    pub dx: f64,
    /// The kernel (its `h` is the smoothing length).
    pub kernel: Kernel,
    /// The material.
    pub material: Material,
    /// Monaghan `alpha_s`.
    pub alpha: f64,
    /// Time-step coefficient.
    pub cfl: f64,
    /// Most rotation-extraction iterations per particle and step.
    pub max_iter: u32,
    /// Mass-proportional damping, 1/s.
    pub damping: f64,
    /// Hourglass control coefficient `alpha_hg` (0: off).
    pub hourglass: f64,
    /// Kernel gradient correction on.
    pub kernel_correction: bool,
    /// Gravity, m/s^2 (z = 0 in 2D).
    pub gravity: Vector3<f64>,
}

impl SolidParams {
    /// Smoothing length `h`, m.
    pub fn h(&self) -> f64 {
        self.kernel.h() as f64
    }

    /// Particle volume `V = dx^D`, m^D.
    pub fn volume(&self, dim: usize) -> f64 {
        self.dx.powi(dim as i32)
    }

    /// Stable step `dt_s = cfl h / (c_s + u_max)`, s.
    pub fn stable_dt(&self, u_max: f64) -> f64 {
        self.cfl * self.h() / (self.material.sound_speed() + u_max)
    }
}

/// One reference-configuration neighbour `j` of a particle `i` (gradients in `D` components: their z
/// component is zero in 2D, so the pair loops run on `D x D` blocks).
#[derive(Clone, Copy, Debug)]
pub struct Neighbour<const D: usize> {
    /// Index of `j`.
    pub j: u32,
    /// `gW_ij = L_i grad_i W(X_ij)`.
    pub g_ij: SVector<f64, D>,
    /// `gW_ji = L_j grad_j W(X_ji)`.
    pub g_ji: SVector<f64, D>,
}

/// The first `D` components of `v`.
#[inline(always)]
fn head<const D: usize>(v: &Vector3<f64>) -> SVector<f64, D> {
    SVector::<f64, D>::from_fn(|d, _| v[d])
}

/// `v` padded to 3 components with zeros.
#[inline(always)]
fn pad3<const D: usize>(v: &SVector<f64, D>) -> Vector3<f64> {
    Vector3::from_fn(|d, _| if d < D { v[d] } else { 0.0 })
}

/// Per-particle corotational state.
#[derive(Clone, Copy, Debug)]
pub struct Corotated {
    /// Rotation `R_i` as a unit quaternion (warm start of the next extraction).
    pub q: UnitQuaternion<f64>,
    /// Stress `P_i`, Pa (world frame).
    pub stress: Matrix3<f64>,
    /// Rotation-extraction updates made at the last evaluation.
    pub iterations: u32,
}

/// Rotation-extraction iteration counts over a run.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct RotationStats {
    /// Most updates any particle needed in one evaluation.
    pub max_iterations: u32,
    /// Mean updates per particle and evaluation.
    pub mean_iterations: f64,
    /// Evaluations in which some particle hit `max_iter` without converging.
    pub evaluations_at_limit: u64,
    /// Evaluations counted.
    pub evaluations: u64,
    /// How the rotation is found: Mueller et al.'s iteration (3D), or its limit in closed form (2D,
    /// where the counts above are zero).
    pub method: &'static str,
}

/// The raw rotation-extraction counters behind [`RotationStats`] (kept exactly by a checkpoint).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RotationCounters {
    /// Most updates any particle needed in one evaluation.
    pub max: u32,
    /// Updates summed over particles and evaluations.
    pub sum: u64,
    /// Particle evaluations counted.
    pub count: u64,
    /// Evaluations in which some particle hit `max_iter`.
    pub at_limit: u64,
}

/// The evolving state of a solid: what a checkpoint holds (the reference configuration, the clamped
/// flags and the neighbour lists are rebuilt from the case).
#[derive(Clone, Debug, PartialEq)]
pub struct SolidState {
    /// Positions, m.
    pub pos: Vec<Vector3<f64>>,
    /// Velocities, m/s.
    pub vel: Vec<Vector3<f64>>,
    /// Accelerations of the last evaluation (the next step's first half-kick), m/s^2.
    pub acc: Vec<Vector3<f64>>,
    /// External forces, N.
    pub external: Vec<Vector3<f64>>,
    /// Rotations of the last evaluation (the next extraction's warm start), quaternion coordinates
    /// `[i, j, k, w]`.
    pub q: Vec<[f64; 4]>,
    /// Rotation-extraction updates of the last evaluation.
    pub iterations: Vec<u32>,
    /// Rotation-extraction counters since the start.
    pub rotation: RotationCounters,
}

/// What one step tells the loop.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepStats {
    /// Largest speed of a free particle, m/s.
    pub u_max: f64,
}

/// A solid body of `D` dimensions (2 or 3). `Clone` is its exact in-memory snapshot (an implicit
/// coupling scheme repeats a window from it).
#[derive(Clone)]
pub struct Solid<const D: usize> {
    params: SolidParams,
    /// Reference positions `X`, m.
    x0: Vec<Vector3<f64>>,
    /// Positions `x`, m.
    pos: Vec<Vector3<f64>>,
    /// Velocities, m/s.
    vel: Vec<Vector3<f64>>,
    /// Accelerations, m/s^2.
    acc: Vec<Vector3<f64>>,
    /// Clamped (held fixed) particles.
    clamped: Vec<bool>,
    /// External force per particle, N (the coupler's fluid force; zero standalone).
    external: Vec<Vector3<f64>>,
    corot: Vec<Corotated>,
    /// `start[i]..start[i+1]` are the neighbours of `i` in `nbrs`.
    start: Vec<u32>,
    nbrs: Vec<Neighbour<D>>,
    /// The top-left `D x D` block of `P_i R_i` (all of it in 3D; in 2D the rest does not act on the
    /// in-plane gradients: `R` turns about z and `P` has no xz, yz entries).
    pr: Vec<SMatrix<f64, D, D>>,
    /// `B_i = sum_j V_j X_ji (x) gW_ij` (z entry padded with 1 in 2D): `F_i` at rest.
    b_ref: Vec<Matrix3<f64>>,
    /// `F_i` of the last evaluation (kept for the hourglass control only; empty without it).
    fdef: Vec<Matrix3<f64>>,
    volume: f64,
    mass: f64,
    rot_max: u32,
    rot_sum: u64,
    rot_count: u64,
    rot_at_limit: u64,
}

/// `v` as a 3-vector (z = 0 in 2D).
pub fn pad<const D: usize>(v: &Vect<D>) -> Vector3<f64> {
    Vector3::from_fn(|d, _| if d < D { v[d] as f64 } else { 0.0 })
}

impl<const D: usize> Solid<D> {
    /// A solid at reference positions `x0` (z = 0 in 2D), initial velocities `vel`, with the particles
    /// flagged in `clamped` held fixed. Builds the neighbour lists and the corrected gradients, and
    /// evaluates the initial acceleration.
    pub fn new(
        params: SolidParams,
        x0: Vec<Vector3<f64>>,
        mut vel: Vec<Vector3<f64>>,
        clamped: Vec<bool>,
    ) -> Self {
        assert!(D == 2 || D == 3, "dimension must be 2 or 3");
        let n = x0.len();
        assert_eq!(vel.len(), n);
        assert_eq!(clamped.len(), n);
        for (v, c) in vel.iter_mut().zip(&clamped) {
            if *c {
                *v = Vector3::zeros();
            }
        }
        let mut s = Self::build(params, x0, vel, clamped);
        s.compute_acceleration();
        s
    }

    /// The solid with its neighbour lists and reference matrices, at rest in the reference configuration
    /// with the velocities `vel`, nothing evaluated.
    fn build(
        params: SolidParams,
        x0: Vec<Vector3<f64>>,
        vel: Vec<Vector3<f64>>,
        clamped: Vec<bool>,
    ) -> Self {
        let n = x0.len();
        let volume = params.volume(D);
        let mass = params.material.density * volume;
        let (start, nbrs) = build_neighbours::<D>(&params, &x0, volume);
        // B_i = sum_j V_j X_ji (x) gW_ij.
        let b_ref = (0..n)
            .map(|i| {
                let mut b = Matrix3::zeros();
                for nb in &nbrs[start[i] as usize..start[i + 1] as usize] {
                    b += (x0[nb.j as usize] - x0[i]) * pad3(&nb.g_ij).transpose();
                }
                b *= volume;
                if D == 2 {
                    b[(2, 2)] = 1.0;
                }
                b
            })
            .collect();
        let corot = vec![
            Corotated {
                q: UnitQuaternion::identity(),
                stress: Matrix3::zeros(),
                iterations: 0,
            };
            n
        ];
        Self {
            params,
            pos: x0.clone(),
            x0,
            vel,
            acc: vec![Vector3::zeros(); n],
            clamped,
            external: vec![Vector3::zeros(); n],
            corot,
            start,
            nbrs,
            b_ref,
            fdef: Vec::new(),
            pr: vec![SMatrix::zeros(); n],
            volume,
            mass,
            rot_max: 0,
            rot_sum: 0,
            rot_count: 0,
            rot_at_limit: 0,
        }
    }

    /// A solid in the evolving state `state` (a checkpoint's), at reference positions `x0` with the
    /// clamped flags `clamped` (rebuilt from the case, as [`Solid::new`] builds them). Nothing is
    /// re-evaluated: the accelerations, rotations and counters are the saved ones, and the stresses are
    /// recomputed from the saved positions and rotations with the step's own arithmetic, so the next
    /// step is bit-identical to that of the solid the state was taken from. Fails when an array's
    /// length is not the particle count.
    pub fn restore(
        params: SolidParams,
        x0: Vec<Vector3<f64>>,
        clamped: Vec<bool>,
        state: SolidState,
    ) -> Result<Self, String> {
        assert!(D == 2 || D == 3, "dimension must be 2 or 3");
        let n = x0.len();
        let lens = [
            ("clamped flags", clamped.len()),
            ("positions", state.pos.len()),
            ("velocities", state.vel.len()),
            ("accelerations", state.acc.len()),
            ("external forces", state.external.len()),
            ("rotations", state.q.len()),
            ("rotation iterations", state.iterations.len()),
        ];
        if let Some((what, len)) = lens.iter().find(|(_, l)| *l != n) {
            return Err(format!("{len} {what} for {n} particles"));
        }
        let mut s = Self::build(params, x0, vec![Vector3::zeros(); n], clamped);
        s.pos = state.pos;
        s.vel = state.vel;
        s.acc = state.acc;
        s.external = state.external;
        for ((c, q), it) in s.corot.iter_mut().zip(&state.q).zip(&state.iterations) {
            c.q = UnitQuaternion::new_unchecked(Quaternion::from(Vector4::from(*q)));
            c.iterations = *it;
        }
        let r = state.rotation;
        (s.rot_max, s.rot_sum, s.rot_count, s.rot_at_limit) = (r.max, r.sum, r.count, r.at_limit);
        s.refresh_stress();
        Ok(s)
    }

    /// The evolving state (everything a step reads or a restart needs that the case does not give).
    pub fn state(&self) -> SolidState {
        SolidState {
            pos: self.pos.clone(),
            vel: self.vel.clone(),
            acc: self.acc.clone(),
            external: self.external.clone(),
            q: self
                .corot
                .iter()
                .map(|c| {
                    let v = c.q.as_ref().coords;
                    [v[0], v[1], v[2], v[3]]
                })
                .collect(),
            iterations: self.corot.iter().map(|c| c.iterations).collect(),
            rotation: RotationCounters {
                max: self.rot_max,
                sum: self.rot_sum,
                count: self.rot_count,
                at_limit: self.rot_at_limit,
            },
        }
    }

    /// The parameters.
    pub fn params(&self) -> &SolidParams {
        &self.params
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there is no particle.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Number of clamped particles.
    pub fn clamped_count(&self) -> usize {
        self.clamped.iter().filter(|c| **c).count()
    }

    /// Particle volume `V`, m^D.
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// Particle mass `rho_s V`, kg.
    pub fn mass(&self) -> f64 {
        self.mass
    }

    /// Reference positions `X`, m.
    pub fn reference_positions(&self) -> &[Vector3<f64>] {
        &self.x0
    }

    /// Positions, m.
    pub fn positions(&self) -> &[Vector3<f64>] {
        &self.pos
    }

    /// Positions, writable (tests and prescribed motions; call [`Solid::compute_acceleration`] after).
    pub fn positions_mut(&mut self) -> &mut [Vector3<f64>] {
        &mut self.pos
    }

    /// Velocities, m/s.
    pub fn velocities(&self) -> &[Vector3<f64>] {
        &self.vel
    }

    /// Accelerations of the last evaluation, m/s^2.
    pub fn accelerations(&self) -> &[Vector3<f64>] {
        &self.acc
    }

    /// Clamped flags.
    pub fn clamped(&self) -> &[bool] {
        &self.clamped
    }

    /// Corotational state (rotation, stress) of the last evaluation.
    pub fn corotated(&self) -> &[Corotated] {
        &self.corot
    }

    /// Total neighbour pairs stored (each pair counted from both sides).
    pub fn neighbour_pairs(&self) -> usize {
        self.nbrs.len()
    }

    /// The external force per particle, N (z = 0 in 2D). The coupler writes the fluid's force on each
    /// structure particle here before a step; it stays in force until overwritten.
    pub fn external_force_mut(&mut self) -> &mut [Vector3<f64>] {
        &mut self.external
    }

    /// The external force per particle, N.
    pub fn external_force(&self) -> &[Vector3<f64>] {
        &self.external
    }

    /// Rotation-extraction iteration counts since the start.
    pub fn rotation_stats(&self) -> RotationStats {
        RotationStats {
            max_iterations: self.rot_max,
            mean_iterations: self.rot_sum as f64 / self.rot_count.max(1) as f64,
            evaluations_at_limit: self.rot_at_limit,
            evaluations: self.rot_count / self.len().max(1) as u64,
            method: if D == 2 {
                "closed form (2D)"
            } else {
                "Mueller et al. 2016, Newton's step near the answer, warm-started"
            },
        }
    }

    /// Largest speed of a free particle, m/s.
    pub fn u_max(&self) -> f64 {
        self.vel.iter().map(|v| v.norm()).fold(0.0, f64::max)
    }

    /// Stable step for the current state, s.
    pub fn stable_dt(&self) -> f64 {
        self.params.stable_dt(self.u_max())
    }

    /// Evaluates `F`, `R`, `F*`, `eps` and `P` of every particle (K-7..K-11) from the current positions.
    pub fn update_stress(&mut self) {
        let max_iter = self.params.max_iter;
        self.stress_pass(Some(max_iter));
        let (mut mx, mut sum, mut at_limit) = (0u32, 0u64, false);
        for c in &self.corot {
            mx = mx.max(c.iterations);
            sum += c.iterations as u64;
            at_limit |= c.iterations >= max_iter;
        }
        self.rot_max = self.rot_max.max(mx);
        self.rot_sum += sum;
        self.rot_count += self.corot.len() as u64;
        self.rot_at_limit += at_limit as u64;
    }

    /// Recomputes `F`, `F*`, `eps`, `P` and `P R` of every particle from the current positions and the
    /// current rotations `q`, without extracting the rotations again (and without counting): after a
    /// restore, this gives exactly the stresses of the evaluation the rotations came from.
    fn refresh_stress(&mut self) {
        self.stress_pass(None);
    }

    /// The per-particle pass of both: `F` from the positions, the rotation extracted with up to
    /// `extract` iterations (or the current one kept), the stress; `F` kept for the hourglass control.
    fn stress_pass(&mut self, extract: Option<u32>) {
        let p = &self.params;
        let (mu2, lambda) = (2.0 * p.material.shear_modulus, p.material.lambda());
        let v = self.volume;
        let (pos, start, nbrs, b_ref) = (&self.pos, &self.start, &self.nbrs, &self.b_ref);
        // the particle's F (padded to 3x3), its rotation and stress written into `c` and `pr`
        let eval = |i: usize, c: &mut Corotated, pr: &mut SMatrix<f64, D, D>| -> Matrix3<f64> {
            let fd =
                deformation_block::<D>(pos, &nbrs[start[i] as usize..start[i + 1] as usize], i, v);
            if D == 2 {
                // the same rotation as the iteration's limit, in closed form, and the stress on the
                // in-plane blocks
                let f2 = Matrix2::from_fn(|a, b| fd[(a, b)]);
                if extract.is_some() {
                    if let Some(q) = planar_rotation(&f2) {
                        c.q = q;
                    }
                    c.iterations = 0;
                }
                let pr2;
                (c.stress, pr2) = corotated_stress_2d(&f2, &c.q, &b_ref[i], mu2, lambda);
                *pr = SMatrix::<f64, D, D>::from_fn(|a, b| pr2[(a, b)]);
                return pad_identity::<D>(&fd);
            }
            let f = pad_identity::<D>(&fd);
            if let Some(max_iter) = extract {
                c.iterations = extract_rotation(&f, &mut c.q, max_iter);
            }
            (c.stress, *pr) = corotated_stress::<D>(&f, &c.q, &b_ref[i], mu2, lambda);
            f
        };
        let n = self.corot.len();
        let (corot, pr) = (self.corot.par_iter_mut(), self.pr.par_iter_mut());
        if p.hourglass > 0.0 {
            // F kept for the hourglass control
            self.fdef.resize(n, Matrix3::identity());
            corot
                .zip(pr)
                .zip(self.fdef.par_iter_mut())
                .enumerate()
                .with_min_len(PASS_MIN_LEN)
                .for_each(|(i, ((c, pr), f))| *f = eval(i, c, pr));
        } else {
            corot
                .zip(pr)
                .enumerate()
                .with_min_len(PASS_MIN_LEN)
                .for_each(|(i, (c, pr))| {
                    eval(i, c, pr);
                });
        }
    }

    /// Elastic force on particle `i` from the current stresses (K-12), N; with `visc > 0` also the
    /// Monaghan artificial-viscosity acceleration (returned second, m/s^2), in the same pass; with the
    /// hourglass control on, its force added to the elastic one.
    #[inline]
    fn pair_sums(&self, i: usize, visc: f64, eta2: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (f, av) = self.pair_terms(i, visc, eta2);
        let vv = self.volume * self.volume;
        let f = if self.fdef.is_empty() {
            pad3(&f) * vv
        } else {
            (pad3(&f) + self.hourglass_force(i)) * vv
        };
        (f, pad3(&av))
    }

    /// The elastic pair sum `sum_j (P R)_i gW_ij - (P R)_j gW_ji` of particle `i` (not yet times
    /// `V_i V_j`) and its artificial-viscosity acceleration, on the `D` components: the sums of the
    /// `3 x 3` and 3-vector forms in the same order less their zero z terms, written out per component,
    /// which the compiler keeps in registers.
    #[inline(always)]
    fn pair_terms(&self, i: usize, visc: f64, eta2: f64) -> (SVector<f64, D>, SVector<f64, D>) {
        let list = &self.nbrs[self.start[i] as usize..self.start[i + 1] as usize];
        // the three arrays cut to one length, so that one bounds check of `j` serves them all
        let pr = &self.pr[..];
        let (pos, vel) = (&self.pos[..pr.len()], &self.vel[..pr.len()]);
        let pri = pr[i];
        let (xi, vi) = (head::<D>(&pos[i]), head::<D>(&vel[i]));
        let kernel = &self.params.kernel;
        let mut f = [0.0f64; D];
        let mut av = [0.0f64; D];
        for nb in list {
            let j = nb.j as usize;
            let prj = &pr[j];
            for a in 0..D {
                // (P R)_i gW_ij - (P R)_j gW_ji, row a, summed over the columns in order
                let mut s = pri[(a, 0)] * nb.g_ij[0];
                let mut t = prj[(a, 0)] * nb.g_ji[0];
                for b in 1..D {
                    s += pri[(a, b)] * nb.g_ij[b];
                    t += prj[(a, b)] * nb.g_ji[b];
                }
                f[a] += s - t;
            }
            if visc > 0.0 {
                let (xj, vj) = (&pos[j], &vel[j]);
                let r: [f64; D] = std::array::from_fn(|a| xi[a] - xj[a]);
                let mut vr = (vi[0] - vj[0]) * r[0];
                let mut r2 = r[0] * r[0];
                for a in 1..D {
                    vr += (vi[a] - vj[a]) * r[a];
                    r2 += r[a] * r[a];
                }
                if vr < 0.0 {
                    // Pi_ij = -alpha c_s h (v_ij . r_ij)/((r^2 + eta^2) rho); a_i -= m_j Pi_ij grad_i W_ij
                    // (current positions, uncorrected gradient: antisymmetric, conserves momentum).
                    let gf = kernel.grad_factor(r2.sqrt() as Real) as f64;
                    let c = visc * vr / (r2 + eta2) * gf;
                    for a in 0..D {
                        av[a] += r[a] * c;
                    }
                }
            }
        }
        (f.into(), av.into())
    }

    /// The hourglass control's force on particle `i`, not yet times `V_i V_j` (needs `fdef`).
    ///
    /// Ganzenmueller 2015: `eps = (F_i + F_j) X_ij - 2 x_ij` is what the pair's displacement misses of
    /// the linear prediction; its component along `x_ij` is resisted with the stiffness
    /// `E V_i V_j W(X_ij) / X_ij^2` (antisymmetric in `i`, `j`: conserves momentum).
    fn hourglass_force(&self, i: usize) -> Vector3<f64> {
        let list = &self.nbrs[self.start[i] as usize..self.start[i + 1] as usize];
        let kernel = &self.params.kernel;
        let xi = self.pos[i];
        let mut hg = Vector3::zeros();
        for nb in list {
            let j = nb.j as usize;
            let big_x = self.x0[i] - self.x0[j];
            let x = xi - self.pos[j];
            let (r0, r) = (big_x.norm(), x.norm());
            let eps = (self.fdef[i] + self.fdef[j]) * big_x - 2.0 * x;
            let delta = eps.dot(&x) / r;
            let w0 = kernel.w(r0 as Real) as f64;
            hg += x * (w0 / (r0 * r0) * delta / r);
        }
        hg * (0.5 * self.params.hourglass * self.params.material.youngs_modulus)
    }

    /// Evaluates the stresses and returns the elastic force of every particle, N (clamped ones
    /// included).
    pub fn elastic_forces(&mut self) -> Vec<Vector3<f64>> {
        self.update_stress();
        (0..self.len())
            .into_par_iter()
            .with_min_len(PASS_MIN_LEN)
            .map(|i| self.pair_sums(i, 0.0, 0.0).0)
            .collect()
    }

    /// Evaluates the acceleration of every free particle: elastic force, artificial viscosity, external
    /// force, gravity and damping. Clamped particles get zero.
    pub fn compute_acceleration(&mut self) {
        self.update_stress();
        let p = &self.params;
        let h = p.h();
        let eta2 = 0.01 * h * h;
        let visc = p.alpha * p.material.sound_speed() * h / p.material.density * self.mass;
        let inv_m = 1.0 / self.mass;
        let (g, damping) = (p.gravity, p.damping);
        // written in place (taken out, so that the pass reads the rest of the solid meanwhile)
        let mut acc = std::mem::take(&mut self.acc);
        let this = &*self;
        acc.par_iter_mut()
            .enumerate()
            .with_min_len(PASS_MIN_LEN)
            .for_each(|(i, acc)| {
                *acc = if this.clamped[i] {
                    Vector3::zeros()
                } else {
                    let (f, av) = this.pair_sums(i, visc, eta2);
                    let a = f * inv_m + av;
                    a + this.external[i] * inv_m + g - this.vel[i] * damping
                };
            });
        self.acc = acc;
    }

    /// One kick-drift-kick step of `dt` seconds (physics.md: the fluid's leapfrog).
    ///
    /// The two kicks split among the threads only from [`KICK_MIN_LEN`] particles on: below, a
    /// fork-join costs more than the few additions it shares (a coupled gate's sub-step of 425
    /// particles paid four fork-joins for two passes of arithmetic).
    pub fn step(&mut self, dt: f64) -> StepStats {
        let half = 0.5 * dt;
        let clamped = &self.clamped;
        self.vel
            .par_iter_mut()
            .zip(self.pos.par_iter_mut())
            .zip(self.acc.par_iter())
            .zip(clamped.par_iter())
            .with_min_len(KICK_MIN_LEN)
            .for_each(|(((v, x), a), c)| {
                if !*c {
                    *v += a * half;
                    *x += *v * dt;
                }
            });
        self.compute_acceleration();
        self.vel
            .par_iter_mut()
            .zip(self.acc.par_iter())
            .zip(self.clamped.par_iter())
            .with_min_len(KICK_MIN_LEN)
            .for_each(|((v, a), c)| {
                if !*c {
                    *v += a * half;
                }
            });
        StepStats {
            u_max: self.u_max(),
        }
    }
}

/// Particles per task of the stress and force passes: some 5 us of work on the CI machine's kind
/// (about 12 neighbours a particle in 2D, 80-100 ns a particle and pass on one thread), well above
/// what handing a task to the other thread costs. Left to itself, rayon splits a pass into smaller tasks again
/// each time a thread steals from the other; with tasks of at least 64 the coupled
/// gate's solid computed 8% faster relative to its fluid (`docs/benchmarks.md`).
const PASS_MIN_LEN: usize = 64;

/// Particles per task of the kicks (each a few additions per particle; see [`Solid::step`]).
const KICK_MIN_LEN: usize = 8192;

/// `F_i = sum_j V (x_j - x_i) (x) gW_ij` of particle `i` with neighbours `list`: its `D x D` block.
#[inline(always)]
fn deformation_block<const D: usize>(
    pos: &[Vector3<f64>],
    list: &[Neighbour<D>],
    i: usize,
    v: f64,
) -> SMatrix<f64, D, D> {
    let xi = &pos[i];
    // fd += (x_j - x_i) gW_ij^T, entry by entry (the outer product's own order)
    let mut fd = [[0.0f64; D]; D];
    for nb in list {
        let xj = &pos[nb.j as usize];
        let g: [f64; D] = nb.g_ij.into();
        for (a, row) in fd.iter_mut().enumerate() {
            let d = xj[a] - xi[a];
            for (e, g) in row.iter_mut().zip(g) {
                *e += d * g;
            }
        }
    }
    SMatrix::<f64, D, D>::from_fn(|a, b| v * fd[a][b])
}

/// `F` from its `D x D` block, padded with the identity's z row and column in 2D (plane strain).
#[inline(always)]
fn pad_identity<const D: usize>(fd: &SMatrix<f64, D, D>) -> Matrix3<f64> {
    let mut f = Matrix3::identity();
    for a in 0..D {
        for b in 0..D {
            f[(a, b)] = fd[(a, b)];
        }
    }
    f
}

/// The stress `P` (K-9..K-11) of a particle of deformation gradient `f`, rotation `q` and reference
/// matrix `b`, and the top-left `D x D` block of `P R`.
#[inline(always)]
fn corotated_stress<const D: usize>(
    f: &Matrix3<f64>,
    q: &UnitQuaternion<f64>,
    b: &Matrix3<f64>,
    mu2: f64,
    lambda: f64,
) -> (Matrix3<f64>, SMatrix<f64, D, D>) {
    let r = q.to_rotation_matrix().into_inner();
    // K-9, F*_i - I = sum_j V_j ((x_j - x_i) - R X_ji) (x) (R gW_ij), summed without a second pass over
    // the neighbours: it equals F Rt - R B Rt, B = sum_j V_j X_ji (x) gW_ij (stored; the identity with
    // the correction). In 2D the z entries of F and B are both padded with 1, so the z row and column
    // of F* - I are zero (plane strain).
    let rt = r.transpose();
    let du = f * rt - r * b * rt;
    let eps = 0.5 * (du + du.transpose());
    let stress = mu2 * eps + Matrix3::identity() * (lambda * eps.trace());
    let pr3 = stress * r;
    (stress, SMatrix::<f64, D, D>::from_fn(|a, b| pr3[(a, b)]))
}

/// [`corotated_stress`] in 2D on the in-plane `2 x 2` blocks: the rotation is about z and `F` and `B`
/// are the identity in their z row and column, so the z row and column of `F* - I` and `eps` are zero,
/// the in-plane stress is the top-left block and `P_zz = lambda tr(eps)` (plane strain). Each entry is
/// the `3 x 3` product's sum in the same order less its zero terms: the same values for about a third of
/// the arithmetic (`corotated_stress_2d_is_the_3x3_one` checks it).
#[inline(always)]
fn corotated_stress_2d(
    f: &Matrix2<f64>,
    q: &UnitQuaternion<f64>,
    b: &Matrix3<f64>,
    mu2: f64,
    lambda: f64,
) -> (Matrix3<f64>, Matrix2<f64>) {
    let r3 = q.to_rotation_matrix().into_inner();
    let r = r3.fixed_view::<2, 2>(0, 0).into_owned();
    let b = b.fixed_view::<2, 2>(0, 0).into_owned();
    let rt = r.transpose();
    let du = f * rt - r * b * rt;
    let eps = 0.5 * (du + du.transpose());
    // R_zz = w^2 + k^2 is 1 only to round-off, so the 3x3 path's (F* - I)_zz = R_zz - R_zz^2 is a
    // round-off residue rather than zero; kept, so that the two paths agree to the bit
    let rzz = r3[(2, 2)];
    let du_zz = rzz - rzz * rzz;
    let eps_zz = 0.5 * (du_zz + du_zz);
    let tr = eps[(0, 0)] + eps[(1, 1)] + eps_zz;
    let s = lambda * tr;
    let stress = mu2 * eps + Matrix2::identity() * s;
    let pr = stress * r;
    let p3 = Matrix3::new(
        stress[(0, 0)],
        stress[(0, 1)],
        0.0,
        stress[(1, 0)],
        stress[(1, 1)],
        0.0,
        0.0,
        0.0,
        mu2 * eps_zz + s,
    );
    (p3, pr)
}

/// Builds the reference neighbour lists (CSR) with their corrected gradients.
fn build_neighbours<const D: usize>(
    p: &SolidParams,
    x0: &[Vector3<f64>],
    volume: f64,
) -> (Vec<u32>, Vec<Neighbour<D>>) {
    let n = x0.len();
    let kernel = p.kernel;
    let support = kernel.support() as f64;
    let pts: Vec<Vect<D>> = x0
        .iter()
        .map(|x| Vect::<D>::from_fn(|d, _| x[d] as Real))
        .collect();
    let (mut lo, mut hi) = (Vect::<D>::repeat(Real::MAX), Vect::<D>::repeat(Real::MIN));
    for x in &pts {
        lo = lo.inf(x);
        hi = hi.sup(x);
    }
    if n == 0 {
        return (vec![0], Vec::new());
    }
    let mut grid = CellGrid::<D>::new(lo, hi, kernel.support());
    grid.build(&pts);
    // Neighbours of each particle with the uncorrected gradient grad_i W(X_ij), j != i, sorted by j.
    let raw: Vec<Vec<(u32, Vector3<f64>)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut list = Vec::new();
            grid.for_each_candidate(&pts[i], |j| {
                if j == i {
                    return;
                }
                let x_ij = x0[i] - x0[j];
                let r = x_ij.norm();
                if r < support {
                    let gf = kernel.grad_factor(r as Real) as f64;
                    list.push((j as u32, x_ij * gf));
                }
            });
            list.sort_by_key(|e| e.0);
            list
        })
        .collect();
    // L_i = (sum_j V_j grad_i W(X_ij) (x) X_ji)^-1.
    let corr: Vec<Matrix3<f64>> = (0..n)
        .into_par_iter()
        .map(|i| {
            if !p.kernel_correction {
                return Matrix3::identity();
            }
            let mut m = Matrix3::zeros();
            for (j, g) in &raw[i] {
                m += g * (x0[*j as usize] - x0[i]).transpose();
            }
            m *= volume;
            if D == 2 {
                m[(2, 2)] = 1.0;
            }
            m.try_inverse().unwrap_or_else(Matrix3::identity)
        })
        .collect();
    let mut start = Vec::with_capacity(n + 1);
    start.push(0u32);
    let mut nbrs = Vec::new();
    for i in 0..n {
        for (j, g) in &raw[i] {
            let j = *j as usize;
            // grad_j W(X_ji) = -grad_i W(X_ij), exactly (same distance, negated vector).
            nbrs.push(Neighbour {
                j: j as u32,
                g_ij: head::<D>(&(corr[i] * g)),
                g_ji: head::<D>(&(corr[j] * (-g))),
            });
        }
        start.push(nbrs.len() as u32);
    }
    (start, nbrs)
}

pub use solid_core::von_mises;

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};
    use sph_core::kernel::KernelKind;

    fn params(dim: usize, dx: f64) -> SolidParams {
        SolidParams {
            dx,
            kernel: Kernel::new(
                KernelKind::WendlandC2,
                ((if dim == 2 { 1.3 } else { 1.2 }) * dx) as Real,
                dim,
            ),
            material: Material::from_e_nu(1000.0, 2.0e6, 0.3975),
            alpha: 0.1,
            cfl: 0.3,
            max_iter: 20,
            damping: 0.0,
            kernel_correction: true,
            hourglass: 0.0,
            gravity: Vector3::zeros(),
        }
    }

    /// A block of `n[0] x n[1] (x n[2])` particles of spacing `dx`, nothing clamped, at rest.
    fn block<const D: usize>(n: [usize; 3], dx: f64, correction: bool) -> Solid<D> {
        let mut x0 = Vec::new();
        let nz = if D == 3 { n[2] } else { 1 };
        for k in 0..nz {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let z = if D == 3 { k as f64 * dx } else { 0.0 };
                    x0.push(Vector3::new(i as f64 * dx, j as f64 * dx, z));
                }
            }
        }
        let len = x0.len();
        let mut p = params(D, dx);
        p.kernel_correction = correction;
        Solid::<D>::new(p, x0, vec![Vector3::zeros(); len], vec![false; len])
    }

    /// A reproducible uniform generator on [-0.5, 0.5) (a 64-bit LCG).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    fn max_norm(f: &[Vector3<f64>]) -> f64 {
        f.iter().map(|v| v.norm()).fold(0.0, f64::max)
    }

    /// Maps every particle by `x = A X + b` and returns the elastic forces, extracting rotations with up
    /// to 100 iterations (a large rigid rotation from a cold start).
    fn forces_after<const D: usize>(s: &mut Solid<D>, a: Matrix3<f64>) -> Vec<Vector3<f64>> {
        let b = Vector3::new(0.3, -0.2, if D == 3 { 0.1 } else { 0.0 });
        let x0 = s.reference_positions().to_vec();
        for (x, x0) in s.positions_mut().iter_mut().zip(&x0) {
            *x = a * x0 + b;
        }
        s.params.max_iter = 100;
        s.elastic_forces()
    }

    fn stretch(dim: usize) -> Matrix3<f64> {
        let mut m = Matrix3::identity();
        m[(0, 0)] = 1.01;
        if dim == 3 {
            m[(2, 2)] = 1.0;
        }
        m
    }

    /// A rigid rotation by 90 degrees (plus a translation) gives elastic forces below 1e-6 of those of a
    /// 1% stretch, in 2D (about z) and 3D (about a skew axis). Source: physics.md, K-9: a pure rotation
    /// gives `F* = I` exactly, hence zero stress and force.
    #[test]
    fn rigid_rotation_gives_no_force() {
        for correction in [true, false] {
            let mut s2 = block::<2>([20, 6, 1], 0.01, correction);
            let r2 = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
            let f_rot = max_norm(&forces_after(&mut s2, r2.into_inner()));
            let f_str = max_norm(&forces_after(&mut s2, stretch(2)));
            eprintln!("2D correction {correction}: rotation {f_rot:.3e} N, stretch {f_str:.3e} N");
            assert!(f_rot < 1e-6 * f_str, "2D: {f_rot:e} vs {f_str:e}");

            let mut s3 = block::<3>([8, 6, 5], 0.01, correction);
            let axis = Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0));
            let r3 = Rotation3::from_axis_angle(&axis, std::f64::consts::FRAC_PI_2);
            let f_rot = max_norm(&forces_after(&mut s3, r3.into_inner()));
            let f_str = max_norm(&forces_after(&mut s3, stretch(3)));
            eprintln!("3D correction {correction}: rotation {f_rot:.3e} N, stretch {f_str:.3e} N");
            assert!(f_rot < 1e-6 * f_str, "3D: {f_rot:e} vs {f_str:e}");
        }
    }

    /// The 2D stress on the in-plane blocks ([`corotated_stress_2d`]) is the `3 x 3` path's, value for
    /// value (`==`, so only the sign of a zero may differ), for random in-plane `F`, `B` and rotations.
    /// Source: the `3 x 3` formulas of K-9..K-11 with the plane-strain padding.
    #[test]
    fn corotated_stress_2d_is_the_3x3_one() {
        let mut rnd = uniform(2024);
        let (mu2, lambda) = (8.6e6, 1.7e7);
        for _ in 0..2000 {
            let f2 = Matrix2::from_fn(|a, b| if a == b { 1.0 } else { 0.0 } + 0.3 * rnd());
            let b2 = Matrix2::from_fn(|a, b| if a == b { 1.0 } else { 0.0 } + 0.05 * rnd());
            let theta = 3.0 * rnd();
            let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
            let (f3, b3) = (pad_identity::<2>(&f2), pad_identity::<2>(&b2));
            let (p3, pr3) = corotated_stress::<2>(&f3, &q, &b3, mu2, lambda);
            let (p2, pr2) = corotated_stress_2d(&f2, &q, &b3, mu2, lambda);
            assert_eq!(p2, p3, "stress for F = {f2}, B = {b2}, theta = {theta}");
            assert_eq!(pr2, pr3, "P R for F = {f2}, B = {b2}, theta = {theta}");
        }
    }

    /// The elastic forces of a body sum to zero (momentum conservation) to round-off: `|sum f| < 1e-12
    /// sum |f|` for a random deformation, 2D and 3D, with and without the correction. Source: physics.md,
    /// K-12 is antisymmetric in each pair.
    #[test]
    fn elastic_forces_sum_to_zero() {
        let mut rnd = uniform(99);
        for correction in [true, false] {
            let mut s2 = block::<2>([20, 6, 1], 0.01, correction);
            let mut s3 = block::<3>([8, 6, 5], 0.01, correction);
            for x in s2.positions_mut() {
                *x += Vector3::new(rnd(), rnd(), 0.0) * 0.002;
            }
            for x in s3.positions_mut() {
                *x += Vector3::new(rnd(), rnd(), rnd()) * 0.002;
            }
            for f in [s2.elastic_forces(), s3.elastic_forces()] {
                let sum: Vector3<f64> = f.iter().sum();
                let abs: f64 = f.iter().map(|v| v.norm()).sum();
                eprintln!("|sum f| = {:.3e}, sum |f| = {abs:.3e}", sum.norm());
                assert!(sum.norm() < 1e-12 * abs, "{} vs {abs}", sum.norm());
            }
        }
    }

    /// The hourglass control (Ganzenmueller 2015) adds nothing under an affine map `x = A X + b` (the
    /// corrected `F` is `A` exactly, so `(F_i + F_j) X_ij = 2 x_ij`; checked in 2D), keeps the forces
    /// summing to zero for a random deformation (each pair's force is antisymmetric; 2D and 3D), and
    /// does act on that deformation.
    #[test]
    fn hourglass_control_is_affine_exact_and_conserves_momentum() {
        let mut rnd = uniform(7);
        let mut s2 = block::<2>([20, 6, 1], 0.01, true);
        let mut s3 = block::<3>([8, 6, 5], 0.01, true);
        s2.params.hourglass = 10.0;
        s3.params.hourglass = 10.0;
        let mut a = stretch(3);
        a[(0, 1)] = 0.02;
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.7).into_inner();
        for m in [r * a, r] {
            let mut m2 = m;
            m2[(2, 2)] = 1.0;
            m2[(0, 2)] = 0.0;
            m2[(1, 2)] = 0.0;
            m2[(2, 0)] = 0.0;
            m2[(2, 1)] = 0.0;
            let with = forces_after(&mut s2, m2);
            s2.params.hourglass = 0.0;
            let without = forces_after(&mut s2, m2);
            s2.params.hourglass = 10.0;
            let d: f64 = with
                .iter()
                .zip(&without)
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            let scale = max_norm(&without).max(max_norm(&forces_after(&mut s2, stretch(2))));
            assert!(
                d < 1e-9 * scale,
                "2D affine: hourglass adds {d:e} (scale {scale:e})"
            );
        }
        for x in s2.positions_mut() {
            *x += Vector3::new(rnd(), rnd(), 0.0) * 0.002;
        }
        for x in s3.positions_mut() {
            *x += Vector3::new(rnd(), rnd(), rnd()) * 0.002;
        }
        let (f2, f3) = (s2.elastic_forces(), s3.elastic_forces());
        for f in [&f2, &f3] {
            let sum: Vector3<f64> = f.iter().sum();
            let abs: f64 = f.iter().map(|v| v.norm()).sum();
            assert!(sum.norm() < 1e-12 * abs, "{} vs {abs}", sum.norm());
        }
        // ... and it does act on a non-affine deformation.
        s2.params.hourglass = 0.0;
        let plain = s2.elastic_forces();
        let d: f64 = f2
            .iter()
            .zip(&plain)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(d > 1e-2 * max_norm(&plain), "hourglass force {d:e}");
    }

    /// A uniform stretch `x = (I + e) X` gives the analytic stress `P = 2 G e + lambda tr(e) I` at every
    /// particle, boundary ones included (the corrected gradient makes `F` exact for linear fields), to
    /// 1e-9 relative; in 2D `e_zz = 0` and `P_zz = lambda tr(e)` (plane strain). Source: physics.md K-11.
    #[test]
    fn uniform_stretch_gives_analytic_stress() {
        let e2 = Matrix3::new(0.01, 0.002, 0.0, 0.002, -0.004, 0.0, 0.0, 0.0, 0.0);
        let e3 = Matrix3::new(
            0.01, 0.002, -0.001, 0.002, -0.004, 0.003, -0.001, 0.003, 0.005,
        );
        let mut s2 = block::<2>([20, 6, 1], 0.01, true);
        let mut s3 = block::<3>([8, 6, 5], 0.01, true);
        let check = |c: &[Corotated], e: &Matrix3<f64>, m: &Material| {
            let expect = 2.0 * m.shear_modulus * e + Matrix3::identity() * (m.lambda() * e.trace());
            let worst = c
                .iter()
                .map(|c| (c.stress - expect).abs().max())
                .fold(0.0, f64::max);
            eprintln!(
                "worst stress error {worst:.3e} Pa of {:.3e}",
                expect.abs().max()
            );
            assert!(worst < 1e-9 * expect.abs().max(), "{worst:e}");
        };
        forces_after(&mut s2, Matrix3::identity() + e2);
        check(s2.corotated(), &e2, &s2.params.material);
        forces_after(&mut s3, Matrix3::identity() + e3);
        check(s3.corotated(), &e3, &s3.params.material);
    }

    fn bits(v: &[Vector3<f64>]) -> Vec<u64> {
        v.iter()
            .flat_map(|x| x.iter().map(|c| c.to_bits()))
            .collect()
    }

    fn stress_bits<const D: usize>(s: &Solid<D>) -> Vec<u64> {
        s.corotated()
            .iter()
            .flat_map(|c| c.stress.iter().map(|v| v.to_bits()))
            .collect()
    }

    /// A solid restored from another's state has its stresses bit for bit, and steps on bit-identical
    /// to it (positions, velocities, accelerations, rotations, stresses, counters), in 2D and 3D, with
    /// an external force in play.
    fn check_restore_continues<const D: usize>(n: [usize; 3]) {
        let mut a = block::<D>(n, 0.01, true);
        let len = a.len();
        // A bending velocity field and a force on one particle, so that rotations and stresses develop.
        a.vel =
            a.x0.iter()
                .map(|x| Vector3::new(0.0, 2.0 * x[0], if D == 3 { -x[1] } else { 0.0 }))
                .collect();
        a.external_force_mut()[len - 1] = Vector3::new(1e-3, -2e-3, 0.0);
        a.clamped[0] = true;
        a.vel[0] = Vector3::zeros();
        a.compute_acceleration();
        let dt = 0.5 * a.stable_dt();
        for _ in 0..5 {
            a.step(dt);
        }
        let st = a.state();
        let mut b = Solid::<D>::restore(
            a.params.clone(),
            a.x0.clone(),
            a.clamped.clone(),
            st.clone(),
        )
        .unwrap();
        assert_eq!(b.state(), st);
        assert_eq!(
            stress_bits(&b),
            stress_bits(&a),
            "stress recomputed exactly"
        );
        assert_eq!(b.pr, a.pr);
        for _ in 0..5 {
            let (ua, ub) = (a.step(dt).u_max, b.step(dt).u_max);
            assert_eq!(ua.to_bits(), ub.to_bits());
        }
        assert_eq!(bits(&a.pos), bits(&b.pos));
        assert_eq!(bits(&a.vel), bits(&b.vel));
        assert_eq!(bits(&a.acc), bits(&b.acc));
        assert_eq!(stress_bits(&a), stress_bits(&b));
        assert_eq!(a.state(), b.state());
        // the 3D body iterates its rotations (the 2D one has them in closed form)
        assert_eq!(a.rotation_stats().max_iterations > 0, D == 3);
        // Wrong lengths are refused.
        let mut short = st;
        short.vel.pop();
        assert!(
            Solid::<D>::restore(a.params.clone(), a.x0.clone(), a.clamped.clone(), short).is_err()
        );
    }

    #[test]
    fn restore_continues_bit_identically() {
        check_restore_continues::<2>([20, 6, 1]);
        check_restore_continues::<3>([8, 6, 5]);
    }

    /// At rest the kernel-corrected `F` is the identity and nothing moves: the initial acceleration is
    /// zero to round-off.
    #[test]
    fn rest_is_equilibrium() {
        let s = block::<2>([20, 6, 1], 0.01, true);
        assert!(max_norm(s.accelerations()) < 1e-9);
        let s = block::<3>([8, 6, 5], 0.01, true);
        assert!(max_norm(s.accelerations()) < 1e-9);
    }
}
