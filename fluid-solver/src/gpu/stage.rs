//! A compute stage (pipeline + bind group) and buffer helpers.

use wgpu::util::DeviceExt;

/// Workgroup size of the per-particle shaders.
pub const WG: u32 = 64;

/// A pipeline with its bind group; dispatched over `count` items of `wg` threads each.
pub struct Stage {
    pipeline: wgpu::ComputePipeline,
    bind: wgpu::BindGroup,
    wg: u32,
}

impl Stage {
    /// Entry point `entry` of `module`, bound to `bindings` (`(binding, buffer)`, group 0); the layout
    /// is the shader's own (every listed binding must be used by the entry point).
    pub fn new(
        device: &wgpu::Device,
        module: &wgpu::ShaderModule,
        entry: &str,
        wg: u32,
        bindings: &[(u32, &wgpu::Buffer)],
    ) -> Self {
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: None,
            module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        });
        let entries: Vec<wgpu::BindGroupEntry> = bindings
            .iter()
            .map(|(b, buf)| wgpu::BindGroupEntry {
                binding: *b,
                resource: buf.as_entire_binding(),
            })
            .collect();
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(entry),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        Self { pipeline, bind, wg }
    }

    /// Dispatches enough workgroups for `count` threads.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, count: usize) {
        let (x, y) = grid(count, self.wg);
        if x == 0 {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }
}

/// Workgroups per dispatch dimension that every device supports (WebGPU's default limit).
pub const MAX_GROUPS_PER_DIM: u32 = 65535;

/// The 2D dispatch grid for `count` items in workgroups of `wg`: `x` at most [`MAX_GROUPS_PER_DIM`],
/// `y` rows of it; every shader takes its item as `gid.x + gid.y * nwg.x * wg` and skips items past
/// the end, so a million-particle case with millions of cells fits.
pub fn grid(count: usize, wg: u32) -> (u32, u32) {
    let groups = (count as u64).div_ceil(wg as u64);
    if groups == 0 {
        return (0, 0);
    }
    let x = groups.min(MAX_GROUPS_PER_DIM as u64);
    (x as u32, groups.div_ceil(x) as u32)
}

/// A storage buffer holding `data` (at least 16 bytes: empty arrays get a zeroed stub, since a
/// binding may not be empty).
pub fn storage(device: &wgpu::Device, label: &str, data: &[u8]) -> wgpu::Buffer {
    let mut bytes = data.to_vec();
    if bytes.len() < 16 {
        bytes.resize(16, 0);
    }
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: &bytes,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
    })
}

/// A zeroed storage buffer of `bytes` (at least 16).
pub fn zeroed(device: &wgpu::Device, label: &str, bytes: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16) as u64,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// A uniform buffer holding `data`.
pub fn uniform(device: &wgpu::Device, label: &str, data: &[u8]) -> wgpu::Buffer {
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: data,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    })
}

/// Maps `staging` (already written by a submitted copy), waits, and returns its contents.
pub fn read_mapped(device: &wgpu::Device, staging: &wgpu::Buffer) -> Vec<u8> {
    let slice = staging.slice(..);
    slice.map_async(wgpu::MapMode::Read, |r| r.expect("GPU buffer map failed"));
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .expect("GPU poll failed");
    let out = slice.get_mapped_range().expect("mapped range").to_vec();
    staging.unmap();
    out
}
