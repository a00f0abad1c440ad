//! From a case file to a ready run: load, check every key (all errors at once, each located), fill
//! defaults, generate the particles and resolve parameters and probes.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use sph_core::case::{self, CaseError, Checker};
use sph_core::io::reference::ReferenceSeries;
use sph_core::kernel::Kernel;
use sph_core::Real;

use crate::analytic::{
    clamped_gravity_deflection, first_mode_omega, gravity_deflection, mode_shape,
};
use crate::case::{AnalyticKind, BoxSpec, InitialVelocityKind, SolidCase, SolidProbeKind};
use crate::material::Material;
use crate::solver::{Solid, SolidParams};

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

impl ResolvedProbe {
    /// The probe's value for `solid`'s current state.
    pub fn sample<const D: usize>(&self, solid: &Solid<D>) -> f64 {
        let i = self.particle;
        match self.kind {
            SolidProbeKind::Displacement => {
                solid.positions()[i][self.component]
                    - solid.reference_positions()[i][self.component]
            }
            SolidProbeKind::Velocity => solid.velocities()[i][self.component],
        }
    }
}

/// A checked case with its particles, for dimension `D`.
#[derive(Debug)]
pub struct Setup<const D: usize> {
    /// The case with every default filled in (written out as `case.toml`).
    pub case: SolidCase,
    /// Folder of the case file.
    pub case_dir: PathBuf,
    /// Resolved parameters.
    pub params: SolidParams,
    /// Reference positions (z = 0 in 2D).
    pub x0: Vec<Vector3<f64>>,
    /// Initial velocities.
    pub vel: Vec<Vector3<f64>>,
    /// Clamped flags.
    pub clamped: Vec<bool>,
    /// Probes.
    pub probes: Vec<ResolvedProbe>,
    /// Reference series of each probe (same order as the probes).
    pub references: Vec<Vec<ReferenceSeries>>,
}

impl<const D: usize> Setup<D> {
    /// Builds the solver for this setup.
    pub fn solid(&self) -> Solid<D> {
        Solid::new(
            self.params.clone(),
            self.x0.clone(),
            self.vel.clone(),
            self.clamped.clone(),
        )
    }
}

/// A setup of either dimension.
#[derive(Debug)]
pub enum AnySetup {
    /// 2D
    D2(Setup<2>),
    /// 3D
    D3(Setup<3>),
}

/// Loads and checks `path` with `overrides`, and builds the particles.
pub fn prepare(path: &Path, overrides: &[String]) -> Result<AnySetup, CaseError> {
    prepare_ignoring(path, overrides, &[])
}

/// The sections of a coupled case that belong to the fluid and the coupler: a solid participant reads
/// the shared header and `[solid]` only.
pub const OTHER_SECTIONS: &[&str] = &["fluid", "coupling", "fake_solid", "fake_fluid"];

/// As [`prepare`], ignoring the top-level keys in `ignore` (see [`OTHER_SECTIONS`]).
pub fn prepare_ignoring(
    path: &Path,
    overrides: &[String],
    ignore: &[&str],
) -> Result<AnySetup, CaseError> {
    prepare_with(path, overrides, ignore, &mut |_, _, _| {})
}

/// As [`prepare_ignoring`], with `extra` run on the case (defaults filled), its material and the
/// checker once the scalar keys are valid, so that another solid solver reading the same `[solid]`
/// (`fem-solid`) reports its own problems with the others, located, all at once.
pub fn prepare_with(
    path: &Path,
    overrides: &[String],
    ignore: &[&str],
    extra: &mut dyn FnMut(&SolidCase, &Material, &mut Checker),
) -> Result<AnySetup, CaseError> {
    let loaded = case::load_ignoring::<SolidCase>(path, overrides, ignore)?;
    let mut ck = loaded.checker;
    let mut c = loaded.case;
    let material = check_scalars(&c, &mut ck);
    let dim = c.dimension;
    if !ck.is_empty() || !(dim == 2 || dim == 3) {
        ck.finish()?;
        unreachable!("a bad dimension is recorded by check_scalars");
    }
    let material = material.expect("checked");
    c.fill_defaults();
    extra(&c, &material, &mut ck);
    let dir = loaded.dir;
    if dim == 2 {
        build::<2>(c, material, dir, ck).map(AnySetup::D2)
    } else {
        build::<3>(c, material, dir, ck).map(AnySetup::D3)
    }
}

