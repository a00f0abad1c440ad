// Fluid pressure by the Tait EOS (K-6).

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> rho: array<f32>;
@group(0) @binding(2) var<storage, read_write> p: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    p[i] = tait_pressure(rho[i]);
}
