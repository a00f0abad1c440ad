//! From a case file to a ready finite-element run. The `[solid]` table is every solid's, checked by the
//! shared code (`solid_core::setup`), so one case file serves both solvers; `[solid.fem]`, this
//! solver's own section, adds the mesh, element, law and time integration, read and checked here, with
//! every problem located and reported with the others.

use std::path::Path;

use nalgebra::Vector3;
use solid_core::case::{SolidCase, SolidProbeKind};
use solid_core::material::Material;
use solid_core::setup::{
    initial_velocity_at, resolve_analytic, resolve_periodic, AnyDim, ResolvedAnalytic, SolidBase,
    SolverChecks, SolverInfo,
};
use spillway_infra::case::node::Value;
use spillway_infra::case::{CaseError, Checker, Node};

use crate::case::{FemLaw, FemSection};
use crate::constitutive::Law;
use crate::interface::PointSet;
use crate::mesh::{split_at_clamps, Mesh};
use crate::solver::FemParams;

/// Defaults of `[solid.fem]`.
pub mod defaults {
    /// Element order.
    pub const ORDER: u32 = 2;
    /// Newmark beta (average acceleration).
    pub const BETA: f64 = 0.25;
    /// Newmark gamma.
    pub const GAMMA: f64 = 0.5;
    /// Newton tolerance relative to the smallest element side.
    pub const NEWTON_TOLERANCE: f64 = 1e-8;
    /// Newton iterations.
    pub const MAX_NEWTON: u32 = 25;
}

/// Host memory per mesh node, bytes, for a mesh of `nodes` nodes: the pattern, values and sparse LU
/// factors of the tangent, whose fill grows faster than the node count (measured peak RSS of
/// `fem-solid bench`, `docs/benchmarks.md` "Memory": Q9 in 2D 10.5 KB/node at 13,761 nodes, 13.5 KB at
/// 54,145; hex27 in 3D 64 KB/node at 7,209 nodes, 145 KB at 51,153), fitted above the measurements and
/// extrapolated with their growth (`n^0.2` in 2D, `n^0.45` in 3D).
fn bytes_per_node(nodes: f64, dim: usize) -> f64 {
    if dim == 3 {
        150e3 * (nodes / 51e3).max(1.0).powf(0.45)
    } else {
        14e3 * (nodes / 54e3).max(1.0).powf(0.2)
    }
}

/// The finite-element solid, as the shared checks see it: its lattice at `solid.dx` serves as interface
/// points and probe sites only (three 3-vectors and a flag a site, rounded up).
pub const SOLVER: SolverInfo = SolverInfo {
    name: "fem-solid",
    section: Some("fem"),
    bytes_per_site: [100.0, 100.0],
    lattice_is_body: false,
};

/// `[solid.fem]` as given, `f`, with its defaults filled for case `c` (`dim` 2 or 3).
pub fn filled(c: &SolidCase, f: &FemSection) -> FemSection {
    let dim = c.dimension as usize;
    let mut f = f.clone();
    f.order.get_or_insert(defaults::ORDER);
    f.element_size.get_or_insert_with(|| {
        c.solid
            .blocks
            .iter()
            .filter_map(|b| b.as_box())
            .flat_map(|(min, max)| {
                (0..dim.min(min.len()).min(max.len())).map(move |d| max[d] - min[d])
            })
            .fold(f64::INFINITY, f64::min)
            / 2.0
    });
    f.law.get_or_insert(FemLaw::Corotated);
    let probe = c.probe_interval.unwrap_or(c.output_interval);
    f.time_step.get_or_insert(probe.min(c.output_interval));
    f.newmark_beta.get_or_insert(defaults::BETA);
    f.newmark_gamma.get_or_insert(defaults::GAMMA);
    f.newton_tolerance.get_or_insert(defaults::NEWTON_TOLERANCE);
    f.max_newton_iterations.get_or_insert(defaults::MAX_NEWTON);
    f.interface_spacing.get_or_insert(c.solid.dx);
    f
}

/// A probe located in the mesh.
#[derive(Clone, Debug)]
pub struct FemProbe {
    /// Column name.
    pub name: String,
    /// What it measures.
    pub kind: SolidProbeKind,
    /// Component.
    pub component: usize,
    /// Where it samples (one point).
    pub at: PointSet,
    /// Analytic reference at the probe's point.
    pub analytic: Option<ResolvedAnalytic>,
}