fn check_scalars(c: &SolidCase, ck: &mut Checker) -> Option<Material> {
    sph_core::case::check_header(
        ck,
        &c.name,
        c.dimension,
        c.end_time,
        c.output_interval,
        c.probe_interval,
        c.gravity.as_deref(),
    );
    if let Some(v) = c.checkpoint_interval {
        ck.positive("checkpoint_interval", v, "s");
    }
    let s = &c.solid;
    ck.positive("solid.dx", s.dx, "m");
    let material = Material::check(s, "solid", ck);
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

fn sites(len: f64, dx: f64) -> usize {
    (len / dx + 1e-4).floor().max(0.0) as usize
}

/// Lattice points `min + (i + 1/2) dx` filling `b` (x fastest), z = 0 in 2D.
pub fn fill<const D: usize>(b: &Box3, dx: f64) -> Vec<Vector3<f64>> {
    let n: Vec<usize> = (0..D).map(|d| sites(b.max[d] - b.min[d], dx)).collect();
    let total: usize = n.iter().product();
    (0..total)
        .map(|lin| {
            let mut rest = lin;
            let mut x = Vector3::zeros();
            for d in 0..D {
                x[d] = b.min[d] + ((rest % n[d]) as f64 + 0.5) * dx;
                rest /= n[d];
            }
            x
        })
        .collect()
}

/// Host memory per solid particle, bytes, with its reference neighbour list and corrected gradients:
/// measured peak RSS per particle (`docs/benchmarks.md`, "Memory": 1,980 in 2D, the oscillating plate,
/// about 20 pairs per particle; 5,150 in 3D, a clamped plate, about 50 pairs), rounded up.
const BYTES_PER_PARTICLE: [f64; 2] = [2000.0, 6000.0];

fn build<const D: usize>(
    c: SolidCase,
    material: Material,
    case_dir: PathBuf,
    mut ck: Checker,
) -> Result<Setup<D>, CaseError> {
    let s = &c.solid;
    let dx = s.dx;
    let tol = 1e-6 * dx;

    // Size the case from its blocks before generating anything.
    let particles: f64 = s
        .blocks
        .iter()
        .map(|b| sph_core::budget::box_sites(&b.min, &b.max, dx))
        .sum();
    let item = sph_core::budget::Item {
        what: "solid particles",
        count: particles,
        bytes_each: BYTES_PER_PARTICLE[(D == 3) as usize],
    };
    if !sph_core::budget::check(&mut ck, "solid.dx", &[item]) {
        ck.finish()?;
        unreachable!("the budget check recorded its error");
    }

    let mut boxes: Vec<(usize, Box3)> = Vec::new();
    let mut x0 = Vec::new();
    for (i, b) in s.blocks.iter().enumerate() {
        let key = format!("solid.blocks[{i}]");
        let Some(bx) = check_box::<D>(&mut ck, &key, b) else {
            continue;
        };
        let pts = fill::<D>(&bx, dx);
        if pts.is_empty() {
            ck.error(
                &key,
                format!("holds no particle at dx = {dx}: every side must be at least dx"),
            );
        }
        for (j, o) in &boxes {
            if (0..D).all(|d| bx.min[d] < o.max[d] - tol && o.min[d] < bx.max[d] - tol) {
                ck.error(&key, format!("overlaps solid.blocks[{j}]"));
            }
        }
        boxes.push((i, bx));
        x0.extend(pts);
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
        if !any && !x0.is_empty() {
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

    // Parameters.
    let h = s.h_factor.unwrap() * dx;
    let kernel = Kernel::new(s.kernel.unwrap(), h as Real, D);
    let g = c.gravity.as_ref().unwrap();
    let n = s.numerics();
    let params = SolidParams {
        dx,
        kernel,
        material,
        alpha: n.artificial_viscosity.unwrap(),
        cfl: n.cfl.unwrap(),
        max_iter: n.max_iter.unwrap(),
        damping: n.damping.unwrap(),
        hourglass: n.hourglass.unwrap(),
        kernel_correction: n.kernel_correction.unwrap(),
        gravity: Vector3::from_fn(|d, _| if d < D { g[d] } else { 0.0 }),
    };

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
                    &params.gravity,
                    component,
                    &x0[particle],
                    vel[particle][component],
                ));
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
    Ok(Setup {
        case: c,
        case_dir,
        params,
        x0,
        vel,
        clamped,
        probes,
        references,
    })
}

/// Logs the keys of the case that belong to the other solid solver (`[solid.fem]`, fem-solid's), which
/// the SPH solid leaves alone.
pub fn note_other_solver_keys(case: &SolidCase) {
    if case.solid.fem.is_some() {
        tracing::info!("[solid.fem] is fem-solid's; the SPH solid does not use it");
    }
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
