// Kick-drift-kick leapfrog pieces, as cpu::integrate and cpu::continuity: `kick_fluid` v += dt/2 a,
// `drift` x += dt v; with the continuity density, before the drift, `advance_fluid_density`
// rho += dt drho and `advance_wall_density` rho_w = max(rho_w + dt drho_w, rho0) (EOS walls), the rates
// taken at x_n with the half-step velocities (see cpu/continuity.rs for why).

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<uniform> stp: Step;
@group(0) @binding(2) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> acc: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> rho: array<f32>;
@group(0) @binding(5) var<storage, read> drho: array<f32>;
@group(0) @binding(6) var<storage, read_write> wrho: array<f32>;
@group(0) @binding(7) var<storage, read> wdrho: array<f32>;
@group(0) @binding(8) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> vel_in: array<vec4<f32>>;

@compute @workgroup_size(64)
fn kick_fluid(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    vel[i] = vel[i] + acc[i] * stp.half_dt;
}

@compute @workgroup_size(64)
fn advance_fluid_density(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    rho[i] = rho[i] + drho[i] * stp.dt;
}

@compute @workgroup_size(64)
fn advance_wall_density(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_wall) {
        return;
    }
    wrho[i] = max(wrho[i] + wdrho[i] * stp.dt, prm.rho0);
}

@compute @workgroup_size(64)
fn drift(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    pos[i] = pos[i] + vel_in[i] * stp.dt;
}
