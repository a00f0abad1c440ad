//! From a case file to a ready run: load, fill defaults, check every key, generate the particles and
//! resolve the parameters. A case with any error is refused here, before a single step.

use std::path::{Path, PathBuf};

use sph_core::kernel::{lattice_sum, Kernel};
use sph_core::lattice::{container_walls, fill_box, sites_across, Aabb};
use sph_core::{vect_from, Real, Vect};
use spillway_geometry::{HasShape as _, Produced, Shape};
use spillway_infra::case::{self, CaseError, Checker};
use spillway_infra::io::reference::ReferenceSeries;

use crate::case::{FluidCase, ProbeKind, WallKind};
use crate::moving::{self, MovingGroup};
use crate::physics::params::FluidParams;

/// A checked case with its particles, for dimension `D`.
#[derive(Debug)]
pub struct Setup<const D: usize> {
    /// The case with every default filled in (written out as `case.toml`).
    pub case: FluidCase,
    /// Folder of the case file.
    pub case_dir: PathBuf,
    /// Resolved parameters.
    pub params: FluidParams<D>,
    /// Initial fluid positions.
    pub fluid: Vec<Vect<D>>,
    /// Fixed wall positions.
    pub walls: Vec<Vect<D>>,
    /// Moving wall groups, in `[[fluid.motion]]` order (a backend holds their particles after the
    /// fixed walls).
    pub moving: Vec<MovingGroup<D>>,
    /// Box of the neighbour grid.
    pub domain: Aabb<D>,
    /// Reference series of each probe (same order as the probes).
    pub references: Vec<Vec<ReferenceSeries>>,
    /// What each block's and wall's shape produced (printed by `check`).
    pub produced: Vec<Produced>,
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

/// The sections of a coupled case that belong to the other participants and the coupler: a fluid
/// participant reads the shared header and `[fluid]` only.
pub const OTHER_SECTIONS: &[&str] = &["solid", "coupling", "fake_solid", "fake_fluid"];

/// As [`prepare`], ignoring the top-level keys in `ignore` (see [`OTHER_SECTIONS`]).
pub fn prepare_ignoring(
    path: &Path,
    overrides: &[String],
    ignore: &[&str],
) -> Result<AnySetup, CaseError> {
    let loaded = case::load_ignoring::<FluidCase>(path, overrides, ignore)?;
    let mut checker = loaded.checker;
    let mut c = loaded.case;
    check_scalars(&c, &mut checker);
    let dim = c.dimension;
    if !checker.is_empty() || !(dim == 2 || dim == 3) {
        // Geometry cannot be checked without a valid dimension and spacing.
        checker.finish()?;
        unreachable!("a bad dimension is recorded by check_scalars");
    }
    c.fill_defaults();
    let dir = loaded.dir;
    if dim == 2 {
        build::<2>(c, dir, checker).map(AnySetup::D2)
    } else {
        build::<3>(c, dir, checker).map(AnySetup::D3)
    }
}

fn check_scalars(c: &FluidCase, ck: &mut Checker) {
    c.check_header(ck);
    let f = &c.fluid;
    ck.positive("fluid.dx", f.dx, "m");
    if let Some(v) = f.density {
        ck.positive("fluid.density", v, "kg/m^3");
    }
    if let Some(v) = f.viscosity {
        ck.non_negative("fluid.viscosity", v, "m^2/s");
    }
    if let Some(v) = f.numerics.as_ref().and_then(|n| n.time_step) {
        ck.positive("fluid.numerics.time_step", v, "s");
    }
    if let Some(v) = f.sound_speed {
        ck.positive("fluid.sound_speed", v, "m/s");
    }
    if let Some(v) = f.gamma {
        ck.in_range("fluid.gamma", v, 1.0, 20.0, false);
    }
    if let Some(v) = f.h_factor {
        ck.in_range("fluid.h_factor", v, 0.5, 3.0, false);
    }
    if let Some(n) = &f.numerics {
        if let Some(v) = n.artificial_viscosity {
            ck.in_range("fluid.numerics.artificial_viscosity", v, 0.0, 1.0, false);
        }
        if let Some(v) = n.delta {
            ck.in_range("fluid.numerics.delta", v, 0.0, 1.0, false);
        }
        if let Some(v) = n.shifting_coefficient {
            ck.in_range("fluid.numerics.shifting_coefficient", v, 0.0, 20.0, false);
        }
        if let Some(v) = n.cfl {
            if !(v > 0.0 && v <= 1.0) {
                ck.error("fluid.numerics.cfl", format!("must lie in (0, 1], got {v}"));
            }
        }
        if let Some(v) = n.gravity_ramp {
            ck.non_negative("fluid.numerics.gravity_ramp", v, "s");
        }
        if n.reorder_every == Some(0) {
            ck.error("fluid.numerics.reorder_every", "must be at least 1");
        }
    }
    if f.blocks.is_empty() && !ck.has_error("fluid.blocks") {
        ck.error("fluid.blocks", "at least one fluid block is needed");
    }
}

/// Checks a box: `dim` components each, `min < max`; returns it as an `Aabb` if good.
fn check_box<const D: usize>(
    ck: &mut Checker,
    key: &str,
    min: &[f64],
    max: &[f64],
) -> Option<Aabb<D>> {
    let a = ck.vector(&format!("{key}.min"), min, D);
    let b = ck.vector(&format!("{key}.max"), max, D);
    if !(a && b) {
        return None;
    }
    if let Some(d) = (0..D).find(|&d| min[d] >= max[d]) {
        ck.error(
            &format!("{key}.max"),
            format!(
                "must exceed `min` in every component; component {d}: min {} >= max {}",
                min[d], max[d]
            ),
        );
        return None;
    }
    Some(Aabb::new(vect_from(min), vect_from(max)))
}

/// Host memory per fluid or wall particle of the CPU backend, bytes: measured peak RSS per particle of
/// the dam break (`docs/benchmarks.md`, "Memory"; 486 in 2D, 618 in 3D, grids included), rounded up.
const BYTES_PER_PARTICLE: [f64; 2] = [500.0, 650.0];
/// Bytes per cell of edge `dx` over the domain (four `u32` cell-start arrays: fluid, walls, structure,
/// probes), for a domain much larger than its particles.
const BYTES_PER_CELL: f64 = 16.0;

/// A wall resolved from its keys: its shape and how it is made.
struct Wall<const D: usize> {
    index: usize,
    shape: Shape,
    /// `None`: filled (`kind = "solid"`); `Some(layers)`: a container.
    layers: Option<usize>,
    /// A box container's open faces (`open[d] = (low, high)`).
    open: [(bool, bool); D],
    /// The moving group it belongs to.
    group: Option<String>,
}

impl<const D: usize> Wall<D> {
    /// A box container: its inner box (the legacy, face-by-face container).
    fn box_container(&self) -> Option<Aabb<D>> {
        match (self.layers, self.shape.as_box()) {
            (Some(_), Some((min, max))) => Some(Aabb::new(
                Vect::<D>::from_fn(|d, _| min[d] as Real),
                Vect::<D>::from_fn(|d, _| max[d] as Real),
            )),
            _ => None,
        }
    }

