//! Probes: named quantities sampled from the particle state into `probes.csv`, at probe times only:
//! `O(N)` scans of the state, and for wall forces a cell list built for the sample.

use sph_core::grid::CellGrid;
use sph_core::lattice::Aabb;
use sph_core::{vect_from, Real, Vect};

use std::ops::Range;

use spillway_geometry::Motion;

use crate::case::{PressureGradient, ProbeKind, ProbeSpec};
use crate::cpu::{wall_pair, PairConsts};
use crate::moving::MovingGroup;
use crate::physics::correction::{add_moment, correction, Mat};
use crate::physics::params::FluidParams;
use crate::state::{FluidState, WallState};

/// A probe ready to sample.
#[derive(Clone, Debug)]
pub enum Probe<const D: usize> {
    /// Surge front along `axis` (m).
    Front {
        /// Axis index.
        axis: usize,
        /// Minimum fluid neighbours for a particle to count.
        min_neighbours: u32,
    },
    /// Pressure at a point (Pa).
    Pressure {
        /// The point (at t = 0 where it follows a group).
        point: Vect<D>,
        /// The moving group's motion it follows.
        follow: Option<Motion>,
    },
    /// Free-surface height on the vertical line through a point (m).
    Elevation {
        /// A point of the line (its last component is ignored).
        point: Vect<D>,
        /// The moving group's motion it follows.
        follow: Option<Motion>,
    },
    /// Fluid force on the wall particles in a box, or of a moving group (N, or N/m in 2D).
    WallForce {
        /// The box.
        region: Option<Aabb<D>>,
        /// The group's wall indices.
        range: Option<Range<usize>>,
        /// Component.
        axis: usize,
    },
}

/// Cell lists for wall-force probes: over the fluid, and, where the pressure gradient is corrected,
/// over the walls with the fluid particles' `B` recomputed from the state (each once per sample, when
/// a probed wall first needs it).
struct Grids<const D: usize> {
    fluid: CellGrid<D>,
    corrected: Option<Corrections<D>>,
}

/// The walls' cell list and the fluid particles' `B` computed so far in this sample.
struct Corrections<const D: usize> {
    walls: CellGrid<D>,
    b: std::cell::RefCell<Vec<Option<Mat<D>>>>,
}

impl<const D: usize> Corrections<D> {
    /// Fluid particle `i`'s `B` (computed on first use).
    fn of(
        &self,
        i: usize,
        state: &FluidState<D>,
        walls: &WallState<D>,
        params: &FluidParams<D>,
        fluid_grid: &CellGrid<D>,
    ) -> Mat<D> {
        *self.b.borrow_mut()[i]
            .get_or_insert_with(|| correction_at(i, state, walls, params, fluid_grid, &self.walls))
    }
}

/// Fluid particle `i`'s correction matrix `B_i` from the state (the backend's, to round-off: the
/// same neighbours summed in another order).
fn correction_at<const D: usize>(
    i: usize,
    state: &FluidState<D>,
    walls: &WallState<D>,
    params: &FluidParams<D>,
    fluid_grid: &CellGrid<D>,
    wall_grid: &CellGrid<D>,
) -> Mat<D> {
    let k = params.kernel;
    let s2 = k.support() * k.support();
    let xi = state.pos[i];
    let mut m = Mat::<D>::zeros();
    fluid_grid.for_each_candidate(&xi, |j| {
        let r = xi - state.pos[j];
        let r2 = r.norm_squared();
        if r2 < s2 && j != i {
            add_moment(
                &mut m,
                &r,
                params.mass / state.rho[j],
                k.grad_factor(r2.sqrt()),
            );
        }
    });
    wall_grid.for_each_candidate(&xi, |j| {
        let r = xi - walls.pos[j];
        let r2 = r.norm_squared();
        if r2 < s2 {
            let v = params.mass * walls.scale(j) / walls.rho[j];
            add_moment(&mut m, &r, v, k.grad_factor(r2.sqrt()));
        }
    });
    correction(&m)
}

/// `point` moved by `follow` to time `t`.
fn followed<const D: usize>(point: &Vect<D>, follow: &Option<Motion>, t: f64) -> Vect<D> {
    match follow {
        None => *point,
        Some(m) => {
            let x0: [f64; 3] = std::array::from_fn(|d| if d < D { point[d] as f64 } else { 0.0 });
            let x = m.pose(t).apply(m.pivot, m.axis, x0).0;
            Vect::<D>::from_fn(|d, _| x[d] as Real)
        }
    }
}

