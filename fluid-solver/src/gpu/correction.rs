//! The correction matrices of the corrected pressure gradient (`correction.wgsl`), the twin of
//! `cpu::correction`.

use super::shaders::module;
use super::stage::{Stage, WG};
use super::Buffers;

pub(crate) fn stage(dev: &wgpu::Device, b: &Buffers) -> Stage {
    Stage::new(
        dev,
        &module(dev, "correction"),
        "main",
        WG,
        &[
            (0, &b.prm),
            (2, &b.pos),
            (4, &b.rho),
            (6, &b.sorted),
            (7, &b.cell_start),
            (8, &b.wpos),
            (10, &b.wrho),
            (13, &b.wsorted),
            (14, &b.wcell),
            (18, &b.corr),
        ],
    )
}