/// A checked finite-element case.
pub struct FemSetup<const D: usize> {
    /// The checked `[solid]` (case with defaults, probes' references, material, gravity); its lattice
    /// is where the interface points come from.
    pub base: SolidBase<D>,
    /// `[solid.fem]`, defaults filled.
    pub fem: FemSection,
    /// The mesh.
    pub mesh: Mesh,
    /// Initial nodal velocities, `node * D + d`.
    pub v0: Vec<f64>,
    /// Parameters.
    pub params: FemParams,
    /// Probes.
    pub probes: Vec<FemProbe>,
    /// Keys of the SPH solid given in the case that do not apply here (logged).
    pub not_applying: Vec<String>,
}

/// A setup of either dimension.
pub type AnyFem = AnyDim<FemSetup<2>, FemSetup<3>>;

/// What the check hook builds.
struct Built {
    mesh: Mesh,
    probes: Vec<FemProbe>,
    v0: Vec<f64>,
}

/// `fem-solid`'s own checks: `[solid.fem]`, the schedule of a standalone run, the mesh and its probes.
#[derive(Default)]
struct FemChecks {
    standalone: bool,
    /// A participant of a case whose `[fluid]` is another's (its `dx` sets the interface spacing).
    coupled: bool,
    section: FemSection,
    built: Option<Built>,
    not_applying: Vec<String>,
    fluid_dx: Option<f64>,
}

impl SolverChecks for FemChecks {
    fn read_section(&mut self, ck: &mut Checker) {
        if let Some(Some(f)) = spillway_infra::case::section::<FemSection>(ck, "solid.fem") {
            self.section = f;
        }
        self.not_applying = sph_keys_given(ck.tree());
    }

    fn check(&mut self, c: &SolidCase, m: &Material, ck: &mut Checker) {
        // A standalone run steps `time_step`; a coupled one steps the coupler's windows.
        if self.standalone {
            check_schedule(c, &self.section, ck);
        }
        if self.coupled {
            self.fluid_dx = fluid_dx(&self.section, ck);
        }
        self.built = check_and_mesh(c, &self.section, m, ck);
    }
}

/// Loads and checks `path` (top-level keys in `ignore` left to other participants), meshes the blocks.
pub fn prepare(path: &Path, overrides: &[String], ignore: &[&str]) -> Result<AnyFem, CaseError> {
    let mut checks = FemChecks {
        standalone: ignore.is_empty(),
        coupled: ignore.contains(&"fluid"),
        ..Default::default()
    };
    let base = solid_core::setup::prepare(path, overrides, ignore, &SOLVER, &mut checks)?;
    let built = checks.built.expect("the hook ran and the case is valid");
    let (section, not_applying, fluid_dx) = (checks.section, checks.not_applying, checks.fluid_dx);
    Ok(match base {
        AnyDim::D2(b) => AnyDim::D2(finish(b, section, built, not_applying, fluid_dx)),
        AnyDim::D3(b) => AnyDim::D3(finish(b, section, built, not_applying, fluid_dx)),
    })
}

/// A number of the case's located tree (`--set` overrides applied).
fn number(node: Option<&Node>) -> Option<f64> {
    match node?.value {
        Value::Float(x) => Some(x),
        Value::Int(i) => Some(i as f64),
        _ => None,
    }
}

/// `fluid.dx` of a coupled case: the spacing of the fluid's particles, which the interface points
/// default to (`docs/interface.md`). A case with a `[fluid]` table must give it as a positive number
/// unless `solid.fem.interface_spacing` is set (an error at `fluid.dx` otherwise); a case without one
/// (a stand-in fluid) falls back to `solid.dx`.
fn fluid_dx(section: &FemSection, ck: &mut Checker) -> Option<f64> {
    let tree = ck.tree();
    let has_fluid = tree.get("fluid").is_some();
    let dx = number(tree.get("fluid.dx")).filter(|dx| dx.is_finite() && *dx > 0.0);
    if dx.is_none() && has_fluid && section.interface_spacing.is_none() {
        ck.error(
            "fluid.dx",
            "the fluid's particle spacing is needed (a positive number, m): fem-solid places its interface points at it (docs/interface.md); give fluid.dx, or set solid.fem.interface_spacing",
        );
    }
    dx
}

