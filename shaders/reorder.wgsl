// Reorder: the fluid arrays put in cell order, new[k] = old[sorted[k]] (into scratch buffers, which the
// host copies back).

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> sorted: array<u32>;
@group(0) @binding(2) var<storage, read> pos_in: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> vel_in: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> acc_in: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> rho_in: array<f32>;
@group(0) @binding(6) var<storage, read> drho_in: array<f32>;
@group(0) @binding(7) var<storage, read> p_in: array<f32>;
@group(0) @binding(8) var<storage, read> id_in: array<u32>;
@group(0) @binding(9) var<storage, read_write> pos_out: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> vel_out: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read_write> acc_out: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read_write> rho_out: array<f32>;
@group(0) @binding(13) var<storage, read_write> drho_out: array<f32>;
@group(0) @binding(14) var<storage, read_write> p_out: array<f32>;
@group(0) @binding(15) var<storage, read_write> id_out: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (k >= prm.n_fluid) {
        return;
    }
    let i = sorted[k];
    pos_out[k] = pos_in[i];
    vel_out[k] = vel_in[i];
    acc_out[k] = acc_in[i];
    rho_out[k] = rho_in[i];
    drho_out[k] = drho_in[i];
    p_out[k] = p_in[i];
    id_out[k] = id_in[i];
}
