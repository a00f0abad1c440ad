//! Kick and drift (`integrate.wgsl`), the twins of `cpu::integrate`.

use super::shaders::module;
use super::stage::{Stage, WG};
use super::Buffers;

/// The integration stages.
pub(crate) struct Integrate {
    pub kick_fluid: Stage,
    pub kick_walls: Stage,
    pub drift: Stage,
}

impl Integrate {
    pub fn new(dev: &wgpu::Device, b: &Buffers) -> Self {
        let m = module(dev, "integrate");
        Self {
            kick_fluid: Stage::new(
                dev,
                &m,
                "kick_fluid",
                WG,
                &[
                    (0, &b.prm),
                    (1, &b.stp),
                    (2, &b.vel),
                    (3, &b.acc),
                    (4, &b.rho),
                    (5, &b.drho),
                ],
            ),
            kick_walls: Stage::new(
                dev,
                &m,
                "kick_walls",
                WG,
                &[(0, &b.prm), (1, &b.stp), (6, &b.wrho), (7, &b.wdrho)],
            ),
            drift: Stage::new(
                dev,
                &m,
                "drift",
                WG,
                &[(0, &b.prm), (1, &b.stp), (8, &b.pos), (9, &b.vel)],
            ),
        }
    }
}