fn finish<const D: usize>(
    base: SolidBase<D>,
    section: FemSection,
    b: Built,
    not_applying: Vec<String>,
    fluid_dx: Option<f64>,
) -> FemSetup<D> {
    let mut fem = filled(&base.case, &section);
    if let Some(file) = &section.mesh {
        // A mesh from a file brings its order and element size.
        fem.order = Some(b.mesh.re.order as u32);
        fem.element_size = Some(b.mesh.min_size());
        // It should be the body `[solid.blocks]` describes (the SPH solid's, and the probes' lattice).
        let filled = base.x0.len() as f64 * base.case.solid.dx.powi(D as i32);
        let meshed = b.mesh.measure();
        if (meshed - filled).abs() > 0.05 * filled {
            tracing::warn!(
                "solid.fem.mesh: {file} measures {meshed:.4e}, solid.blocks fill {filled:.4e} at solid.dx: do they describe the same body?"
            );
        }
    }
    if section.interface_spacing.is_none() {
        if let Some(dx) = fluid_dx {
            fem.interface_spacing = Some(dx);
        }
    }
    let m = base.material;
    let params = FemParams {
        law: Law {
            kind: fem.law.unwrap(),
            lambda: m.lambda(),
            mu: m.shear_modulus,
        },
        density: m.density,
        gravity: base.gravity,
        damping: base.case.solid.numerics().damping.unwrap(),
        beta: fem.newmark_beta.unwrap(),
        gamma: fem.newmark_gamma.unwrap(),
        newton_tolerance: fem.newton_tolerance.unwrap(),
        max_newton_iterations: fem.max_newton_iterations.unwrap(),
    };
    FemSetup {
        base,
        fem,
        mesh: b.mesh,
        v0: b.v0,
        params,
        probes: b.probes,
        not_applying,
    }
}

/// The SPH solid's numerical keys the case gives (they are left alone and listed in the log).
fn sph_keys_given(tree: &Node) -> Vec<String> {
    let mut out = Vec::new();
    if tree.get("solid.kernel").is_some() {
        out.push("solid.kernel".to_string());
    }
    if let Some(Value::Table(entries)) = tree.get("solid.numerics").map(|n| &n.value) {
        for e in entries.iter().filter(|e| e.key != "damping") {
            out.push(format!("solid.numerics.{}", e.key));
        }
    }
    out
}

/// A standalone run's probe, output and checkpoint intervals must be whole numbers of time steps.
fn check_schedule(c: &SolidCase, section: &FemSection, ck: &mut Checker) {
    let f = filled(c, section);
    let dt = f.time_step.unwrap_or(0.0);
    if dt.is_nan() || dt <= 0.0 {
        return; // reported by the range check
    }
    let probe = c.probe_interval.unwrap_or(c.output_interval);
    for (key, every) in [
        ("probe_interval", Some(probe)),
        ("output_interval", Some(c.output_interval)),
        ("checkpoint_interval", c.checkpoint_interval),
    ] {
        let Some(every) = every.filter(|e| *e > 0.0) else {
            continue;
        };
        let k = (every / dt).round();
        if k < 1.0 || (k * dt - every).abs() > 1e-6 * every {
            let at = if section.time_step.is_some() {
                "solid.fem.time_step"
            } else {
                key
            };
            ck.error(
                at,
                format!(
                    "{key} = {every} s is not a whole multiple of solid.fem.time_step = {dt} s: a standalone run takes whole steps (the default step is the smaller of probe_interval and output_interval)"
                ),
            );
            return;
        }
    }
}

