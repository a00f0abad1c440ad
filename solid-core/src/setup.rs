//! From a case file to a checked solid, for every solid solver: load the shared header and `[solid]`
//! (the solver sections of other solvers left alone), check every key (all errors at once, each
//! located), fill defaults, and resolve what every solid needs: the material, gravity, the blocks'
//! lattice at `solid.dx` (an SPH solid's particles, a finite-element solid's interface points and probe
//! sites), clamped sites, initial velocities, probes with their analytic references and reference data.
//! A solver adds its own checks through [`SolverChecks`], reported with the others.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use spillway_infra::case::{self, CaseError, Checker};
use spillway_infra::io::reference::ReferenceSeries;

use crate::analytic::{
    clamped_gravity_deflection, first_mode_omega, gravity_deflection, mode_shape,
};
use crate::case::{
    AnalyticKind, BoxSpec, InitialVelocityKind, SolidCase, SolidProbeKind, SOLVER_SECTIONS,
};
use crate::material::Material;

/// An axis-aligned box in `f64`, as 3-vectors (z range unbounded in 2D).
#[derive(Clone, Copy, Debug)]
pub struct Box3 {
    /// Lower corner.
    pub min: Vector3<f64>,
    /// Upper corner.
    pub max: Vector3<f64>,
}

impl Box3 {
    /// Whether `x` lies inside, boundary included with tolerance `tol`.
    pub fn contains(&self, x: &Vector3<f64>, tol: f64) -> bool {
        (0..3).all(|d| x[d] >= self.min[d] - tol && x[d] <= self.max[d] + tol)
    }
}

/// What the analytic reference of a probe resolves to.
#[derive(Clone, Copy, Debug)]
pub enum ResolvedAnalytic {
    /// `u(t) = amplitude sin(omega t)`.
    FreeVibration {
        /// rad/s
        omega: f64,
        /// Signed amplitude `v0 / omega`, `v0` the probe particle's initial velocity component, m.
        amplitude: f64,
    },
    /// A constant (static) value, m.
    Static {
        /// The analytic value at the probe particle's reference position, m.
        value: f64,
    },
    /// Published periodic statistics (`[solid.probes.periodic]`).
    Periodic {
        /// Mean, SI.
        mean: f64,
        /// Amplitude, SI.
        amplitude: f64,
        /// Frequency, Hz, if given.
        frequency: Option<f64>,
        /// Start of the measured interval, s.
        from: f64,
    },
}

/// The probe's reference statistics of `[solid.probes.periodic]`, checked under `key`.
pub fn resolve_periodic(
    r: &crate::case::PeriodicReference,
    key: &str,
    ck: &mut Checker,
) -> Option<ResolvedAnalytic> {
    let mut ok = ck.positive(&format!("{key}.amplitude"), r.amplitude, "the probe's unit");
    if !r.mean.is_finite() {
        ck.error(&format!("{key}.mean"), "must be a finite number");
        ok = false;
    }
    if let Some(f) = r.frequency {
        ok &= ck.positive(&format!("{key}.frequency"), f, "Hz");
    }
    let from = r.from.unwrap_or(0.0);
    ok &= ck.non_negative(&format!("{key}.from"), from, "s");
    if r.source.trim().is_empty() {
        ck.error(
            &format!("{key}.source"),
            "must name where the numbers come from",
        );
        ok = false;
    }
    ok.then_some(ResolvedAnalytic::Periodic {
        mean: r.mean,
        amplitude: r.amplitude,
        frequency: r.frequency,
        from,
    })
}

/// A probe with its particle chosen.
#[derive(Clone, Debug)]
pub struct ResolvedProbe {
    /// Column name.
    pub name: String,
    /// What it measures.
    pub kind: SolidProbeKind,
    /// The particle sampled.
    pub particle: usize,
    /// Component sampled.
    pub component: usize,
    /// Analytic reference, if any.
    pub analytic: Option<ResolvedAnalytic>,
}

