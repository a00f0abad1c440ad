//! The WGSL sources (`shaders/` at the repository root), one file per stage, and their modules.
//! `common.wgsl` (uniform structs, kernel, EOS, cell indexing) is prepended to every stage except the
//! standalone prefix sum.

use std::borrow::Cow;

/// Shared declarations.
pub const COMMON: &str = include_str!("../../../shaders/common.wgsl");

/// `(name, source, needs common)` of every stage.
pub const STAGES: &[(&str, &str, bool)] = &[
    (
        "cell_index",
        include_str!("../../../shaders/cell_index.wgsl"),
        true,
    ),
    (
        "prefix_sum",
        include_str!("../../../shaders/prefix_sum.wgsl"),
        false,
    ),
    (
        "scatter",
        include_str!("../../../shaders/scatter.wgsl"),
        true,
    ),
    (
        "reorder",
        include_str!("../../../shaders/reorder.wgsl"),
        true,
    ),
    (
        "density",
        include_str!("../../../shaders/density.wgsl"),
        true,
    ),
    ("eos", include_str!("../../../shaders/eos.wgsl"), true),
    ("walls", include_str!("../../../shaders/walls.wgsl"), true),
    ("forces", include_str!("../../../shaders/forces.wgsl"), true),
    (
        "correction",
        include_str!("../../../shaders/correction.wgsl"),
        true,
    ),
    (
        "integrate",
        include_str!("../../../shaders/integrate.wgsl"),
        true,
    ),
    ("reduce", include_str!("../../../shaders/reduce.wgsl"), true),
    (
        "shifting",
        include_str!("../../../shaders/shifting.wgsl"),
        true,
    ),
    (
        "structure",
        include_str!("../../../shaders/structure.wgsl"),
        true,
    ),
];

/// The full source of stage `name` (with `common.wgsl` where it needs it).
pub fn source(name: &str) -> String {
    let (_, src, common) = STAGES
        .iter()
        .find(|(n, _, _)| *n == name)
        .unwrap_or_else(|| panic!("no shader stage `{name}`"));
    if *common {
        format!("{COMMON}\n{src}")
    } else {
        (*src).to_string()
    }
}

/// Compiles stage `name` on `device`.
pub fn module(device: &wgpu::Device, name: &str) -> wgpu::ShaderModule {
    device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(Cow::Owned(source(name))),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every stage parses and validates with naga (no GPU needed).
    #[test]
    fn every_shader_parses_and_validates() {
        for (name, _, _) in STAGES {
            let src = source(name);
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::default(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(&src)));
        }
    }

    /// The WGSL uniform structs have the sizes of their `#[repr(C)]` mirrors.
    #[test]
    fn uniform_layouts_match() {
        let src = source("eos");
        let module = naga::front::wgsl::parse_str(&src).unwrap();
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        for (_, ty) in module.types.iter() {
            let want = match ty.name.as_deref() {
                Some("Params") => std::mem::size_of::<super::super::uniforms::Params>(),
                Some("Step") => std::mem::size_of::<super::super::uniforms::Step>(),
                _ => continue,
            };
            assert_eq!(
                ty.inner.size(module.to_ctx()) as usize,
                want,
                "{:?}",
                ty.name
            );
        }
    }
}