fn check_and_mesh(
    c: &SolidCase,
    section: &FemSection,
    material: &Material,
    ck: &mut Checker,
) -> Option<Built> {
    let dim = c.dimension as usize;
    let s = &c.solid;
    {
        let f = section;
        if let Some(o) = f.order {
            if !(o == 1 || o == 2) {
                ck.error("solid.fem.order", format!("must be 1 or 2, got {o}"));
            }
        }
        if let Some(v) = f.element_size {
            ck.positive("solid.fem.element_size", v, "m");
        }
        if let Some(v) = f.time_step {
            ck.positive("solid.fem.time_step", v, "s");
        }
        if let Some(v) = f.newmark_beta {
            ck.in_range("solid.fem.newmark_beta", v, 0.0, 0.5, false);
            if v == 0.0 {
                ck.error(
                    "solid.fem.newmark_beta",
                    "must exceed 0 (beta = 0 is explicit)",
                );
            }
        }
        if let Some(v) = f.newmark_gamma {
            ck.in_range("solid.fem.newmark_gamma", v, 0.5, 1.0, false);
        }
        let (b, g) = (
            f.newmark_beta.unwrap_or(defaults::BETA),
            f.newmark_gamma.unwrap_or(defaults::GAMMA),
        );
        if b < 0.5 * g - 1e-12 && b > 0.0 && (0.5..=1.0).contains(&g) {
            ck.error(
                if f.newmark_beta.is_some() {
                    "solid.fem.newmark_beta"
                } else {
                    "solid.fem.newmark_gamma"
                },
                format!(
                    "beta = {b} with gamma = {g} is only conditionally stable; unconditional stability needs beta >= gamma / 2 = {:.4}",
                    0.5 * g
                ),
            );
        }
        if let Some(v) = f.newton_tolerance {
            ck.in_range("solid.fem.newton_tolerance", v, 0.0, 1e-3, false);
            if v == 0.0 {
                ck.error("solid.fem.newton_tolerance", "must exceed 0");
            }
        }
        if f.max_newton_iterations == Some(0) {
            ck.error("solid.fem.max_newton_iterations", "must be at least 1");
        }
        if let Some(v) = f.interface_spacing {
            ck.positive("solid.fem.interface_spacing", v, "m");
        }
    }
    if !ck.is_empty() {
        return None;
    }
    let to3 = |v: &[f64]| to3(v, dim);
    let clamps: Vec<(Vector3<f64>, Vector3<f64>)> = s
        .clamps
        .as_deref()
        .unwrap_or_default()
        .iter()
        .filter(|b| b.min.len() == dim && b.max.len() == dim)
        .map(|b| (to3(&b.min), to3(&b.max)))
        .collect();
    let mesh = match &section.mesh {
        Some(file) => mesh_file(c, section, file, &clamps, ck)?,
        None => mesh_boxes(c, section, &clamps, ck)?,
    };
    let tol = 1e-6 * mesh.min_size();
    for (i, (a, b)) in clamps.iter().enumerate() {
        let any = mesh
            .nodes
            .iter()
            .any(|x| (0..dim).all(|d| x[d] >= a[d] - tol && x[d] <= b[d] + tol));
        if !any {
            ck.error(
                &format!("solid.clamps[{i}]"),
                format!(
                    "holds no node of the finite-element mesh (smallest element side {:.4e} m)",
                    mesh.min_size()
                ),
            );
        }
    }
    if mesh.fixed.iter().all(|f| *f) {
        ck.error(
            "solid.clamps",
            "clamps every node of the mesh: nothing can move",
        );
    }
    // Initial velocity at the nodes.
    let mut v0 = vec![0.0; mesh.nodes.len() * dim];
    if let Some(iv) = &s.initial_velocity {
        for (n, x) in mesh.nodes.iter().enumerate() {
            let v = initial_velocity_at(iv, material, dim, x);
            for d in 0..dim {
                v0[n * dim + d] = v[d];
            }
        }
    }
    let g = c.gravity.as_deref().unwrap_or_default();
    let gravity = to3(g);
    let mut probes = Vec::new();
    for (k, p) in s.probes.as_deref().unwrap_or_default().iter().enumerate() {
        let key = format!("solid.probes[{k}].point");
        if p.point.len() != dim {
            return None;
        }
        let x = to3(&p.point);
        let Ok(at) = PointSet::locate(&mesh, vec![x]) else {
            ck.error(
                &key,
                format!("{:?} lies outside the solid's blocks", &p.point),
            );
            continue;
        };
        let component = p.component.index();
        let clamped = clamps
            .iter()
            .any(|(a, b)| (0..dim).all(|d| x[d] >= a[d] - tol && x[d] <= b[d] + tol));
        let v_at = match (&s.initial_velocity, clamped) {
            (Some(iv), false) => initial_velocity_at(iv, material, dim, &x),
            _ => Vector3::zeros(),
        };
        let analytic = match (&p.analytic, &p.periodic) {
            (Some(a), _) if component < dim => Some(resolve_analytic(
                a,
                material,
                &gravity,
                component,
                &x,
                v_at[component],
            )),
            (None, Some(r)) => resolve_periodic(r, &format!("solid.probes[{k}].periodic"), ck),
            _ => None,
        };
        probes.push(FemProbe {
            name: p.name.clone(),
            kind: p.kind,
            component,
            at,
            analytic,
        });
    }
    Some(Built { mesh, probes, v0 })
}