    /// The box its particles occupy.
    fn extent(&self, dx: f64) -> ([f64; 3], [f64; 3]) {
        let (mut lo, mut hi) = self.shape.bounds();
        if let Some(l) = self.layers {
            let thick = l as f64 * dx;
            for d in 0..D {
                if !self.open[d].0 {
                    lo[d] -= thick;
                }
                if !self.open[d].1 {
                    hi[d] += thick;
                }
            }
        }
        (lo, hi)
    }

    /// Whether a wall particle of this wall would sit at `p`.
    fn holds(&self, p: [f64; 3], dx: f64) -> bool {
        match self.layers {
            None => self.shape.contains(p),
            Some(l) => {
                let thick = l as f64 * dx;
                match self.box_container() {
                    Some(inner) => {
                        let (lo, hi) = self.extent(dx);
                        let inside_outer = (0..D).all(|d| p[d] > lo[d] && p[d] < hi[d]);
                        let x = Vect::<D>::from_fn(|d, _| p[d] as Real);
                        inside_outer && !inner.contains(&x, 1e-6 * dx as Real)
                    }
                    None => spillway_geometry::shell_holds(&self.shape, thick, p),
                }
            }
        }
    }
}

/// What the case would allocate, from its shapes' lattice estimates alone (before any particle exists).
fn footprint<const D: usize>(
    f: &crate::case::FluidSection,
    blocks: &[(usize, Shape)],
    walls: &[Wall<D>],
) -> Vec<spillway_infra::budget::Item> {
    use spillway_infra::budget::{box_sites, Item};
    let dx = f.dx;
    let mut particles = 0.0;
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut extend = |(a, b): ([f64; 3], [f64; 3])| {
        for d in 0..D {
            lo[d] = lo[d].min(a[d]);
            hi[d] = hi[d].max(b[d]);
        }
    };
    for (_, b) in blocks {
        particles += spillway_geometry::estimate_fill(b, dx);
        extend(b.bounds());
    }
    for w in walls {
        let (a, b) = w.extent(dx);
        particles += match (w.layers, w.box_container()) {
            (None, _) => spillway_geometry::estimate_fill(&w.shape, dx),
            (Some(_), Some(_)) => {
                let (min, max) = w.shape.as_box().expect("a box");
                (box_sites(&a[..D], &b[..D], dx) - box_sites(&min[..D], &max[..D], dx)).max(0.0)
            }
            (Some(l), None) => spillway_geometry::estimate_shell(&w.shape, dx, l as f64 * dx),
        };
        extend((a, b));
    }
    let (dmin, dmax) = match &f.domain {
        Some(d) if d.min.len() == D && d.max.len() == D => (
            std::array::from_fn(|i| d.min.get(i).copied().unwrap_or(0.0)),
            std::array::from_fn(|i| d.max.get(i).copied().unwrap_or(0.0)),
        ),
        _ => (lo, hi),
    };
    let cells = if (0..D).all(|d| dmin[d].is_finite() && dmax[d].is_finite()) {
        (0..D)
            .map(|d| ((dmax[d] - dmin[d]).abs() * 1.2 / dx).ceil().max(1.0))
            .product()
    } else {
        0.0
    };
    vec![
        Item {
            what: "fluid and wall particles",
            count: particles,
            bytes_each: BYTES_PER_PARTICLE[(D == 3) as usize],
        },
        Item {
            what: "grid cells",
            count: cells,
            bytes_each: BYTES_PER_CELL,
        },
    ]
}

/// Fluid-wall spacing below which the initial state counts as crowded (in dx): particles on one
/// lattice are at least dx apart.
const CROWDED: Real = 0.9;

/// The fluid particles closer than `CROWDED dx` to a particle of any of the wall `groups`: their
/// number, the closest distance and where; `None` if there are none. One cell list (`sph-core`'s)
/// per group, of cells 2 dx wide (fewer cells than the fluid's own grid), searched one cell out.
fn crowded<const D: usize>(
    fluid: &[Vect<D>],
    groups: &[&[Vect<D>]],
    dx: Real,
) -> Option<(usize, Real, Vect<D>)> {
    use rayon::prelude::*;
    let limit = CROWDED * dx;
    let mut best = vec![Real::INFINITY; fluid.len()];
    let bounds = |pts: &[Vect<D>], (lo, hi): (Vect<D>, Vect<D>)| {
        pts.iter()
            .fold((lo, hi), |(lo, hi), x| (lo.inf(x), hi.sup(x)))
    };
    let far = Vect::<D>::repeat(Real::INFINITY);
    let fluid_box = bounds(fluid, (far, -far));
    for walls in groups.iter().filter(|w| !w.is_empty()) {
        let (lo, hi) = bounds(walls, fluid_box);
        let mut grid = sph_core::grid::CellGrid::new(lo, hi, 2.0 * dx);
        grid.build(walls);
        best.par_iter_mut().zip(fluid).for_each(|(b, x)| {
            grid.for_each_candidate(x, |k| *b = b.min((walls[k] - x).norm()));
        });
    }
    let hits = best.iter().filter(|b| **b < limit).count();
    let (k, d) = best
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .filter(|(_, d)| **d < limit)?;
    Some((hits, *d, fluid[k]))
}

/// A box container's wall layers on the lattice anchored at `anchor` (sites `anchor + (i + 1/2) dx`):
/// the sites inside the box grown by `layers dx` on its closed faces and outside the box itself, the
/// rule of [`container_walls`] (which anchors the lattice at the grown box's `min`).
fn anchored_container<const D: usize>(
    inner: &Aabb<D>,
    anchor: [f64; 3],
    dx: f64,
    layers: usize,
    open: [(bool, bool); D],
) -> Vec<Vect<D>> {
    let thick = layers as f64 * dx;
    let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
    for d in 0..D {
        lo[d] = inner.min[d] as f64 - if open[d].0 { 0.0 } else { thick };
        hi[d] = inner.max[d] as f64 + if open[d].1 { 0.0 } else { thick };
    }
    let eps = 1e-3 * dx;
    spillway_geometry::lattice_sites(lo, hi, anchor, dx, D, |p| {
        (0..D).all(|d| p[d] > lo[d] + eps && p[d] < hi[d] - eps)
            && (0..D).any(|d| p[d] < inner.min[d] as f64 - eps || p[d] > inner.max[d] as f64 + eps)
    })
    .into_iter()
    .map(to_vect)
    .collect()
}

/// The lattice sites filling `shape`. A box on its own lattice (anchored at its `min`) is filled as
/// boxes always were, in the fluid's precision (`sph-core`'s `fill_box`), so a box case keeps its
/// particles bit for bit; any other shape through `spillway-geometry`.
fn fill_shape<const D: usize>(shape: &Shape, dx: f64) -> Vec<Vect<D>> {
    match shape.base {
        spillway_geometry::Primitive::Box { min, max } if min == shape.anchor => {
            let bx = Aabb::<D>::new(to_vect(min), to_vect(max));
            let pts = fill_box(&bx, dx as Real);
            if shape.minus.is_empty() {
                return pts;
            }
            // What is removed is decided on the f64 sites, as every other shape's fill decides.
            let n: Vec<usize> = (0..D)
                .map(|d| sites_across(bx.max[d] - bx.min[d], dx as Real))
                .collect();
            pts.into_iter()
                .enumerate()
                .filter(|(lin, _)| {
                    let mut rest = *lin;
                    let mut p = [0.0; 3];
                    for d in 0..D {
                        p[d] = min[d] + ((rest % n[d]) as f64 + 0.5) * dx;
                        rest /= n[d];
                    }
                    !shape.removed(p)
                })
                .map(|(_, x)| x)
                .collect()
        }
        _ => spillway_geometry::fill(shape, dx)
            .into_iter()
            .map(to_vect)
            .collect(),
    }
}

fn to_vect<const D: usize>(p: [f64; 3]) -> Vect<D> {
    Vect::<D>::from_fn(|d, _| p[d] as Real)
}

/// Resolves the walls' shapes and options (reads their files; makes no particle).
fn resolve_walls<const D: usize>(
    ck: &mut Checker,
    f: &crate::case::FluidSection,
    case_dir: &Path,
    default_layers: usize,
) -> Vec<Wall<D>> {
    let mut out = Vec::new();
    for (i, w) in f.walls.as_deref().unwrap_or_default().iter().enumerate() {
        let key = format!("fluid.walls[{i}]");
        let Some(shape) = spillway_geometry::resolve(ck, &key, &w.shape_spec(), D, case_dir) else {
            continue;
        };
        let mut open = [(false, false); D];
        let layers = match w.kind.unwrap() {
            WallKind::Solid => {
                if w.layers.is_some() || w.open.is_some() {
                    ck.error(
                        &key,
                        "`layers` and `open` apply to kind = \"container\" only",
                    );
                }
                None
            }
            WallKind::Container => {
                let layers = w.layers.map(|l| l as usize).unwrap_or(default_layers);
                if layers == 0 {
                    ck.error(&format!("{key}.layers"), "must be at least 1");
                    continue;
                }
                if layers < default_layers {
                    tracing::warn!("{key}: {layers} layers is thinner than the kernel support ({default_layers})");
                }
                let faces = w.open.as_deref().unwrap_or_default();
                if !faces.is_empty() && shape.as_box().is_none() {
                    ck.error(
                        &format!("{key}.open"),
                        "`open` names the faces of a box container; open another shape's container by \
                         `subtract`ing a shape from it",
                    );
                }
                for (k, face) in faces.iter().enumerate() {
                    let (axis, high) = face.axis_side();
                    if axis >= D {
                        ck.error(
                            &format!("{key}.open[{k}]"),
                            format!("a {D}D case has no z faces"),
                        );
                        continue;
                    }
                    if high {
                        open[axis].1 = true;
                    } else {
                        open[axis].0 = true;
                    }
                }
                Some(layers)
            }
        };
        out.push(Wall {
            index: i,
            shape,
            layers,
            open,
            group: w.group.clone(),
        });
    }
    out
}

fn build<const D: usize>(
    c: FluidCase,
    case_dir: PathBuf,
    mut ck: Checker,
) -> Result<Setup<D>, CaseError> {
    let f = &c.fluid;
    let dx = f.dx as Real;
    let h = (f.h_factor.unwrap() * f.dx) as Real;
    let kernel = Kernel::new(f.kernel.unwrap(), h, D);
    let default_layers = (kernel.support() / dx - 1e-4).ceil() as usize;
    let gravity: Vect<D> = vect_from(c.gravity.as_ref().unwrap());

    // Shapes first: they read their files but make no particle.
    let mut block_shapes: Vec<(usize, Shape)> = Vec::new();
    for (i, b) in f.blocks.iter().enumerate() {
        let key = format!("fluid.blocks[{i}]");
        if let Some(s) = spillway_geometry::resolve(&mut ck, &key, b, D, &case_dir) {
            block_shapes.push((i, s));
        }
    }
    let wall_shapes = resolve_walls::<D>(&mut ck, f, &case_dir, default_layers);

    // Size the case from its shapes before generating anything: an absurd spacing is refused here,
    // not by the allocator.
    if !spillway_infra::budget::check(
        &mut ck,
        "fluid.dx",
        &footprint::<D>(f, &block_shapes, &wall_shapes),
    ) {
        ck.finish()?;
        unreachable!("the budget check recorded its error");
    }
    let cell = f.dx.powi(D as i32);
    let mut produced = Vec::new();

    // Fluid blocks.
    let mut blocks: Vec<(usize, Vec<[f64; 3]>)> = Vec::new();
    for (i, shape) in &block_shapes {
        let key = format!("fluid.blocks[{i}]");
        let pts: Vec<[f64; 3]> = fill_shape::<D>(shape, f.dx)
            .into_iter()
            .map(|x| std::array::from_fn(|d| if d < D { x[d] as f64 } else { 0.0 }))
            .collect();
        if pts.is_empty() {
            ck.error(
                &key,
                format!(
                    "holds no particle at dx = {}: the shape must hold at least one lattice site \
                     (a box: every side at least dx)",
                    f.dx
                ),
            );
        }
        for (j, other) in &block_shapes[..blocks.len()] {
            let overlap = match (shape.as_box(), other.as_box()) {
                (Some(a), Some(b)) => Aabb::<D>::new(to_vect(a.0), to_vect(a.1))
                    .overlaps(&Aabb::new(to_vect(b.0), to_vect(b.1)), 1e-6 * dx),
                _ => pts.iter().any(|p| other.contains(*p)),
            };
            if overlap {
                ck.error(&key, format!("overlaps fluid.blocks[{j}]"));
            }
        }
        produced.push(Produced {
            key,
            shape: shape.describe(),
            how: "filled".into(),
            count: pts.len(),
            measure: shape.measure(),
            cell,
        });
        blocks.push((*i, pts));
    }

    // Walls: the particles and the regions they fill (for the overlap check); a moving group's
    // particles apart, per group.
    let mut walls: Vec<Vect<D>> = Vec::new();
    let mut grouped: Vec<(String, Vec<Vect<D>>)> = Vec::new();
    for w in &wall_shapes {
        let key = format!("fluid.walls[{}]", w.index);
        let pts: Vec<Vect<D>> = match (w.layers, w.box_container()) {
            (None, _) => fill_shape::<D>(&w.shape, f.dx),
            (Some(l), Some(inner)) => match w.shape.as_box() {
                // A box container on a lattice of its own `anchor` (not its `min`): the same walls
                // on that lattice, so a fluid block with the same anchor lines up with them.
                Some((min, _)) if min != w.shape.anchor => {
                    anchored_container(&inner, w.shape.anchor, f.dx, l, w.open)
                }
                _ => container_walls(&inner, dx, l, w.open),
            },
            (Some(l), None) => spillway_geometry::shell(&w.shape, f.dx, l as f64 * f.dx)
                .into_iter()
                .map(to_vect)
                .collect(),
        };
        if pts.is_empty() {
            ck.error(&key, "holds no particle: every side must be at least dx");
        }
        produced.push(Produced {
            key,
            shape: w.shape.describe(),
            how: match w.layers {
                None => "filled".into(),
                Some(l) => format!("{l} layers outside"),
            },
            count: pts.len(),
            measure: if w.layers.is_none() {
                w.shape.measure()
            } else {
                None
            },
            cell,
        });
        match &w.group {
            None => walls.extend(pts),
            Some(g) => match grouped.iter_mut().find(|(n, _)| n == g) {
                Some((_, v)) => v.extend(pts),
                None => grouped.push((g.clone(), pts)),
            },
        }
    }
    let moving = resolve_moving::<D>(&mut ck, &c, &case_dir, &wall_shapes, grouped);
    for ((bi, pts), (_, bshape)) in blocks.iter().zip(&block_shapes) {
        for w in &wall_shapes {
            let hits = match (
                bshape.as_box(),
                w.box_container().is_some() || w.shape.as_box().is_some(),
            ) {
                // Boxes against boxes: by their extents, as always.
                (Some((bmin, bmax)), true) => {
                    let b = Aabb::<D>::new(to_vect(bmin), to_vect(bmax));
                    let (lo, hi) = w.extent(f.dx);
                    let outer = Aabb::<D>::new(to_vect(lo), to_vect(hi));
                    let tol = 1e-6 * dx;
                    b.overlaps(&outer, tol)
                        && match w.box_container() {
                            None => true,
                            Some(inner) => {
                                let room = inner.grown(tol);
                                !(room.contains(&b.min, 0.0) && room.contains(&b.max, 0.0))
                            }
                        }
                }
                // Any other shape: by the particles.
                _ => pts.iter().any(|p| w.holds(*p, f.dx)),
            };
            if hits {
                ck.error(
                    &format!("fluid.blocks[{bi}]"),
                    format!(
                        "overlaps the wall particles of fluid.walls[{}] (subtract the wall's shape from the block)",
                        w.index
                    ),
                );
            }
        }
    }

    let fluid: Vec<Vect<D>> = blocks
        .iter()
        .flat_map(|(_, p)| p.iter().map(|x| to_vect(*x)))
        .collect();
    if fluid.is_empty() && !ck.has_error("fluid.blocks") {
        ck.error("fluid.blocks", "the blocks hold no fluid particle");
    }
    let groups: Vec<&[Vect<D>]> = std::iter::once(&walls[..])
        .chain(moving.iter().map(|g| &g.rest[..]))
        .collect();
    if let Some((n, closest, at)) = crowded(&fluid, &groups, f.dx as Real) {
        tracing::warn!(
            "case `{}`: {n} fluid particles lie closer than {CROWDED} dx to a wall particle (the closest \
             {:.2} dx, near {:?} m): the blocks and the walls are not on one lattice, and the \
             summation density starts up to tens of percent high there; give them one `anchor` \
             (cases/README.md, Shapes)",
            c.name,
            closest / f.dx as Real,
            at.as_slice()
        );
    }

    // Domain.
    let block_boxes = block_shapes.iter().map(|(_, s)| {
        let (a, b) = s.bounds();
        Aabb::<D>::new(to_vect(a), to_vect(b))
    });
    let wall_boxes = wall_shapes.iter().map(|w| {
        let (a, b) = w.extent(f.dx);
        Aabb::<D>::new(to_vect(a), to_vect(b))
    });
    let swept = moving::swept_box(&moving, c.end_time);
    let mut all = block_boxes.chain(wall_boxes).chain(swept);
    let bbox = all.next().map(|first| all.fold(first, |a, b| a.union(&b)));
    let domain = match &f.domain {
        Some(d) => {
            let dom = check_box::<D>(&mut ck, "fluid.domain", &d.min, &d.max);
            if let Some(dom) = dom {
                for (i, s) in &block_shapes {
                    let (a, b) = s.bounds();
                    if !dom.contains(&to_vect(a), 1e-6 * dx)
                        || !dom.contains(&to_vect(b), 1e-6 * dx)
                    {
                        ck.error(
                            &format!("fluid.blocks[{i}]"),
                            "lies (partly) outside fluid.domain",
                        );
                    }
                }
                moving::check_inside(
                    &mut ck,
                    "fluid.motion",
                    &motion_index(&c),
                    &moving,
                    c.end_time,
                    &dom,
                    "fluid.domain",
                );
            }
            dom
        }
        None => bbox.map(|b| {
            let size = (b.max - b.min).max();
            b.grown(0.1 * size)
        }),
    };

    // The structure's cell-list box (coupled runs): inside the domain.
    let structure_region = match (&f.structure_region, &domain) {
        (Some(r), Some(dom)) => {
            let b = check_box::<D>(&mut ck, "fluid.structure_region", &r.min, &r.max);
            if let Some(b) = b {
                if !dom.contains(&b.min, 1e-6 * dx) || !dom.contains(&b.max, 1e-6 * dx) {
                    ck.error(
                        "fluid.structure_region",
                        "lies (partly) outside fluid.domain (the box the neighbour grid covers)",
                    );
                }
                moving::check_inside(
                    &mut ck,
                    "fluid.motion",
                    &motion_index(&c),
                    &moving,
                    c.end_time,
                    &b,
                    "fluid.structure_region",
                );
            }
            b
        }
        _ => None,
    };

    // Sound speed: c0 = 10 sqrt(2 |g| H), H the fluid's initial extent along gravity.
    let c0 = match f.sound_speed {
        Some(c) => c,
        None => {
            let g = gravity.norm() as f64;
            let height = if g > 0.0 && !fluid.is_empty() {
                let dir = gravity / gravity.norm();
                let heights = fluid.iter().map(|x| -(x.dot(&dir)) as f64);
                let (lo, hi) = heights.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(v), h.max(v))
                });
                hi - lo + f.dx
            } else {
                0.0
            };
            if g * height <= 0.0 {
                if !ck.has_error("fluid") {
                    ck.error(
                        "fluid.sound_speed",
                        "is required when gravity is zero (no hydrostatic scale to derive it from)",
                    );
                }
                0.0
            } else {
                10.0 * (2.0 * g * height).sqrt()
            }
        }
    };

    // References of probes.
    let mut references = Vec::new();
    let mut names: Vec<&str> = Vec::new();
    for (i, p) in f.probes.as_deref().unwrap_or_default().iter().enumerate() {
        let key = format!("fluid.probes[{i}]");
        if p.name.is_empty() || p.name.contains([',', '"', '\n', ' ']) || p.name == "t" {
            ck.error(
                &format!("{key}.name"),
                format!(
                    "`{}` is not a usable column name (no spaces, commas or quotes; not `t`)",
                    p.name
                ),
            );
        }
        if names.contains(&p.name.as_str()) {
            ck.error(
                &format!("{key}.name"),
                format!("a probe named `{}` already exists", p.name),
            );
        }
        names.push(&p.name);
        match p.kind {
            ProbeKind::Pressure | ProbeKind::Elevation => match &p.point {
                Some(pt) => {
                    ck.vector(&format!("{key}.point"), pt, D);
                }
                None => ck.error(
                    &format!("{key}.point"),
                    "missing key (a pressure or elevation probe needs its point)",
                ),
            },
            ProbeKind::WallForce => {
                match (&p.region, &p.group) {
                    (Some(b), None) => {
                        check_box::<D>(&mut ck, &format!("{key}.region"), &b.min, &b.max);
                    }
                    (Some(_), Some(_)) => ck.error(
                        &format!("{key}.group"),
                        "give `region` or `group`, not both",
                    ),
                    (None, Some(_)) => {}
                    (None, None) => ck.error(
                        &format!("{key}.region"),
                        "missing key (a wall-force probe needs its region, or the `group` of moving walls it sums)",
                    ),
                }
                if p.axis.map(|a| a.index() >= D).unwrap_or(false) {
                    ck.error(
                        &format!("{key}.axis"),
                        format!("a {D}D case has no such axis"),
                    );
                }
            }
            ProbeKind::Front => {
                if p.axis.map(|a| a.index() >= D).unwrap_or(false) {
                    ck.error(
                        &format!("{key}.axis"),
                        format!("a {D}D case has no such axis"),
                    );
                }
                if p.point.is_some() {
                    ck.error(&format!("{key}.point"), "a front probe takes no point");
                }
                if p.group.is_some() {
                    ck.error(&format!("{key}.group"), "a front probe takes no group");
                }
            }
        }
        if let Some(g) = &p.group {
            if !moving.iter().any(|m| m.name() == g) {
                ck.error(
                    &format!("{key}.group"),
                    format!("no moving group is named `{g}` (a group is the `group` of walls that a [[fluid.motion]] moves)"),
                );
            }
        }
        let mut series = Vec::new();
        for (k, r) in p
            .references
            .as_deref()
            .unwrap_or_default()
            .iter()
            .enumerate()
        {
            match ReferenceSeries::load(r, &case_dir) {
                Ok(s) => series.push(s),
                Err(e) => ck.error(&format!("{key}.references[{k}].file"), e),
            }
            if let Some(range) = &r.compare_range {
                if range.len() != 2 || range[0] > range[1] {
                    ck.error(
                        &format!("{key}.references[{k}].compare_range"),
                        "must be [start, end] with start <= end",
                    );
                }
            }
        }
        references.push(series);
    }

    ck.finish()?;
    let numerics = c.numerics();
    let rho0 = f.density.unwrap() as Real;
    let mass = (rho0 as f64 / lattice_sum(&kernel, dx, D)) as Real;
    let params = FluidParams {
        dx,
        kernel,
        rho0,
        c0: c0 as Real,
        gamma: f.gamma.unwrap() as Real,
        nu: f.viscosity.unwrap() as Real,
        alpha: numerics.artificial_viscosity.unwrap() as Real,
        delta: numerics.delta.unwrap() as Real,
        eta2: (0.1 * h) * (0.1 * h),
        mass,
        gravity,
        density: numerics.density.unwrap(),
        wall_pressure: numerics.wall_pressure.unwrap(),
        structure_pressure: numerics.structure_pressure.unwrap(),
        wall_velocity: numerics.wall_velocity.unwrap(),
        pressure_gradient: numerics.pressure_gradient.unwrap(),
        shifting: numerics.shifting.unwrap(),
        riemann: numerics.riemann.unwrap(),
        shifting_coefficient: numerics.shifting_coefficient.unwrap() as Real,
        cfl: numerics.cfl.unwrap() as Real,
        reorder_every: numerics.reorder_every.unwrap(),
        structure_region,
        moving_reach: None,
    };
    let mut case = c;
    case.fluid.sound_speed = Some(c0);
    for w in case.fluid.walls.iter_mut().flatten() {
        if w.kind == Some(WallKind::Container) {
            w.layers.get_or_insert(default_layers as u32);
        }
    }
    Ok(Setup {
        case,
        case_dir,
        params,
        fluid,
        walls,
        moving,
        domain: domain.expect("checked"),
        references,
        produced,
    })
}

