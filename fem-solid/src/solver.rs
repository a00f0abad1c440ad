//! The finite-element solid: total-Lagrangian elasticity on the mesh, implicit Newmark time stepping,
//! Newton iterations on the sparse tangent, factorized by faer's sparse LU (the symbolic factorization
//! is computed once, from the mesh's pattern, and reused by every step).
//!
//! Unknowns are the free nodes' displacements `u` (clamped nodes are held at their reference position,
//! Dirichlet conditions eliminated from the system). Step `n -> n+1` (Newmark, `beta`, `gamma`):
//! `a_{n+1} = (u_{n+1} - u_n - dt v_n) / (beta dt^2) - (1/(2 beta) - 1) a_n`,
//! `v_{n+1} = v_n + dt ((1 - gamma) a_n + gamma a_{n+1})`, and `u_{n+1}` solves
//! `r(u) = M a_{n+1} + c M v_{n+1} + f_int(u) - f_gravity - f_point = 0`, `M` the consistent mass
//! matrix, `c` the mass-proportional damping, `f_point` the forces at nodes (a coupled run's fluid
//! forces). Newton: `(K_T + (1/(beta dt^2) + c gamma/(beta dt)) M) du = -r` from the predictor
//! `u_n + dt v_n + dt^2 a_n / 2`, until `max |du| <= newton_tolerance * h_min`.

use anyhow::{anyhow, bail};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::MatMut;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::constitutive::{cauchy, Law};
use crate::mesh::Mesh;

const NONE: usize = usize::MAX;

/// Elements from which assembly runs on rayon's threads.
const PARALLEL_FROM: usize = 256;

/// Physical and numerical parameters.
#[derive(Clone, Debug)]
pub struct FemParams {
    /// The constitutive law with its Lame parameters.
    pub law: Law,
    /// Density, kg/m^3.
    pub density: f64,
    /// Gravity (z = 0 in 2D), m/s^2.
    pub gravity: Vector3<f64>,
    /// Mass-proportional damping `c`, 1/s.
    pub damping: f64,
    /// Newmark beta.
    pub beta: f64,
    /// Newmark gamma.
    pub gamma: f64,
    /// Newton tolerance relative to the smallest element side.
    pub newton_tolerance: f64,
    /// Most Newton iterations per step.
    pub max_newton_iterations: u32,
}

/// Per element: the shape functions and their reference-configuration gradients at the Gauss points.
#[derive(Clone, Debug)]
struct Geometry {
    /// `N_a` at Gauss point g: `shape[g * nen + a]`.
    shape: Vec<f64>,
    /// `dN_a/dX` at Gauss point g: `grad[g * nen + a]`.
    grad: Vec<[f64; 3]>,
    /// Weight times Jacobian determinant at each Gauss point, m^dim.
    wdet: Vec<f64>,
}

/// What a step did.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepStats {
    /// Newton iterations (each one assembly and one LU factorization).
    pub newton_iterations: u32,
    /// The last correction, relative to the smallest element side.
    pub last_correction: f64,
}

/// The solid's state, for checkpoints and the implicit coupling's window restores.
#[derive(Clone, Debug, PartialEq)]
pub struct FemState {
    /// Displacements, `node * dim + d`.
    pub u: Vec<f64>,
    /// Velocities.
    pub v: Vec<f64>,
    /// Accelerations.
    pub a: Vec<f64>,
}

/// The finite-element solid.
pub struct FemSolid {
    mesh: Mesh,
    params: FemParams,
    dim: usize,
    /// Full dof (`node * dim + d`) to free dof, or NONE.
    dof: Vec<usize>,
    nfree: usize,
    geo: Vec<Geometry>,
    pattern: SymbolicSparseColMat<usize>,
    symbolic: SymbolicLu<usize>,
    /// Per element, local (row, col) of its `(nen dim)^2` matrix to the value index, or NONE.
    emap: Vec<Vec<usize>>,
    mass: Vec<f64>,
    /// The mass matrix's non-zeros: (row, column, value) over free dofs.
    mass_nz: Vec<(u32, u32, f64)>,
    state: FemState,
    f_gravity: Vec<f64>,
    f_point: Vec<f64>,
    h_min: f64,
    /// The last factorization of the effective tangent and the mass shift it was made with.
    lu: Option<(Lu<usize, f64>, f64)>,
    /// The displacements the last factorization's tangent was assembled at (for checkpoints).
    lu_u: Vec<f64>,
    /// Factorizations made.
    pub factorizations: u64,
    /// Totals for the summary.
    pub newton_total: u64,
    /// Largest Newton iteration count of a step.
    pub newton_max: u32,
}

