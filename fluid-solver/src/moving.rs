//! Moving walls: wall groups with a prescribed rigid motion (`[[fluid.motion]]`,
//! `spillway_geometry::motion`). A backend holds them as structure particles (the moving wall
//! particles of `cpu::structure` and `gpu::structure`), after the fixed walls and before a coupled
//! run's solid: each step places them at their exact pose at the step's end time, with the pose's
//! velocity and acceleration, so they enter the wall pressure (the Adami pressure's `a_w`), the
//! no-slip velocity and the density sums wherever the fixed walls do. Only the structure's cell list
//! is rebuilt as they move.

use std::ops::Range;

use sph_core::lattice::Aabb;
use sph_core::{Real, Vect};
use spillway_geometry::Motion;
use spillway_infra::case::Checker;

use crate::physics::params::FluidParams;
use crate::setup::Setup;
use crate::state::StructureMotion;

/// The parameters of a standalone run of `setup`: without a `fluid.structure_region`, only the fixed
/// walls near the box the moving walls' path sweeps to the end time (grown by a kernel support) have
/// their wall sums recomputed as they move.
pub fn standalone_params<const D: usize>(setup: &Setup<D>) -> FluidParams<D> {
    let mut p = setup.params.clone();
    if p.structure_region.is_none() {
        p.moving_reach =
            swept_box(&setup.moving, setup.case.end_time).map(|b| b.grown(p.kernel.support()));
    }
    p
}

/// A moving wall group: its motion and its particles at rest (t = 0).
#[derive(Clone, Debug)]
pub struct MovingGroup<const D: usize> {
    /// The resolved motion (its `group` is the group's name).
    pub motion: Motion,
    /// The group's wall particles at t = 0.
    pub rest: Vec<Vect<D>>,
    /// Where its particles sit among the moving walls (all groups, in case order).
    pub offset: usize,
}

impl<const D: usize> MovingGroup<D> {
    /// The group's name.
    pub fn name(&self) -> &str {
        &self.motion.group
    }

    /// The corners of its rest particles' bounding box at time `t` (a rigid motion keeps the
    /// particles inside the moved corners' convex hull).
    fn corners_at(&self, t: f64) -> Vec<[f64; 3]> {
        let (lo, hi) = bounds(&self.rest);
        let pose = self.motion.pose(t);
        (0..1usize << D)
            .map(|c| {
                let x0: [f64; 3] = std::array::from_fn(|d| {
                    if d >= D {
                        0.0
                    } else if c >> d & 1 == 1 {
                        hi[d]
                    } else {
                        lo[d]
                    }
                });
                pose.apply(self.motion.pivot, self.motion.axis, x0).0
            })
            .collect()
    }
}

fn bounds<const D: usize>(pts: &[Vect<D>]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for d in 0..D {
        lo[d] = pts
            .iter()
            .map(|x| x[d] as f64)
            .fold(f64::INFINITY, f64::min);
        hi[d] = pts
            .iter()
            .map(|x| x[d] as f64)
            .fold(f64::NEG_INFINITY, f64::max);
    }
    (lo, hi)
}

/// The moving walls' state at time `t`, every group in order, appended to `out`: positions in f64
/// from the rest positions, rounded once to the fluid's precision.
pub fn append_state<const D: usize>(
    groups: &[MovingGroup<D>],
    t: f64,
    out: &mut StructureMotion<D>,
) {
    for g in groups {
        let pose = g.motion.pose(t);
        for x in &g.rest {
            let x0: [f64; 3] = std::array::from_fn(|d| if d < D { x[d] as f64 } else { 0.0 });
            let (x, v, a) = pose.apply(g.motion.pivot, g.motion.axis, x0);
            out.pos.push(Vect::<D>::from_fn(|d, _| x[d] as Real));
            out.vel.push(Vect::<D>::from_fn(|d, _| v[d] as Real));
            out.acc.push(Vect::<D>::from_fn(|d, _| a[d] as Real));
        }
    }
}