/// The first `dim` components of `v` as a 3-vector (z = 0 in 2D).
fn to3(v: &[f64], dim: usize) -> Vector3<f64> {
    Vector3::from_fn(|d, _| {
        if d < dim {
            v.get(d).copied().unwrap_or(0.0)
        } else {
            0.0
        }
    })
}

/// `fem-solid`'s own structured mesh of the blocks (plain boxes only), cut along the clamp boxes.
/// `clamps` are the clamp boxes (z ignored in 2D).
fn mesh_boxes(
    c: &SolidCase,
    section: &FemSection,
    clamps: &[(Vector3<f64>, Vector3<f64>)],
    ck: &mut Checker,
) -> Option<Mesh> {
    let dim = c.dimension as usize;
    let s = &c.solid;
    let f = filled(c, section);
    let h = f.element_size.unwrap();
    let order = f.order.unwrap() as usize;
    let ok_box = |min: &[f64], max: &[f64]| {
        min.len() == dim && max.len() == dim && (0..dim).all(|d| min[d] < max[d])
    };
    let mut boxes = Vec::new();
    for (i, b) in s.blocks.iter().enumerate() {
        match b.as_box() {
            Some((min, max)) => boxes.push((min, max)),
            None => {
                let what = b.shape.map(|k| k.name()).unwrap_or("box");
                ck.error(
                    &format!("solid.blocks[{i}]"),
                    format!(
                        "fem-solid meshes plain boxes itself; a {what} block (or one with `subtract`) needs its \
                         mesh from a file: give solid.fem.mesh (a Gmsh .msh file)"
                    ),
                );
            }
        }
    }
    if boxes.len() < s.blocks.len() {
        return None;
    }
    let clamp_boxes = s.clamps.as_deref().unwrap_or_default();
    if !boxes.iter().all(|(a, b)| ok_box(a, b))
        || !clamp_boxes.iter().all(|b| ok_box(&b.min, &b.max))
    {
        return None; // the SPH solid's checks report the bad box
    }
    // Size the mesh before building it.
    let nodes: f64 = boxes
        .iter()
        .map(|(min, max)| {
            (0..dim)
                .map(|d| order as f64 * ((max[d] - min[d]) / h).round().max(1.0) + 1.0)
                .product::<f64>()
        })
        .sum();
    let item = spillway_infra::budget::Item {
        what: "finite-element nodes",
        count: nodes,
        bytes_each: bytes_per_node(nodes, dim),
    };
    if !spillway_infra::budget::check(ck, "solid.fem.element_size", &[item]) {
        return None;
    }
    let blocks: Vec<_> = boxes
        .iter()
        .map(|(a, b)| (to3(a, dim), to3(b, dim)))
        .collect();
    // Mesh lines on every clamp edge: the blocks are cut along the clamp boxes' faces.
    let pieces = split_at_clamps(dim, &blocks, clamps, 1e-9 * h);
    let cut: Vec<_> = pieces.iter().map(|(a, b, _)| (*a, *b)).collect();
    let mesh = Mesh::build(dim, order, h, &cut, clamps);
    if let Some((i, j)) = mesh.nonconforming() {
        let (i, j) = (pieces[i].2, pieces[j].2);
        ck.error(
            &format!("solid.blocks[{i}]"),
            format!(
                "its elements do not meet those of solid.blocks[{j}] where the two touch (element size {h} m gives the two blocks different divisions there, the clamp boxes' edges included): choose solid.fem.element_size so that it divides the touching sides of both"
            ),
        );
        return None;
    }
    Some(mesh)
}