impl FemSolid {
    /// The solid on `mesh`, at rest in its reference configuration with nodal velocities `v0` (`node *
    /// dim + d`; clamped nodes are set to rest), its initial acceleration from `M a0 = f_gravity -
    /// c M v0`.
    pub fn new(mesh: Mesh, params: FemParams, v0: Vec<f64>) -> anyhow::Result<Self> {
        let dim = mesh.dim;
        let nn = mesh.nodes.len();
        let mut dof = vec![NONE; nn * dim];
        let mut nfree = 0;
        for n in 0..nn {
            if !mesh.fixed[n] {
                for d in 0..dim {
                    dof[n * dim + d] = nfree;
                    nfree += 1;
                }
            }
        }
        if nfree == 0 {
            bail!("every node of the mesh is clamped: nothing can move");
        }
        let re = &mesh.re;
        let nen = re.nodes;
        let geo: Vec<Geometry> = (0..mesh.elements.len())
            .map(|e| {
                let mut shape = Vec::with_capacity(re.gauss.len() * nen);
                let mut grad = Vec::with_capacity(re.gauss.len() * nen);
                let mut wdet = Vec::with_capacity(re.gauss.len());
                for (xi, w) in &re.gauss {
                    shape.extend(re.shape(xi));
                    let (g, det) = mesh.gradients(e, xi);
                    grad.extend(g);
                    wdet.push(w * det);
                }
                Geometry { shape, grad, wdet }
            })
            .collect();
        // Pattern over free dofs: rows of each column, sorted.
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); nfree];
        let edofs = |e: &crate::mesh::Element| -> Vec<usize> {
            e.nodes
                .iter()
                .flat_map(|&n| (0..dim).map(move |d| n as usize * dim + d))
                .collect()
        };
        for e in &mesh.elements {
            let ed = edofs(e);
            for &c in &ed {
                if dof[c] == NONE {
                    continue;
                }
                for &r in &ed {
                    if dof[r] != NONE {
                        cols[dof[c]].push(dof[r]);
                    }
                }
            }
        }
        let mut col_ptr = vec![0usize; nfree + 1];
        let mut row_idx = Vec::new();
        for (c, rows) in cols.iter_mut().enumerate() {
            rows.sort_unstable();
            rows.dedup();
            row_idx.extend_from_slice(rows);
            col_ptr[c + 1] = row_idx.len();
        }
        let emap: Vec<Vec<usize>> = mesh
            .elements
            .iter()
            .map(|e| {
                let ed = edofs(e);
                let m = ed.len();
                let mut map = vec![NONE; m * m];
                for (lc, &c) in ed.iter().enumerate() {
                    let Some(fc) = Some(dof[c]).filter(|&x| x != NONE) else {
                        continue;
                    };
                    let rows = &row_idx[col_ptr[fc]..col_ptr[fc + 1]];
                    for (lr, &r) in ed.iter().enumerate() {
                        if dof[r] == NONE {
                            continue;
                        }
                        let k = rows.binary_search(&dof[r]).expect("in the pattern");
                        map[lr * m + lc] = col_ptr[fc] + k;
                    }
                }
                map
            })
            .collect();
        let pattern = SymbolicSparseColMat::new_checked(nfree, nfree, col_ptr, None, row_idx);
        let symbolic = SymbolicLu::try_new(pattern.as_ref())
            .map_err(|e| anyhow!("symbolic LU factorization failed: {e:?}"))?;
        let h_min = mesh.min_size();
        let mut s = Self {
            dim,
            dof,
            nfree,
            geo,
            pattern,
            symbolic,
            emap,
            mass: Vec::new(),
            mass_nz: Vec::new(),
            state: FemState {
                u: vec![0.0; nn * dim],
                v: v0,
                a: vec![0.0; nn * dim],
            },
            f_gravity: vec![0.0; nn * dim],
            f_point: vec![0.0; nn * dim],
            h_min,
            lu: None,
            lu_u: Vec::new(),
            factorizations: 0,
            newton_total: 0,
            newton_max: 0,
            mesh,
            params,
        };
        s.assemble_mass_and_gravity();
        for (k, &f) in s.dof.iter().enumerate() {
            if f == NONE {
                s.state.v[k] = 0.0;
            }
        }
        s.initial_acceleration()?;
        Ok(s)
    }

    fn assemble_mass_and_gravity(&mut self) {
        let dim = self.dim;
        let nen = self.mesh.re.nodes;
        let rho = self.params.density;
        let mut mass = vec![0.0; self.pattern.row_idx().len()];
        for (e, el) in self.mesh.elements.iter().enumerate() {
            let g = &self.geo[e];
            let m = nen * dim;
            for (gp, w) in g.wdet.iter().enumerate() {
                let n = &g.shape[gp * nen..(gp + 1) * nen];
                for a in 0..nen {
                    for d in 0..dim {
                        self.f_gravity[el.nodes[a] as usize * dim + d] +=
                            rho * n[a] * self.params.gravity[d] * w;
                    }
                    for b in 0..nen {
                        let v = rho * n[a] * n[b] * w;
                        for d in 0..dim {
                            let k = self.emap[e][(a * dim + d) * m + b * dim + d];
                            if k != NONE {
                                mass[k] += v;
                            }
                        }
                    }
                }
            }
        }
        let (cp, ri) = (self.pattern.col_ptr(), self.pattern.row_idx());
        self.mass_nz = (0..self.nfree)
            .flat_map(|c| (cp[c]..cp[c + 1]).map(move |p| (c, p)))
            .filter(|&(_, p)| mass[p] != 0.0)
            .map(|(c, p)| (ri[p] as u32, c as u32, mass[p]))
            .collect();
        self.mass = mass;
    }

    /// `y = M x` on free dofs (`x` full length, `y` over the free dofs), over the mass matrix's
    /// non-zeros only (the tangent's pattern also couples components, which the mass never does).
    fn mass_times(&self, x: &[f64]) -> Vec<f64> {
        let free = self.free_values(x);
        let mut y = vec![0.0; self.nfree];
        for &(r, c, v) in &self.mass_nz {
            y[r as usize] += v * free[c as usize];
        }
        y
    }

    fn free_values(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.nfree];
        for (k, &f) in self.dof.iter().enumerate() {
            if f != NONE {
                out[f] = x[k];
            }
        }
        out
    }

    fn factor(&self, values: &[f64]) -> anyhow::Result<Lu<usize, f64>> {
        let mat = SparseColMatRef::new(self.pattern.as_ref(), values);
        Lu::try_new_with_symbolic(self.symbolic.clone(), mat)
            .map_err(|e| anyhow!("sparse LU factorization failed: {e:?}"))
    }

    fn solve_with(lu: &Lu<usize, f64>, rhs: &mut [f64]) -> anyhow::Result<()> {
        let n = rhs.len();
        lu.solve_in_place(MatMut::from_column_major_slice_mut(rhs, n, 1));
        if rhs.iter().any(|x| !x.is_finite()) {
            bail!("the tangent is singular (a solve gave non-finite values)");
        }
        Ok(())
    }

    fn solve(&self, values: &[f64], rhs: &mut [f64]) -> anyhow::Result<()> {
        let lu = self.factor(values)?;
        Self::solve_with(&lu, rhs)
    }

    /// Solves `M a = f_gravity + f_point - f_int(u) - c M v` for the current state.
    pub fn initial_acceleration(&mut self) -> anyhow::Result<()> {
        let (fint, _) = self.assemble(&self.state.u, false);
        let mv = self.mass_times(&self.state.v);
        let mut rhs = vec![0.0; self.nfree];
        for (k, &f) in self.dof.iter().enumerate() {
            if f != NONE {
                rhs[f] =
                    self.f_gravity[k] + self.f_point[k] - fint[k] - self.params.damping * mv[f];
            }
        }
        let mass = self.mass.clone();
        self.solve(&mass, &mut rhs)?;
        for (k, &f) in self.dof.iter().enumerate() {
            self.state.a[k] = if f == NONE { 0.0 } else { rhs[f] };
        }
        Ok(())
    }

    /// Internal force (full length) and, with `tangent`, the tangent's values on the pattern.
    fn assemble(&self, u: &[f64], tangent: bool) -> (Vec<f64>, Vec<f64>) {
        let dim = self.dim;
        let nen = self.mesh.re.nodes;
        let m = nen * dim;
        let law = self.params.law;
        let element = |(e, el): (usize, &crate::mesh::Element)| {
            let g = &self.geo[e];
            let mut fe = vec![0.0; m];
            let mut ke = if tangent {
                vec![0.0; m * m]
            } else {
                Vec::new()
            };
            let mut ag = vec![[0.0f64; 27]; nen];
            for (gp, w) in g.wdet.iter().enumerate() {
                let gr = &g.grad[gp * nen..(gp + 1) * nen];
                let mut f = Matrix3::identity();
                for a in 0..nen {
                    let n = el.nodes[a] as usize;
                    for i in 0..dim {
                        let ui = u[n * dim + i];
                        for jj in 0..dim {
                            f[(i, jj)] += ui * gr[a][jj];
                        }
                    }
                }
                let (p, at) = if tangent {
                    law.stress_tangent(&f, dim)
                } else {
                    (law.stress(&f, dim), [0.0; 81])
                };
                for a in 0..nen {
                    for i in 0..dim {
                        let mut s = 0.0;
                        for jj in 0..dim {
                            s += p[(i, jj)] * gr[a][jj];
                        }
                        fe[a * dim + i] += s * w;
                    }
                }
                if tangent {
                    // ag[b][(3 i + J) * 3 + k] = sum_L A_iJkL dN_b/dX_L
                    for b in 0..nen {
                        for i in 0..dim {
                            for jj in 0..dim {
                                for k in 0..dim {
                                    let mut s = 0.0;
                                    for ll in 0..dim {
                                        s += at[(3 * i + jj) * 9 + 3 * k + ll] * gr[b][ll];
                                    }
                                    ag[b][(3 * i + jj) * 3 + k] = s;
                                }
                            }
                        }
                    }
                    for a in 0..nen {
                        for b in 0..nen {
                            for i in 0..dim {
                                for k in 0..dim {
                                    let mut s = 0.0;
                                    for jj in 0..dim {
                                        s += gr[a][jj] * ag[b][(3 * i + jj) * 3 + k];
                                    }
                                    ke[(a * dim + i) * m + b * dim + k] += s * w;
                                }
                            }
                        }
                    }
                }
            }
            (fe, ke)
        };
        // Threads pay off from a few hundred elements on (below, rayon's overhead dominates).
        let local: Vec<(Vec<f64>, Vec<f64>)> = if self.mesh.elements.len() >= PARALLEL_FROM {
            self.mesh
                .elements
                .par_iter()
                .enumerate()
                .map(element)
                .collect()
        } else {
            self.mesh.elements.iter().enumerate().map(element).collect()
        };
        let mut fint = vec![0.0; u.len()];
        let mut kv = if tangent {
            vec![0.0; self.pattern.row_idx().len()]
        } else {
            Vec::new()
        };
        for (e, (fe, ke)) in local.iter().enumerate() {
            let el = &self.mesh.elements[e];
            for a in 0..nen {
                for i in 0..dim {
                    fint[el.nodes[a] as usize * dim + i] += fe[a * dim + i];
                }
            }
            if tangent {
                for (x, &k) in self.emap[e].iter().enumerate() {
                    if k != NONE {
                        kv[k] += ke[x];
                    }
                }
            }
        }
        (fint, kv)
    }

    /// One Newmark step of `dt` with the current point forces.
    pub fn step(&mut self, dt: f64) -> anyhow::Result<StepStats> {
        let (beta, gamma) = (self.params.beta, self.params.gamma);
        let c = self.params.damping;
        let n = self.state.u.len();
        let (un, vn, an) = (
            self.state.u.clone(),
            self.state.v.clone(),
            self.state.a.clone(),
        );
        let mut u: Vec<f64> = (0..n)
            .map(|k| {
                if self.dof[k] == NONE {
                    0.0
                } else {
                    un[k] + dt * vn[k] + 0.5 * dt * dt * an[k]
                }
            })
            .collect();
        let kin = 1.0 / (beta * dt * dt);
        let shift = kin + c * gamma / (beta * dt);
        let acc =
            |u: &[f64], k: usize| kin * (u[k] - un[k] - dt * vn[k]) - (0.5 / beta - 1.0) * an[k];
        let mut stats = StepStats::default();
        // Modified Newton: the factorization of the last step is reused while it converges fast (a
        // correction at most a fifth of the previous one); otherwise, or for another step length, the
        // tangent is assembled at the current iterate and factorized afresh.
        let mut fresh = !matches!(&self.lu, Some((_, s)) if *s == shift);
        let mut prev = f64::INFINITY;
        loop {
            let a_new: Vec<f64> = (0..n).map(|k| acc(&u, k)).collect();
            let v_new: Vec<f64> = (0..n)
                .map(|k| vn[k] + dt * ((1.0 - gamma) * an[k] + gamma * a_new[k]))
                .collect();
            let (fint, kv) = self.assemble(&u, fresh);
            // M a + c M v in one product
            let av: Vec<f64> = a_new.iter().zip(&v_new).map(|(a, v)| a + c * v).collect();
            let mav = self.mass_times(&av);
            let mut r = vec![0.0; self.nfree];
            for (k, &f) in self.dof.iter().enumerate() {
                if f != NONE {
                    r[f] = -(mav[f] + fint[k] - self.f_gravity[k] - self.f_point[k]);
                }
            }
            if fresh {
                let vals: Vec<f64> = kv
                    .iter()
                    .zip(&self.mass)
                    .map(|(k, m)| k + shift * m)
                    .collect();
                self.lu = Some((self.factor(&vals)?, shift));
                self.lu_u = u.clone();
                self.factorizations += 1;
            }
            let (lu, _) = self.lu.as_ref().expect("factorized");
            Self::solve_with(lu, &mut r)?;
            let mut big = 0.0f64;
            for (k, &f) in self.dof.iter().enumerate() {
                if f != NONE {
                    u[k] += r[f];
                    big = big.max(r[f].abs());
                }
            }
            stats.newton_iterations += 1;
            stats.last_correction = big / self.h_min;
            if stats.last_correction <= self.params.newton_tolerance {
                break;
            }
            if stats.newton_iterations >= self.params.max_newton_iterations {
                bail!(
                    "Newton did not converge in {} iterations (last correction {:.3e} of the element size, tolerance {:.1e}); shorten the step",
                    stats.newton_iterations,
                    stats.last_correction,
                    self.params.newton_tolerance
                );
            }
            fresh = big > 0.2 * prev;
            prev = big;
        }
        for k in 0..n {
            if self.dof[k] == NONE {
                continue;
            }
            let a = acc(&u, k);
            self.state.v[k] = vn[k] + dt * ((1.0 - gamma) * an[k] + gamma * a);
            self.state.a[k] = a;
            self.state.u[k] = u[k];
        }
        self.newton_total += stats.newton_iterations as u64;
        self.newton_max = self.newton_max.max(stats.newton_iterations);
        Ok(stats)
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The parameters.
    pub fn params(&self) -> &FemParams {
        &self.params
    }

    /// The state.
    pub fn state(&self) -> &FemState {
        &self.state
    }

    /// Replaces the state (a restart or a window restore); lengths must match.
    pub fn set_state(&mut self, s: FemState) -> anyhow::Result<()> {
        let n = self.state.u.len();
        if s.u.len() != n || s.v.len() != n || s.a.len() != n {
            bail!("a state of {} values for a mesh of {n} dofs", s.u.len());
        }
        self.state = s;
        Ok(())
    }

    /// The displacements and mass shift of the factorization the next step starts from, if any.
    pub fn factorization_point(&self) -> (Option<Vec<f64>>, Option<f64>) {
        match &self.lu {
            Some((_, s)) => (Some(self.lu_u.clone()), Some(*s)),
            None => (None, None),
        }
    }

    /// Makes the factorization of the tangent at `u` with mass shift `shift` the current one (a
    /// restart's: the same matrix, so the same iterations, as the run that wrote the checkpoint).
    pub fn refactorize_at(&mut self, u: &[f64], shift: f64) -> anyhow::Result<()> {
        if u.len() != self.state.u.len() {
            bail!(
                "a factorization point of {} values for {} dofs",
                u.len(),
                self.state.u.len()
            );
        }
        let (_, kv) = self.assemble(u, true);
        let vals: Vec<f64> = kv
            .iter()
            .zip(&self.mass)
            .map(|(k, m)| k + shift * m)
            .collect();
        self.lu = Some((self.factor(&vals)?, shift));
        self.lu_u = u.to_vec();
        Ok(())
    }

    /// Point forces at the nodes (full length), N.
    pub fn point_forces(&self) -> &[f64] {
        &self.f_point
    }

    /// Point forces at the nodes (full length), N.
    pub fn point_forces_mut(&mut self) -> &mut [f64] {
        &mut self.f_point
    }

    /// Degrees of freedom left free.
    pub fn free_dofs(&self) -> usize {
        self.nfree
    }

    /// Non-zeros of the tangent.
    pub fn nonzeros(&self) -> usize {
        self.pattern.row_idx().len()
    }

    /// Smallest element side, m.
    pub fn h_min(&self) -> f64 {
        self.h_min
    }

    /// Kinetic energy `v^T M v / 2`, J (per metre of depth in 2D).
    pub fn kinetic_energy(&self) -> f64 {
        let mv = self.mass_times(&self.state.v);
        let v = self.free_values(&self.state.v);
        0.5 * v.iter().zip(&mv).map(|(a, b)| a * b).sum::<f64>()
    }

    /// Total mass (the consistent mass matrix's sum over one component), kg.
    pub fn total_mass(&self) -> f64 {
        let vol: f64 = self.geo.iter().flat_map(|g| g.wdet.iter()).sum();
        vol * self.params.density
    }

    /// Largest nodal speed, m/s.
    pub fn u_max(&self) -> f64 {
        let d = self.dim;
        self.state
            .v
            .chunks(d)
            .map(|c| c.iter().map(|x| x * x).sum::<f64>().sqrt())
            .fold(0.0, f64::max)
    }

    /// Displacement of node `n`.
    pub fn node_displacement(&self, n: usize) -> Vector3<f64> {
        Vector3::from_fn(|d, _| {
            if d < self.dim {
                self.state.u[n * self.dim + d]
            } else {
                0.0
            }
        })
    }

    /// Interpolates the full field `f` (`node * dim + d`) in element `e` at reference point `xi`.
    pub fn interpolate(&self, f: &[f64], e: usize, shape: &[f64]) -> Vector3<f64> {
        let el = &self.mesh.elements[e];
        let mut out = Vector3::zeros();
        for (a, s) in shape.iter().enumerate() {
            let n = el.nodes[a] as usize;
            for d in 0..self.dim {
                out[d] += s * f[n * self.dim + d];
            }
        }
        out
    }

    /// Cauchy stress in element `e` at reference point `xi`.
    pub fn cauchy_at(&self, e: usize, xi: &[f64; 3]) -> Matrix3<f64> {
        let el = &self.mesh.elements[e];
        let (g, _) = self.mesh.gradients(e, xi);
        let mut f = Matrix3::identity();
        for (a, ga) in g.iter().enumerate() {
            let n = el.nodes[a] as usize;
            for i in 0..self.dim {
                for jj in 0..self.dim {
                    f[(i, jj)] += self.state.u[n * self.dim + i] * ga[jj];
                }
            }
        }
        let p = self.params.law.stress(&f, self.dim);
        cauchy(&p, &f)
    }
}
