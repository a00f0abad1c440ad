//! Wall density, pressure and viscous velocity (`walls.wgsl`), the twin of `cpu::walls`.

use super::shaders::module;
use super::stage::{Stage, WG};
use super::Buffers;

pub(crate) fn stage(dev: &wgpu::Device, b: &Buffers) -> Stage {
    Stage::new(
        dev,
        &module(dev, "walls"),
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
            (10, &b.wacc),
            (11, &b.wsum),
            (12, &b.wrho),
            (13, &b.wp),
            (14, &b.wdrho),
            (15, &b.wvisc),
        ],
    )
}