/// A checked `[solid]`, for dimension `D`: what every solid solver builds on.
#[derive(Debug)]
pub struct SolidBase<const D: usize> {
    /// The case with every default of the shared schema filled in (written out as `case.toml`).
    pub case: SolidCase,
    /// Folder of the case file.
    pub case_dir: PathBuf,
    /// The material, every modulus resolved.
    pub material: Material,
    /// Gravity, m/s^2 (z = 0 in 2D).
    pub gravity: Vector3<f64>,
    /// Solver sections the case gives that belong to other solvers (`solid.fem`), left alone.
    pub other_sections: Vec<String>,
    /// The blocks' lattice at `solid.dx` (z = 0 in 2D), block by block, x fastest.
    pub x0: Vec<Vector3<f64>>,
    /// Initial velocity at each lattice site (zero where clamped).
    pub vel: Vec<Vector3<f64>>,
    /// Whether each lattice site lies in a clamp box.
    pub clamped: Vec<bool>,
    /// Probes, each at its nearest lattice site.
    pub probes: Vec<ResolvedProbe>,
    /// Reference series of each probe (same order as the probes).
    pub references: Vec<Vec<ReferenceSeries>>,
    /// What each block's shape produced (printed by `check`).
    pub produced: Vec<spillway_geometry::Produced>,
    /// The blocks' shapes (a solver that fills them at another spacing).
    pub shapes: Vec<spillway_geometry::Shape>,
}

impl<const D: usize> SolidBase<D> {
    /// Logs the solver sections of other solvers the case gives, which `solver` leaves alone.
    pub fn note_other_sections(&self, solver: &str) {
        for s in &self.other_sections {
            let owner = SOLVER_SECTIONS
                .iter()
                .find(|(k, _)| format!("solid.{k}") == *s)
                .map_or("another solver", |(_, o)| *o);
            tracing::info!("[{s}] is {owner}'s; {solver} does not use it");
        }
    }

    /// The output folder `results/<name>` unless `out` is given.
    pub fn out_dir(&self, out: &Option<PathBuf>) -> PathBuf {
        out.clone()
            .unwrap_or_else(|| Path::new("results").join(&self.case.name))
    }
}

/// Something of either dimension (a checked case, a setup).
#[derive(Debug)]
pub enum AnyDim<A, B> {
    /// 2D
    D2(A),
    /// 3D
    D3(B),
}

/// A checked `[solid]` of either dimension.
pub type AnyBase = AnyDim<SolidBase<2>, SolidBase<3>>;

/// What the shared checks need to know of the solver reading the case.
#[derive(Clone, Copy, Debug)]
pub struct SolverInfo {
    /// The solver's name (`solid-solver`, `fem-solid`), for messages.
    pub name: &'static str,
    /// Its own sub-table of `[solid]` (a key of [`SOLVER_SECTIONS`]), if any.
    pub section: Option<&'static str>,
    /// Host memory per lattice site at `solid.dx`, bytes (2D, 3D), for the memory check before any site
    /// is made.
    pub bytes_per_site: [f64; 2],
    /// Whether the lattice is the body (an SPH solid's particles: a clamp box must hold a site), or
    /// only where the interface points and probes are taken from (a mesh's solver checks its clamps).
    pub lattice_is_body: bool,
}

/// A solver's own checks, run by [`prepare`] with the shared ones so that every problem is located and
/// reported at once.
pub trait SolverChecks {
    /// Reads the solver's own section (`spillway_infra::case::section`), right after the case is read.
    fn read_section(&mut self, _ck: &mut Checker) {}
    /// Checks the case (shared defaults filled) once its scalar keys are valid.
    fn check(&mut self, _case: &SolidCase, _material: &Material, _ck: &mut Checker) {}
}

/// A solver with no checks of its own.
pub struct NoChecks;
impl SolverChecks for NoChecks {}

/// The sections of a coupled case that belong to the fluid and the coupler: a solid participant reads
/// the shared header and `[solid]` only.
pub const OTHER_SECTIONS: &[&str] = &["fluid", "coupling", "fake_solid", "fake_fluid"];