impl<const D: usize> Probe<D> {
    /// The probes of a checked case (`fluid.probes`), in order.
    pub fn of_case(setup: &crate::setup::Setup<D>) -> Vec<Self> {
        setup
            .case
            .fluid
            .probes
            .iter()
            .flatten()
            .map(|s| Self::from_spec(s, &setup.moving, setup.walls.len()))
            .collect()
    }

    /// From a checked spec of a case whose moving groups are `moving`, after `n_fixed` fixed walls.
    pub fn from_spec(spec: &ProbeSpec, moving: &[MovingGroup<D>], n_fixed: usize) -> Self {
        let follow = spec.group.as_ref().map(|g| {
            moving
                .iter()
                .find(|m| m.name() == g)
                .expect("checked")
                .motion
                .clone()
        });
        match spec.kind {
            ProbeKind::WallForce => Probe::WallForce {
                region: spec
                    .region
                    .as_ref()
                    .map(|b| Aabb::new(vect_from(&b.min), vect_from(&b.max))),
                range: spec
                    .group
                    .as_ref()
                    .map(|g| crate::moving::group_range(moving, n_fixed, g).expect("checked")),
                axis: spec.axis.map(|a| a.index()).unwrap_or(0),
            },
            ProbeKind::Front => Probe::Front {
                axis: spec.axis.map(|a| a.index()).unwrap_or(0),
                min_neighbours: spec.min_neighbours.unwrap_or(1),
            },
            ProbeKind::Pressure => Probe::Pressure {
                point: vect_from(spec.point.as_deref().unwrap_or_default()),
                follow,
            },
            ProbeKind::Elevation => Probe::Elevation {
                point: vect_from(spec.point.as_deref().unwrap_or_default()),
                follow,
            },
        }
    }

    /// Every probe's value for `state` at time `t`, in order. The cell list over the fluid that
    /// wall-force probes search is built once per sample (over `domain`, the case's grid box), and only
    /// if one needs it.
    pub fn sample_all(
        probes: &[Self],
        state: &FluidState<D>,
        walls: &WallState<D>,
        params: &FluidParams<D>,
        domain: &Aabb<D>,
        t: f64,
    ) -> Vec<f64> {
        let grid_of = |pos: &[Vect<D>]| {
            let mut g = CellGrid::with_reach(domain.min, domain.max, params.kernel.support(), 2);
            g.build(pos);
            g
        };
        let grids = probes
            .iter()
            .any(|p| matches!(p, Probe::WallForce { .. }))
            .then(|| Grids {
                fluid: grid_of(&state.pos),
                corrected: (params.pressure_gradient == PressureGradient::Corrected).then(|| {
                    Corrections {
                        walls: grid_of(&walls.pos),
                        b: std::cell::RefCell::new(vec![None; state.len()]),
                    }
                }),
            });
        probes
            .iter()
            .map(|p| p.sample(state, walls, params, grids.as_ref(), t))
            .collect()
    }

