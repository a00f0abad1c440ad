//! max |v| and max |a| (`reduce.wgsl`), the twin of `CpuFluid::max_stats`.

use super::shaders::module;
use super::stage::Stage;
use super::Buffers;

pub(crate) fn stage(dev: &wgpu::Device, b: &Buffers) -> Stage {
    Stage::new(
        dev,
        &module(dev, "reduce"),
        "main",
        256,
        &[(0, &b.prm), (1, &b.vel), (2, &b.acc), (3, &b.maxima)],
    )
}
