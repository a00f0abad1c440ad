//! Picks a wgpu adapter and opens a device on it: for the binary and the tests only (the library takes
//! `&wgpu::Device` and `&wgpu::Queue` and never creates them).
//!
//! The instance honours `WGPU_BACKEND` (`vulkan`, `gl`, ...); `WGPU_ADAPTER_NAME` picks the first
//! adapter whose name contains it (case-insensitive); otherwise a discrete GPU is preferred, then
//! integrated, virtual, CPU (lavapipe / llvmpipe). The device gets the adapter's own limits (the
//! backend needs 17 storage buffers per stage).

#![allow(dead_code)]

/// An open device.
pub struct Gpu {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What it runs on.
    pub info: wgpu::AdapterInfo,
}

/// Opens the chosen adapter, or says why none could be.
pub fn open() -> anyhow::Result<Gpu> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    if adapters.is_empty() {
        anyhow::bail!(
            "no GPU adapter (wgpu found none; on Linux install mesa-vulkan-drivers for lavapipe)"
        );
    }
    let wanted = std::env::var("WGPU_ADAPTER_NAME")
        .ok()
        .filter(|s| !s.is_empty());
    let adapter = match &wanted {
        Some(name) => {
            let lower = name.to_lowercase();
            adapters
                .into_iter()
                .find(|a| a.get_info().name.to_lowercase().contains(&lower))
                .ok_or_else(|| {
                    anyhow::anyhow!("no GPU adapter named like `{name}` (WGPU_ADAPTER_NAME)")
                })?
        }
        None => {
            let rank = |t: wgpu::DeviceType| match t {
                wgpu::DeviceType::DiscreteGpu => 0,
                wgpu::DeviceType::IntegratedGpu => 1,
                wgpu::DeviceType::VirtualGpu => 2,
                wgpu::DeviceType::Cpu => 3,
                wgpu::DeviceType::Other => 4,
            };
            adapters
                .into_iter()
                .min_by_key(|a| rank(a.get_info().device_type))
                .expect("not empty")
        }
    };
    let info = adapter.get_info();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("spillway"),
        required_features: wgpu::Features::empty(),
        required_limits: adapter.limits(),
        ..Default::default()
    }))?;
    tracing::info!(
        "GPU adapter `{}` ({:?}), backend {:?}, driver {} {}",
        info.name,
        info.device_type,
        info.backend,
        info.driver,
        info.driver_info
    );
    Ok(Gpu {
        device,
        queue,
        info,
    })
}

/// For tests: the device, or `None` after printing `SKIPPED: no GPU adapter` (a failure instead when
/// `SPILLWAY_REQUIRE_GPU=1`).
pub fn for_test() -> Option<Gpu> {
    match open() {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("SPILLWAY_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("SPILLWAY_REQUIRE_GPU=1 but no GPU: {e:#}");
            }
            eprintln!("SKIPPED: no GPU adapter ({e:#})");
            None
        }
    }
}