/// The index in `[[fluid.motion]]` of the motion of group `name`.
fn motion_index(c: &FluidCase) -> impl Fn(&str) -> usize + '_ {
    move |name| {
        c.fluid
            .motion
            .iter()
            .flatten()
            .position(|m| m.group == name)
            .unwrap_or(0)
    }
}

/// The moving groups: each `[[fluid.motion]]` resolved against the walls' groups, with its particles.
/// A group that no motion moves is refused at its first wall's `group`.
fn resolve_moving<const D: usize>(
    ck: &mut Checker,
    c: &FluidCase,
    case_dir: &Path,
    walls: &[Wall<D>],
    grouped: Vec<(String, Vec<Vect<D>>)>,
) -> Vec<MovingGroup<D>> {
    let specs = c.fluid.motion.as_deref().unwrap_or_default();
    let names: Vec<String> = grouped.iter().map(|(n, _)| n.clone()).collect();
    for (name, _) in &grouped {
        if !specs.iter().any(|m| &m.group == name) {
            let w = walls
                .iter()
                .find(|w| w.group.as_deref() == Some(name.as_str()))
                .map(|w| w.index)
                .unwrap_or(0);
            ck.error(
                &format!("fluid.walls[{w}].group"),
                format!("no [[fluid.motion]] moves group `{name}` (a fixed wall needs no group)"),
            );
        }
    }
    let motions = spillway_geometry::resolve_motion(ck, "fluid.motion", specs, &names, D, case_dir);
    let mut out = Vec::new();
    let mut offset = 0;
    for m in motions.into_iter().flatten() {
        let rest = grouped
            .iter()
            .find(|(n, _)| *n == m.group)
            .map(|(_, p)| p.clone())
            .unwrap_or_default();
        let n = rest.len();
        out.push(MovingGroup {
            motion: m,
            rest,
            offset,
        });
        offset += n;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted(mut v: Vec<Vect<2>>) -> Vec<[i64; 2]> {
        let mut k: Vec<[i64; 2]> = v
            .drain(..)
            .map(|x| [(x[0] * 1e5).round() as i64, (x[1] * 1e5).round() as i64])
            .collect();
        k.sort();
        k
    }

    #[test]
    fn an_anchored_box_container_is_the_container_on_its_lattice() {
        let inner = Aabb::<2>::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.1, 0.08));
        let open = [(false, false), (false, true)];
        // Anchored at its own min: the particles of the unanchored container.
        let a = anchored_container(&inner, [0.0, 0.0, 0.0], 0.01, 3, open);
        assert_eq!(sorted(a), sorted(container_walls(&inner, 0.01, 3, open)));
        // A width that is no multiple of dx (0.103), anchored on its right face: the right wall's first
        // layer sits dx/2 outside that face, the left one where that lattice first leaves x = 0
        // (0.103 - 10.5 dx = -0.002), and the walls are as thick as ever.
        let inner = Aabb::<2>::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.103, 0.08));
        let w = anchored_container(&inner, [0.103, 0.0, 0.0], 0.01, 3, open);
        let right = w
            .iter()
            .filter(|x| x[0] > 0.103)
            .map(|x| x[0])
            .fold(1.0, f32::min);
        assert!((right - 0.108).abs() < 1e-6, "first right layer at {right}");
        let left = w
            .iter()
            .filter(|x| x[0] < 0.0)
            .map(|x| x[0])
            .fold(-1.0, f32::max);
        assert!((left + 0.002).abs() < 1e-6, "first left layer at {left}");
        assert!(w.iter().all(|x| !inner.contains(x, -1e-6)));
        // 3 layers under the floor across the grown width, 3 on each side up the open top.
        let floor = w.iter().filter(|x| x[1] < 0.0).count();
        assert_eq!(floor, 3 * (10 + 6));
        assert_eq!(w.len() - floor, 2 * 3 * 8);
    }

    #[test]
    fn fluid_off_the_walls_lattice_is_crowded() {
        let dx = 0.01;
        let inner = Aabb::<2>::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.103, 0.08));
        let open = [(false, false), (false, true)];
        let walls = container_walls(&inner, dx, 3, open);
        // The water on the walls' lattice: never closer than dx.
        let on = fill_box(&inner, dx);
        assert!(crowded(&on, &[&walls], dx).is_none());
        // The same water moved 0.3 dx (as anchored on the right face, 0.103): its last column 0.7 dx
        // from the right wall's first layer (at 0.105), 8 particles high.
        let off: Vec<Vect<2>> = on
            .iter()
            .map(|x| Vect::<2>::new(x[0] + 0.003, x[1]))
            .collect();
        let (n, closest, at) = crowded(&off, &[&walls], dx).expect("crowded");
        assert_eq!(n, 8);
        assert!((closest - 0.007).abs() < 1e-6, "closest {closest}");
        assert!((at[0] - 0.098).abs() < 1e-6);
    }
}