    /// The probe's value for `state`; NaN where it is undefined (no fluid there). `grids` are cell
    /// lists over `state`'s fluid positions (and the walls', for the corrected gradient), needed by
    /// wall-force probes only.
    fn sample(
        &self,
        state: &FluidState<D>,
        walls: &WallState<D>,
        params: &FluidParams<D>,
        grids: Option<&Grids<D>>,
        t: f64,
    ) -> f64 {
        match self {
            Probe::WallForce {
                region,
                range,
                axis,
            } => {
                let grids = grids.expect("sample_all builds the grids for wall-force probes");
                let grid = &grids.fluid;
                let k = params.kernel;
                let s2 = k.support() * k.support();
                let c = PairConsts::new(params);
                let mut total = 0.0f64;
                for w in range.clone().unwrap_or(0..walls.len()) {
                    let xw = walls.pos[w];
                    if region.as_ref().is_some_and(|r| !r.contains(&xw, 0.0)) {
                        continue;
                    }
                    let mut a = Vect::<D>::zeros();
                    grid.for_each_candidate(&xw, |i| {
                        let r = state.pos[i] - xw;
                        if r.norm_squared() < s2 {
                            let rho = state.rho[i];
                            wall_pair(
                                &mut a,
                                &c,
                                r,
                                k.grad_factor(r.norm()),
                                (state.vel[i], rho, state.p[i], 1.0 / rho),
                                (
                                    walls.vel[w],
                                    walls.vel_visc[w],
                                    walls.rho[w],
                                    walls.p[w],
                                    walls.scale(w),
                                ),
                                grids
                                    .corrected
                                    .as_ref()
                                    .map(|c| c.of(i, state, walls, params, grid))
                                    .as_ref(),
                            );
                        }
                    });
                    total -= (params.mass * a[*axis]) as f64;
                }
                total
            }
            Probe::Front {
                axis,
                min_neighbours,
            } => {
                let mut best = Real::NEG_INFINITY;
                for (x, n) in state.pos.iter().zip(&state.neighbours) {
                    if *n >= *min_neighbours {
                        best = best.max(x[*axis]);
                    }
                }
                if best.is_finite() {
                    (best + 0.5 * params.dx) as f64
                } else {
                    f64::NAN
                }
            }
            Probe::Elevation { point, follow } => {
                elevation(state, params, &followed(point, follow, t))
            }
            Probe::Pressure { point, follow } => {
                let point = &followed(point, follow, t);
                let k = params.kernel;
                let s2 = k.support() * k.support();
                let (mut sw, mut spw) = (0.0f64, 0.0f64);
                for (x, p) in state.pos.iter().zip(&state.p) {
                    let r2 = (x - point).norm_squared();
                    if r2 < s2 {
                        let w = k.w(r2.sqrt()) as f64;
                        sw += w;
                        spw += w * *p as f64;
                    }
                }
                if sw > 0.0 {
                    spw / sw
                } else {
                    0.0
                }
            }
        }
    }
}

/// The particles a set of probes reads at one time, as boxes: every fluid particle that enters a
/// probe's value lies in a fluid box, every wall particle in a wall box; and, for each front probe,
/// the particle furthest along its axis among those with enough neighbours. A run on ranks gathers
/// only these on rank 0 for its probes (`crate::ranks`): a probe's value sums the same particles in
/// the same (id) order as from every particle, so it has the same bits.
#[derive(Clone, Debug, Default)]
pub struct Footprint<const D: usize> {
    /// Boxes of the fluid particles read.
    pub fluid: Vec<Aabb<D>>,
    /// Boxes of the wall particles read.
    pub walls: Vec<Aabb<D>>,
    /// Front probes: (axis, minimum neighbours).
    pub fronts: Vec<(usize, u32)>,
}

impl<const D: usize> Footprint<D> {
    /// The footprint of `probes` at time `t`, the wall particles at `walls` (every one, in the order
    /// of the run's walls: the fixed ones, then the moving ones).
    pub fn of(
        probes: &[Probe<D>],
        t: f64,
        walls: (&[Vect<D>], &[Vect<D>]),
        params: &FluidParams<D>,
    ) -> Self {
        let s = params.kernel.support();
        // every box 1% of a support wider than the reach: a particle the probe counts (its distance
        // compared in f32) is then inside whatever the rounding of the box's corners; an extra
        // particle beyond the reach adds nothing
        let pad = 0.01 * s;
        let around = |x: &Vect<D>, r: Real| Aabb {
            min: x.map(|c| c - r - pad),
            max: x.map(|c| c + r + pad),
        };
        let mut fp = Self::default();
        for p in probes {
            match p {
                Probe::Front {
                    axis,
                    min_neighbours,
                } => fp.fronts.push((*axis, *min_neighbours)),
                Probe::Pressure { point, follow } => {
                    fp.fluid.push(around(&followed(point, follow, t), s))
                }
                Probe::Elevation { point, follow } => {
                    let mut b = around(&followed(point, follow, t), s);
                    b.min[D - 1] = Real::NEG_INFINITY;
                    b.max[D - 1] = Real::INFINITY;
                    fp.fluid.push(b);
                }
                Probe::WallForce { region, range, .. } => {
                    // the probed walls' box, grown by the reach of a wall's force: the fluid within a
                    // support; with the corrected gradient, their neighbours' correction matrices
                    // (fluid and walls within a support of those)
                    let mut b: Option<Aabb<D>> = None;
                    let probed = range.clone().unwrap_or(0..walls.0.len() + walls.1.len());
                    for x in walls
                        .0
                        .iter()
                        .chain(walls.1)
                        .skip(probed.start)
                        .take(probed.len())
                    {
                        if region.as_ref().is_some_and(|r| !r.contains(x, 0.0)) {
                            continue;
                        }
                        let b = b.get_or_insert(Aabb { min: *x, max: *x });
                        b.min = b.min.inf(x);
                        b.max = b.max.sup(x);
                    }
                    let reach = match params.pressure_gradient {
                        PressureGradient::Corrected => 2.0 * s,
                        _ => s,
                    };
                    if let Some(b) = b {
                        let grown = Aabb {
                            min: b.min.map(|c| c - reach - pad),
                            max: b.max.map(|c| c + reach + pad),
                        };
                        fp.fluid.push(grown);
                        fp.walls.push(grown);
                    }
                }
            }
        }
        fp
    }

