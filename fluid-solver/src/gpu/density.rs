//! Summation density (`density.wgsl`), the twin of `cpu::density`.

use super::shaders::module;
use super::stage::{Stage, WG};
use super::Buffers;

pub(crate) fn stage(dev: &wgpu::Device, b: &Buffers) -> Stage {
    Stage::new(
        dev,
        &module(dev, "density"),
        "main",
        WG,
        &[
            (0, &b.prm),
            (1, &b.pos),
            (2, &b.sorted),
            (3, &b.cell_start),
            (4, &b.wpos),
            (5, &b.wsorted),
            (6, &b.wcell),
            (7, &b.rho),
            (8, &b.spos),
            (9, &b.ssorted),
            (10, &b.s_cell_start),
            (11, &b.sscale),
            (12, &b.sgrid),
        ],
    )
}