/// Loads and checks `path` with `overrides` for `solver`, leaving the top-level keys in `ignore` (see
/// [`OTHER_SECTIONS`]) and every solver section to their owners; `extra` adds the solver's own checks.
pub fn prepare(
    path: &Path,
    overrides: &[String],
    ignore: &[&str],
    solver: &SolverInfo,
    extra: &mut dyn SolverChecks,
) -> Result<AnyBase, CaseError> {
    let sections: Vec<String> = SOLVER_SECTIONS
        .iter()
        .map(|(k, _)| format!("solid.{k}"))
        .collect();
    let mut all: Vec<&str> = ignore.to_vec();
    all.extend(sections.iter().map(String::as_str));
    let loaded = case::load_ignoring::<SolidCase>(path, overrides, &all)?;
    let mut ck = loaded.checker;
    let own = solver.section.map(|s| format!("solid.{s}"));
    let other_sections: Vec<String> = sections
        .iter()
        .filter(|s| Some(*s) != own.as_ref() && ck.tree().get(s).is_some())
        .cloned()
        .collect();
    extra.read_section(&mut ck);
    let mut c = loaded.case;
    let material = check_scalars(&c, &mut ck);
    let dim = c.dimension;
    if !ck.is_empty() || !(dim == 2 || dim == 3) {
        ck.finish()?;
        unreachable!("a bad dimension is recorded by check_scalars");
    }
    let material = material.expect("checked");
    c.fill_defaults();
    extra.check(&c, &material, &mut ck);
    let dir = loaded.dir;
    if dim == 2 {
        build::<2>(c, material, dir, solver, other_sections, ck).map(AnyBase::D2)
    } else {
        build::<3>(c, material, dir, solver, other_sections, ck).map(AnyBase::D3)
    }
}

fn check_scalars(c: &SolidCase, ck: &mut Checker) -> Option<Material> {
    c.check_header(ck);
    let s = &c.solid;
    ck.positive("solid.dx", s.dx, "m");
    let material = Material::check(s, "solid", ck);
    if s.plane.is_some() && c.dimension == 3 {
        ck.error(
            "solid.plane",
            "a 3D solid has no plane model (`plane` is for 2D: \"strain\" or \"stress\")",
        );
    }
    if let Some(v) = s.h_factor {
        ck.in_range("solid.h_factor", v, 0.5, 3.0, false);
    }
    if let Some(n) = &s.numerics {
        if let Some(v) = n.artificial_viscosity {
            ck.in_range("solid.numerics.artificial_viscosity", v, 0.0, 1.0, false);
        }
        if let Some(v) = n.cfl {
            if !(v > 0.0 && v <= 1.0) {
                ck.error("solid.numerics.cfl", format!("must lie in (0, 1], got {v}"));
            }
        }
        if n.max_iter == Some(0) {
            ck.error("solid.numerics.max_iter", "must be at least 1");
        }
        if let Some(v) = n.damping {
            ck.non_negative("solid.numerics.damping", v, "1/s");
        }
        if let Some(v) = n.hourglass {
            ck.in_range("solid.numerics.hourglass", v, 0.0, 1000.0, false);
        }
    }
    if s.blocks.is_empty() && !ck.has_error("solid.blocks") {
        ck.error("solid.blocks", "at least one solid block is needed");
    }
    material
}

/// Checks box `b` (at `key`) of a `D`-dimensional case; `None` (with the error recorded) if it is bad.
pub fn check_box<const D: usize>(ck: &mut Checker, key: &str, b: &BoxSpec) -> Option<Box3> {
    let a = ck.vector(&format!("{key}.min"), &b.min, D);
    let c = ck.vector(&format!("{key}.max"), &b.max, D);
    if !(a && c) {
        return None;
    }
    if let Some(d) = (0..D).find(|&d| b.min[d] >= b.max[d]) {
        ck.error(
            &format!("{key}.max"),
            format!(
                "must exceed `min` in every component; component {d}: min {} >= max {}",
                b.min[d], b.max[d]
            ),
        );
        return None;
    }
    let v = |x: &[f64], fill: f64| Vector3::from_fn(|d, _| if d < D { x[d] } else { fill });
    Some(Box3 {
        min: v(&b.min, f64::NEG_INFINITY),
        max: v(&b.max, f64::INFINITY),
    })
}