    /// Whether a fluid particle at `x` may enter a probe (the fronts' particles aside).
    pub fn reads_fluid(&self, x: &Vect<D>) -> bool {
        self.fluid.iter().any(|b| b.contains(x, 0.0))
    }

    /// Whether a wall particle at `x` may enter a probe.
    pub fn reads_wall(&self, x: &Vect<D>) -> bool {
        self.walls.iter().any(|b| b.contains(x, 0.0))
    }
}

/// Every probe's value at time `t` from `backend`: from the particles the backend gathers for them
/// where it can ([`crate::backend::FluidBackend::sample_probes`], a run on ranks), else from its
/// state.
pub fn sample_from<const D: usize, B: crate::backend::FluidBackend<D>>(
    backend: &mut B,
    probes: &[Probe<D>],
    params: &FluidParams<D>,
    domain: &Aabb<D>,
    t: f64,
) -> Vec<f64> {
    if probes.is_empty() {
        return Vec::new();
    }
    match backend.sample_probes(probes, params, domain, t) {
        Some(v) => v,
        None => {
            let (f, w) = backend.state();
            Probe::sample_all(probes, f, w, params, domain, t)
        }
    }
}

/// The free-surface height on the vertical (last-axis) line through `point`: the highest point of the
/// line where the fluid fraction `C(z) = sum_j (m / rho_j) W(x - x_j)` reaches 1/2 (1 inside the fluid,
/// 0 outside; 1/2 on a flat free surface, where the kernel's support is half filled). Marches down from
/// above the highest fluid particle near the line in steps of `dx/4`, then bisects the crossing to
/// `1e-4 dx`. NaN when no fluid lies within the kernel support of the line.
fn elevation<const D: usize>(
    state: &FluidState<D>,
    params: &FluidParams<D>,
    point: &Vect<D>,
) -> f64 {
    let k = params.kernel;
    let s = k.support();
    let v = D - 1;
    let horizontal = |x: &Vect<D>| (0..v).map(|d| (x[d] - point[d]).powi(2)).sum::<Real>();
    let near: Vec<(Vect<D>, f64)> = state
        .pos
        .iter()
        .zip(&state.rho)
        .filter(|(x, _)| horizontal(x) < s * s)
        .map(|(x, rho)| (*x, (params.mass / *rho) as f64))
        .collect();
    if near.is_empty() {
        return f64::NAN;
    }
    let fraction = |z: f64| -> f64 {
        let mut q = *point;
        q[v] = z as Real;
        near.iter()
            .map(|(x, vol)| {
                let r = (x - q).norm();
                if r < s {
                    vol * k.w(r) as f64
                } else {
                    0.0
                }
            })
            .sum()
    };
    let top = near
        .iter()
        .map(|(x, _)| x[v])
        .fold(Real::NEG_INFINITY, Real::max) as f64
        + s as f64;
    let bottom = near
        .iter()
        .map(|(x, _)| x[v])
        .fold(Real::INFINITY, Real::min) as f64
        - s as f64;
    let step = 0.25 * params.dx as f64;
    let mut hi = top;
    let mut z = top - step;
    while z > bottom {
        if fraction(z) >= 0.5 {
            // The crossing lies in [z, hi]: bisect.
            let mut lo = z;
            while hi - lo > 1e-4 * params.dx as f64 {
                let mid = 0.5 * (lo + hi);
                if fraction(mid) >= 0.5 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return 0.5 * (lo + hi);
        }
        hi = z;
        z -= step;
    }
    f64::NAN
}