/// The moving walls' state at time `t` (see [`append_state`]).
pub fn state_at<const D: usize>(groups: &[MovingGroup<D>], t: f64) -> StructureMotion<D> {
    let mut m = StructureMotion::default();
    append_state(groups, t, &mut m);
    m
}

/// Number of moving wall particles.
pub fn count<const D: usize>(groups: &[MovingGroup<D>]) -> usize {
    groups.iter().map(|g| g.rest.len()).sum()
}

/// The times a run to `end` checks its groups' paths at: 2,000 even steps and every break of a motion.
fn check_times<const D: usize>(groups: &[MovingGroup<D>], end: f64) -> Vec<f64> {
    let n = 2000;
    let mut t: Vec<f64> = (0..=n).map(|k| end * k as f64 / n as f64).collect();
    for g in groups {
        t.extend(g.motion.breaks().into_iter().filter(|&b| b <= end));
    }
    t
}

/// The box every group's path to `end` stays in (corners at the check times), or `None` without
/// groups.
pub fn swept_box<const D: usize>(groups: &[MovingGroup<D>], end: f64) -> Option<Aabb<D>> {
    let times = check_times(groups, end);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for g in groups {
        for &t in &times {
            for c in g.corners_at(t) {
                for d in 0..D {
                    lo[d] = lo[d].min(c[d]);
                    hi[d] = hi[d].max(c[d]);
                }
            }
        }
    }
    (!groups.is_empty()).then(|| {
        Aabb::new(
            Vect::<D>::from_fn(|d, _| lo[d] as Real),
            Vect::<D>::from_fn(|d, _| hi[d] as Real),
        )
    })
}

/// Refuses, at `{prefix}[i]`, a group whose path to `end` leaves `domain` (`what` names the box).
pub fn check_inside<const D: usize>(
    ck: &mut Checker,
    prefix: &str,
    index_of: &dyn Fn(&str) -> usize,
    groups: &[MovingGroup<D>],
    end: f64,
    domain: &Aabb<D>,
    what: &str,
) {
    let times = check_times(groups, end);
    for g in groups {
        let tol = 1e-6 * (domain.max - domain.min).max() as f64;
        let out = times.iter().find_map(|&t| {
            g.corners_at(t)
                .into_iter()
                .find(|c| {
                    (0..D).any(|d| {
                        c[d] < domain.min[d] as f64 - tol || c[d] > domain.max[d] as f64 + tol
                    })
                })
                .map(|c| (t, c))
        });
        if let Some((t, c)) = out {
            ck.error(
                &format!("{prefix}[{}]", index_of(g.name())),
                format!(
                    "moves group `{}` out of {what} {:?} .. {:?} m: a corner of its particles' box reaches {:?} m at t = {t:.6} s (enlarge {what} or shorten the motion)",
                    g.name(),
                    domain.min.as_slice(),
                    domain.max.as_slice(),
                    &c[..D]
                ),
            );
        }
    }
}

/// The index range, among all wall particles (fixed walls first, `n_fixed` of them), of the group
/// named `name`.
pub fn group_range<const D: usize>(
    groups: &[MovingGroup<D>],
    n_fixed: usize,
    name: &str,
) -> Option<Range<usize>> {
    groups
        .iter()
        .find(|g| g.name() == name)
        .map(|g| n_fixed + g.offset..n_fixed + g.offset + g.rest.len())
}

/// The largest distance, m, by which a moving wall particle of `state` lies outside `domain` (0 when
/// every one is inside), and that particle's index.
pub fn farthest_outside<const D: usize>(
    state: &StructureMotion<D>,
    domain: &Aabb<D>,
) -> (f64, usize) {
    let mut worst = (0.0, 0);
    for (k, x) in state.pos.iter().enumerate() {
        let mut out = 0.0f64;
        for d in 0..D {
            out = out
                .max((domain.min[d] - x[d]) as f64)
                .max((x[d] - domain.max[d]) as f64);
        }
        if out > worst.0 {
            worst = (out, k);
        }
    }
    worst
}