fn build<const D: usize>(
    c: SolidCase,
    material: Material,
    case_dir: PathBuf,
    solver: &SolverInfo,
    other_sections: Vec<String>,
    mut ck: Checker,
) -> Result<SolidBase<D>, CaseError> {
    let s = &c.solid;
    let dx = s.dx;
    let tol = 1e-6 * dx;

    // Shapes first: they read their files but make no particle.
    let mut shapes: Vec<(usize, spillway_geometry::Shape)> = Vec::new();
    for (i, b) in s.blocks.iter().enumerate() {
        let key = format!("solid.blocks[{i}]");
        if let Some(sh) = spillway_geometry::resolve(&mut ck, &key, b, D, &case_dir) {
            shapes.push((i, sh));
        }
    }
    // Size the case from its shapes before generating anything.
    let particles: f64 = shapes
        .iter()
        .map(|(_, sh)| spillway_geometry::estimate_fill(sh, dx))
        .sum();
    let item = spillway_infra::budget::Item {
        what: "solid particles",
        count: particles,
        bytes_each: solver.bytes_per_site[(D == 3) as usize],
    };
    if !spillway_infra::budget::check(&mut ck, "solid.dx", &[item]) {
        ck.finish()?;
        unreachable!("the budget check recorded its error");
    }

    let mut x0 = Vec::new();
    let mut produced = Vec::new();
    let mut filled: Vec<(usize, &spillway_geometry::Shape)> = Vec::new();
    for (i, sh) in &shapes {
        let key = format!("solid.blocks[{i}]");
        let pts = spillway_geometry::fill(sh, dx);
        if pts.is_empty() {
            ck.error(
                &key,
                format!(
                    "holds no particle at dx = {dx}: the shape must hold at least one lattice site \
                     (a box: every side at least dx)"
                ),
            );
        }
        for (j, o) in &filled {
            let overlap = match (sh.as_box(), o.as_box()) {
                (Some((a0, a1)), Some((b0, b1))) => {
                    (0..D).all(|d| a0[d] < b1[d] - tol && b0[d] < a1[d] - tol)
                }
                _ => pts.iter().any(|p| o.contains(*p)),
            };
            if overlap {
                ck.error(&key, format!("overlaps solid.blocks[{j}]"));
            }
        }
        produced.push(spillway_geometry::Produced {
            key,
            shape: sh.describe(),
            how: "filled".into(),
            count: pts.len(),
            measure: sh.measure(),
            cell: dx.powi(D as i32),
        });
        filled.push((*i, sh));
        x0.extend(pts.into_iter().map(Vector3::from));
    }
    let mut clamped = vec![false; x0.len()];
    for (i, b) in s.clamps.as_deref().unwrap_or_default().iter().enumerate() {
        let key = format!("solid.clamps[{i}]");
        let Some(bx) = check_box::<D>(&mut ck, &key, b) else {
            continue;
        };
        let mut any = false;
        for (x, f) in x0.iter().zip(clamped.iter_mut()) {
            if bx.contains(x, tol) {
                *f = true;
                any = true;
            }
        }
        if !any && !x0.is_empty() && solver.lattice_is_body {
            ck.error(&key, "holds no particle of the solid blocks");
        }
    }

    // Initial velocity.
    let mut vel = vec![Vector3::zeros(); x0.len()];
    if let Some(iv) = &s.initial_velocity {
        let key = "solid.initial_velocity";
        let mode_keys = [
            ("clamp_x", iv.clamp_x.is_some()),
            ("length", iv.length.is_some()),
            ("v_f", iv.v_f.is_some()),
        ];
        match iv.kind {
            InitialVelocityKind::Uniform => {
                for (k, given) in mode_keys.iter().chain([("k_l", iv.k_l.is_some())].iter()) {
                    if *given {
                        ck.error(
                            &format!("{key}.{k}"),
                            "applies to kind = \"cantilever-mode\" only",
                        );
                    }
                }
                match &iv.value {
                    None => ck.error(&format!("{key}.value"), "kind = \"uniform\" needs `value`"),
                    Some(v) => {
                        if ck.vector(&format!("{key}.value"), v, D) {
                            for (x, v) in x0.iter().zip(vel.iter_mut()) {
                                *v = initial_velocity_at(iv, &material, D, x);
                            }
                        }
                    }
                }
            }
            InitialVelocityKind::CantileverMode => {
                if iv.value.is_some() {
                    ck.error(
                        &format!("{key}.value"),
                        "applies to kind = \"uniform\" only",
                    );
                }
                for (k, given) in mode_keys {
                    if !given {
                        ck.error(
                            &format!("{key}.{k}"),
                            format!("kind = \"cantilever-mode\" needs `{k}`"),
                        );
                    }
                }
                if let Some(l) = iv.length {
                    ck.positive(&format!("{key}.length"), l, "m");
                }
                if let Some(v) = iv.v_f {
                    if !v.is_finite() {
                        ck.error(&format!("{key}.v_f"), "must be a finite number");
                    }
                }
                let k_l = iv.k_l.unwrap_or(crate::case::defaults::K_L);
                ck.positive(&format!("{key}.k_l"), k_l, "1");
                if let (Some(_), Some(l), Some(_)) = (iv.clamp_x, iv.length, iv.v_f) {
                    if l > 0.0 && k_l > 0.0 {
                        for (x, v) in x0.iter().zip(vel.iter_mut()) {
                            *v = initial_velocity_at(iv, &material, D, x);
                        }
                    }
                }
            }
        }
    }

    let g = c.gravity.as_ref().unwrap();
    let gravity = Vector3::from_fn(|d, _| if d < D { g[d] } else { 0.0 });

    // Probes.
    let mut probes = Vec::new();
    let mut references = Vec::new();
    let mut names: Vec<&str> = Vec::new();
    for (k, p) in s.probes.as_deref().unwrap_or_default().iter().enumerate() {
        let key = format!("solid.probes[{k}]");
        if p.name.trim().is_empty() || p.name.contains(',') {
            ck.error(
                &format!("{key}.name"),
                "must be non-empty and hold no comma",
            );
        } else if names.contains(&p.name.as_str()) {
            ck.error(
                &format!("{key}.name"),
                format!("`{}` is used twice", p.name),
            );
        }
        names.push(&p.name);
        let component = p.component.index();
        if component >= D {
            ck.error(
                &format!("{key}.component"),
                format!("a {D}D case has no component {:?}", p.component),
            );
        }
        let mut particle = 0;
        if ck.vector(&format!("{key}.point"), &p.point, D) && !x0.is_empty() {
            let pt = Vector3::from_fn(|d, _| if d < D { p.point[d] } else { 0.0 });
            let mut best = f64::INFINITY;
            for (i, x) in x0.iter().enumerate() {
                let d = (x - pt).norm();
                if d < best - 1e-12 * dx {
                    best = d;
                    particle = i;
                }
            }
        }
        let mut analytic = None;
        if let Some(a) = &p.analytic {
            let akey = format!("{key}.analytic");
            let ok = ck.positive(&format!("{akey}.length"), a.length, "m")
                & ck.positive(&format!("{akey}.thickness"), a.thickness, "m");
            if ok && component < D && !x0.is_empty() {
                if p.kind != SolidProbeKind::Displacement {
                    let what = if a.kind == AnalyticKind::FreeVibration {
                        "free-vibration compares a displacement probe"
                    } else {
                        "a static gravity reference compares a displacement probe"
                    };
                    ck.error(&format!("{akey}.kind"), what);
                }
                analytic = Some(resolve_analytic(
                    a,
                    &material,
                    &gravity,
                    component,
                    &x0[particle],
                    vel[particle][component],
                ));
            }
        }
        if let Some(r) = &p.periodic {
            let pkey = format!("{key}.periodic");
            if p.analytic.is_some() {
                ck.error(&pkey, "give either `analytic` or `periodic`, not both");
            } else {
                analytic = resolve_periodic(r, &pkey, &mut ck);
            }
        }
        let mut series = Vec::new();
        for (r, spec) in p
            .references
            .as_deref()
            .unwrap_or_default()
            .iter()
            .enumerate()
        {
            match ReferenceSeries::load(spec, &case_dir) {
                Ok(s) => series.push(s),
                Err(e) => ck.error(&format!("{key}.references[{r}].file"), e),
            }
        }
        references.push(series);
        probes.push(ResolvedProbe {
            name: p.name.clone(),
            kind: p.kind,
            particle,
            component,
            analytic,
        });
    }
    ck.finish()?;
    Ok(SolidBase {
        case: c,
        case_dir,
        material,
        gravity,
        other_sections,
        x0,
        vel,
        clamped,
        probes,
        references,
        produced,
        shapes: shapes.into_iter().map(|(_, s)| s).collect(),
    })
}

