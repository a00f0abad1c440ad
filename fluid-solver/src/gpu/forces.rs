//! Accelerations and density rates (`forces.wgsl`), the twin of `cpu::forces`.

use super::shaders::module;
use super::stage::{Stage, WG};
use super::Buffers;

pub(crate) fn stage(dev: &wgpu::Device, b: &Buffers) -> Stage {
    Stage::new(
        dev,
        &module(dev, "forces"),
        "main",
        WG,
        &[
            (0, &b.prm),
            (1, &b.stp),
            (2, &b.pos),
            (3, &b.vel),
            (4, &b.rho),
            (5, &b.p),
            (6, &b.sorted),
            (7, &b.cell_start),
            (8, &b.wpos),
            (9, &b.wvel),
            (10, &b.wrho),
            (11, &b.wp),
            (12, &b.wvisc),
            (13, &b.wsorted),
            (14, &b.wcell),
            (15, &b.acc),
            (16, &b.drho),
            (17, &b.nbrs),
            (18, &b.corr),
        ],
    )
}
