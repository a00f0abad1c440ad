//! Probes: named quantities sampled from the particle state into `probes.csv`. Each is an `O(N)` scan
//! of the state (no neighbour search), done at probe times only.

use sph_core::{vect_from, Real, Vect};

use crate::case::{ProbeKind, ProbeSpec};
use crate::physics::params::FluidParams;
use crate::state::FluidState;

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
        /// The point.
        point: Vect<D>,
    },
}

impl<const D: usize> Probe<D> {
    /// From a checked spec.
    pub fn from_spec(spec: &ProbeSpec) -> Self {
        match spec.kind {
            ProbeKind::Front => Probe::Front {
                axis: spec.axis.map(|a| a.index()).unwrap_or(0),
                min_neighbours: spec.min_neighbours.unwrap_or(1),
            },
            ProbeKind::Pressure => Probe::Pressure {
                point: vect_from(spec.point.as_deref().unwrap_or_default()),
            },
        }
    }

    /// The probe's value for `state`; NaN where it is undefined (no fluid there).
    pub fn sample(&self, state: &FluidState<D>, params: &FluidParams<D>) -> f64 {
        match self {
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
            Probe::Pressure { point } => {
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