/// The velocity `[solid.initial_velocity]` (checked) gives a point at reference position `x` that is not
/// clamped: `value` (uniform), or the cantilever mode `v_y = V_f c0 f(x - clamp_x)/f(L)`, zero for
/// `x <= clamp_x`.
pub fn initial_velocity_at(
    iv: &crate::case::InitialVelocity,
    material: &Material,
    dim: usize,
    x: &Vector3<f64>,
) -> Vector3<f64> {
    match iv.kind {
        InitialVelocityKind::Uniform => {
            let v = iv.value.as_deref().unwrap_or_default();
            Vector3::from_fn(|d, _| {
                if d < dim {
                    v.get(d).copied().unwrap_or(0.0)
                } else {
                    0.0
                }
            })
        }
        InitialVelocityKind::CantileverMode => {
            let (x_c, l, v_f) = (
                iv.clamp_x.unwrap_or(0.0),
                iv.length.unwrap_or(0.0),
                iv.v_f.unwrap_or(0.0),
            );
            let k_l = iv.k_l.unwrap_or(crate::case::defaults::K_L);
            let mut v = Vector3::zeros();
            let s = x[0] - x_c;
            if s > 0.0 && l > 0.0 {
                let c0 = material.bulk_sound_speed();
                v[1] = v_f * c0 * mode_shape(s, l, k_l) / mode_shape(l, l, k_l);
            }
            v
        }
    }
}

/// The analytic reference `a` of a displacement probe sampled at reference position `x` (component
/// `component`, initial velocity component `v0` there), for the case's `gravity`.
pub fn resolve_analytic(
    a: &crate::case::Analytic,
    material: &Material,
    gravity: &Vector3<f64>,
    component: usize,
    x: &Vector3<f64>,
    v0: f64,
) -> ResolvedAnalytic {
    match a.kind {
        AnalyticKind::FreeVibration => {
            let omega = first_mode_omega(material, a.length, a.thickness);
            ResolvedAnalytic::FreeVibration {
                omega,
                amplitude: v0 / omega,
            }
        }
        AnalyticKind::CantileverGravity | AnalyticKind::ClampedGravity => {
            let gv = gravity[component];
            let s = x[0] - a.clamp_x.unwrap_or(0.0);
            let deflection = if a.kind == AnalyticKind::CantileverGravity {
                gravity_deflection
            } else {
                clamped_gravity_deflection
            };
            ResolvedAnalytic::Static {
                value: gv.signum()
                    * deflection(
                        material,
                        gv.abs(),
                        a.length,
                        a.thickness,
                        s.clamp(0.0, a.length),
                    ),
            }
        }
    }
}
