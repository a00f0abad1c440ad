//! Kick, drift and the continuity density advance (`integrate.wgsl`), the twins of `cpu::integrate`
//! and `cpu::continuity`.

use super::shaders::module;
use super::stage::{Stage, WG};
use super::Buffers;

/// The integration stages.
pub(crate) struct Integrate {
    pub kick_fluid: Stage,
    pub advance_fluid_density: Stage,
    pub advance_wall_density: Stage,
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
                &[(0, &b.prm), (1, &b.stp), (2, &b.vel), (3, &b.acc)],
            ),
            advance_fluid_density: Stage::new(
                dev,
                &m,
                "advance_fluid_density",
                WG,
                &[(0, &b.prm), (1, &b.stp), (4, &b.rho), (5, &b.drho)],
            ),
            advance_wall_density: Stage::new(
                dev,
                &m,
                "advance_wall_density",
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
