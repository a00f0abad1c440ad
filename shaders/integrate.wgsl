// Kick-drift-kick leapfrog pieces, as cpu::integrate: `kick_fluid` v += dt/2 a (and rho += dt/2 drho
// with the continuity density), `kick_walls` rho_w = max(rho_w + dt/2 drho_w, rho0) (continuity with EOS
// walls), `drift` x += dt v.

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
fn kick_fluid(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= prm.n_fluid) {
        return;
    }
    vel[i] = vel[i] + acc[i] * stp.half_dt;
    if (prm.density == 2u) {
        rho[i] = rho[i] + drho[i] * stp.half_dt;
    }
}

@compute @workgroup_size(64)
fn kick_walls(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= prm.n_wall) {
        return;
    }
    wrho[i] = max(wrho[i] + wdrho[i] * stp.half_dt, prm.rho0);
}

@compute @workgroup_size(64)
fn drift(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= prm.n_fluid) {
        return;
    }
    pos[i] = pos[i] + vel_in[i] * stp.dt;
}