/// A mesh read from the Gmsh file `file` (relative to the case), its nodes clamped by `clamps` boxes
/// and `solid.fem.clamp_groups`.
fn mesh_file(
    c: &SolidCase,
    section: &FemSection,
    file: &str,
    clamps: &[(Vector3<f64>, Vector3<f64>)],
    ck: &mut Checker,
) -> Option<Mesh> {
    let dim = c.dimension as usize;
    for (key, given) in [
        ("order", section.order.is_some()),
        ("element_size", section.element_size.is_some()),
    ] {
        if given {
            ck.error(
                &format!("solid.fem.{key}"),
                "comes from the mesh file when solid.fem.mesh is given; leave it out",
            );
        }
    }
    let dir = ck
        .file()
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let path = dir.join(file);
    let g = match crate::gmsh::read(&path, dim) {
        Ok(g) => g,
        Err(e) => {
            ck.error("solid.fem.mesh", e);
            return None;
        }
    };
    let item = spillway_infra::budget::Item {
        what: "finite-element nodes",
        count: g.nodes.len() as f64,
        bytes_each: bytes_per_node(g.nodes.len() as f64, dim),
    };
    if !spillway_infra::budget::check(ck, "solid.fem.mesh", &[item]) {
        return None;
    }
    let mut fixed = vec![false; g.nodes.len()];
    let mut names: Vec<&String> = g.groups.keys().collect();
    names.sort();
    for (i, name) in section
        .clamp_groups
        .as_deref()
        .unwrap_or_default()
        .iter()
        .enumerate()
    {
        match g.groups.get(name) {
            Some(ids) if !ids.is_empty() => {
                for &n in ids {
                    fixed[n as usize] = true;
                }
            }
            _ => {
                ck.error(
                    &format!("solid.fem.clamp_groups[{i}]"),
                    format!(
                    "{} has no physical group `{name}` holding nodes of the body (its groups: {})",
                    path.display(),
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
                    }
                ),
                )
            }
        }
    }
    let order = g.order;
    // Nodes inside the clamp boxes are held as with a structured mesh.
    let mut smallest = f64::INFINITY;
    for (a, b) in clamps {
        smallest = smallest.min((b - a).norm());
    }
    let tol = 1e-9 * smallest.min(1.0);
    for (x, f) in g.nodes.iter().zip(fixed.iter_mut()) {
        if clamps
            .iter()
            .any(|(a, b)| (0..dim).all(|d| x[d] >= a[d] - tol && x[d] <= b[d] + tol))
        {
            *f = true;
        }
    }
    match Mesh::from_elements(dim, order, g.nodes, g.elements, fixed) {
        Ok(m) => Some(m),
        Err(tag) => {
            ck.error(
                "solid.fem.mesh",
                format!(
                    "{}: element {} is inverted or degenerate (its Jacobian is not positive somewhere): in 2D \
                     number the quadrangles counter-clockwise seen from +z",
                    path.display(),
                    tag
                ),
            );
            None
        }
    }
}

impl<const D: usize> FemSetup<D> {
    /// The interface points: the lattice of the blocks at `interface_spacing` (the SPH solid's particles
    /// when it equals `solid.dx`), those within `2 * 2 h` of the surface (`h = h_factor * spacing`, as
    /// the SPH solid picks its interface particles), each with the volume `spacing^D`.
    pub fn interface_points(&self) -> anyhow::Result<(PointSet, f64)> {
        let sp = self.fem.interface_spacing.unwrap();
        let s = &self.base.case.solid;
        let x0: Vec<Vector3<f64>> = if self.fem.mesh.is_some() {
            // A mesh from a file is the body: the shapes' lattice (anchored at the origin) at the
            // spacing over the nodes' box, the sites inside an element.
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for x in &self.mesh.nodes {
                for d in 0..D {
                    lo[d] = lo[d].min(x[d]);
                    hi[d] = hi[d].max(x[d]);
                }
            }
            spillway_geometry::lattice_sites(lo, hi, [0.0; 3], sp, D, |p| {
                self.mesh.locate(&Vector3::from(p)).is_some()
            })
            .into_iter()
            .map(Vector3::from)
            .collect()
        } else if sp == s.dx {
            self.base.x0.clone()
        } else {
            self.base
                .shapes
                .iter()
                .flat_map(|sh| spillway_geometry::fill(sh, sp))
                .map(Vector3::from)
                .collect()
        };
        let radius = 2.0 * 2.0 * s.h_factor.expect("defaults filled") * sp;
        let ids = solid_core::interface::surface_particles(&x0, D, sp, radius);
        let pts: Vec<Vector3<f64>> = ids.iter().map(|&i| x0[i as usize]).collect();
        let set = PointSet::locate(&self.mesh, pts)
            .map_err(|k| anyhow::anyhow!("interface point {k} lies outside the mesh"))?;
        Ok((set, sp.powi(D as i32)))
    }

    /// Steps per probe sample, per output and per checkpoint of a standalone run (whole numbers:
    /// [`prepare`] refuses a standalone case whose intervals are not).
    pub fn schedule(&self) -> (u64, u64, Option<u64>) {
        let dt = self.fem.time_step.unwrap();
        let c = &self.base.case;
        let steps = |every: f64| ((every / dt).round() as u64).max(1);
        (
            steps(c.probe_interval.unwrap_or(c.output_interval)),
            steps(c.output_interval),
            c.checkpoint_interval.map(steps),
        )
    }
}
