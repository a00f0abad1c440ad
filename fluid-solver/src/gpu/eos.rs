//! Fluid pressure by the Tait EOS (`eos.wgsl`), the twin of the EOS loop of `CpuFluid::evaluate`.

use super::shaders::module;
use super::stage::{Stage, WG};
use super::Buffers;

pub(crate) fn stage(dev: &wgpu::Device, b: &Buffers) -> Stage {
    Stage::new(
        dev,
        &module(dev, "eos"),
        "main",
        WG,
        &[(0, &b.prm), (1, &b.rho), (2, &b.p)],
    )
}
