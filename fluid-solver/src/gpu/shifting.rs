//! Particle shifting (`shifting.wgsl`), the twin of `cpu::shifting`: the shift of each fluid
//! particle from the last evaluation's state (fluid, fixed walls, structure) and the largest speed
//! after the first half kick, then the drift with it.

use super::shaders::module;
use super::stage::{Stage, WG};
use super::Buffers;

/// The shifting stages.
pub(crate) struct Shifting {
    pub shift: Stage,
    pub drift: Stage,
}

impl Shifting {
    pub fn new(dev: &wgpu::Device, b: &Buffers) -> Self {
        let m = module(dev, "shifting");
        Self {
            shift: Stage::new(
                dev,
                &m,
                "main",
                WG,
                &[
                    (0, &b.prm),
                    (1, &b.stp),
                    (2, &b.pos),
                    (4, &b.rho),
                    (6, &b.sorted),
                    (7, &b.cell_start),
                    (8, &b.wpos),
                    (13, &b.wsorted),
                    (14, &b.wcell),
                    (20, &b.maxima),
                    (21, &b.shift),
                    (25, &b.spos),
                    (26, &b.ssorted),
                    (27, &b.s_cell_start),
                    (28, &b.sscale),
                    (29, &b.sgrid),
                ],
            ),
            drift: Stage::new(
                dev,
                &m,
                "drift_shifted",
                WG,
                &[
                    (0, &b.prm),
                    (1, &b.stp),
                    (22, &b.pos),
                    (23, &b.vel),
                    (24, &b.shift),
                ],
            ),
        }
    }
}
