// Structure particles of a coupled run (moving walls, cpu::structure): they have their own arrays
// (`s*`), in the interface's order, and their own cell list, rebuilt every step by the sort stages
// (cell_index, prefix_sum, scatter) bound to them. Their density, pressure and viscous velocity come
// from `walls.wgsl` bound to their arrays.
//
// `move_structure`: the motion predicted over the window from its start state (positions x,
//   velocities v, accelerations a uploaded once per window): x + v tau + a tau^2/2, v + a tau, a.
// `wall_sums_fixed`, `wall_sums_structure`: the wall-wall part of the summation density of EOS walls,
//   sum over fixed walls (1 each) then over the structure (its mass scale s_k), the fixed walls'
//   own part precomputed on the host (`ff`), their structure part for those the structure can reach
//   (`snear`, `sgrid.n_wall` of them).
// The structure's cell list covers its own grid, `sgrid` (fluid.structure_region, or the domain).
// `forces_on_fluid`: the structure's terms of the fluid's momentum (and continuity) sums, continuing
//   the sums of forces.wgsl, then gravity, as cpu::forces's wall loop (wall_pair, each term times s_k).
// `force_on_structure`: the fluid's force on each structure particle, -m times what its terms give
//   the fluid (cpu::structure::structure_forces).
// `correction_structure`: the structure's terms of each fluid particle's moment matrix M (continuing
//   correction.wgsl's sum), then B from it (the corrected pressure gradient).

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<uniform> stp: Step;
@group(0) @binding(2) var<storage, read> fpos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> fvel: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> frho: array<f32>;
@group(0) @binding(5) var<storage, read> fp: array<f32>;
@group(0) @binding(6) var<storage, read> fsorted: array<u32>;
@group(0) @binding(7) var<storage, read> fcell: array<u32>;
@group(0) @binding(8) var<storage, read> wpos: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> wsorted: array<u32>;
@group(0) @binding(10) var<storage, read> wcell: array<u32>;
@group(0) @binding(11) var<storage, read> ff: array<f32>;
@group(0) @binding(12) var<storage, read_write> wsum: array<f32>;
@group(0) @binding(13) var<storage, read_write> spos: array<vec4<f32>>;
@group(0) @binding(14) var<storage, read_write> svel: array<vec4<f32>>;
@group(0) @binding(15) var<storage, read_write> sacc: array<vec4<f32>>;
@group(0) @binding(16) var<storage, read> srho: array<f32>;
@group(0) @binding(17) var<storage, read> sp: array<f32>;
@group(0) @binding(18) var<storage, read> svisc: array<vec4<f32>>;
@group(0) @binding(19) var<storage, read> sscale: array<f32>;
@group(0) @binding(20) var<storage, read> ssorted: array<u32>;
@group(0) @binding(21) var<storage, read> scell: array<u32>;
@group(0) @binding(22) var<storage, read_write> ssum: array<f32>;
@group(0) @binding(23) var<storage, read_write> sforce: array<vec4<f32>>;
@group(0) @binding(24) var<storage, read> base_x: array<vec4<f32>>;
@group(0) @binding(25) var<storage, read> base_v: array<vec4<f32>>;
@group(0) @binding(26) var<storage, read> base_a: array<vec4<f32>>;
@group(0) @binding(27) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(28) var<storage, read_write> drho: array<f32>;
@group(0) @binding(29) var<uniform> sgrid: Params;
@group(0) @binding(30) var<storage, read> snear: array<u32>;
@group(0) @binding(31) var<storage, read_write> corr: array<vec4<f32>>;

@compute @workgroup_size(64)
fn move_structure(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (k >= prm.n_structure) {
        return;
    }
    let tau = stp.tau;
    let x = base_x[k];
    let v = base_v[k];
    let a = base_a[k];
    spos[k] = x + v * tau + a * (0.5 * tau * tau);
    svel[k] = v + a * tau;
    sacc[k] = a;
}

// sum_k s_k W(x - x_k) over the structure's cell list.
fn structure_sum(x: vec4<f32>) -> f32 {
    var sum = 0.0;
    let g = sgrid;
    let b = search_box_g(g, x);
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = scell[cell_linear_g(g, vec3<u32>(b.lo.x, y, z))];
            let s1 = scell[cell_linear_g(g, vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let j = ssorted[s];
                let r = x - spos[j];
                let r2 = dot(r, r);
                if (r2 < prm.s2) {
                    sum += kernel_w(sqrt(r2)) * sscale[j];
                }
            }
        }
    }
    return sum;
}

@compute @workgroup_size(64)
fn wall_sums_fixed(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (k >= sgrid.n_wall) {
        return;
    }
    // the fixed walls the structure can reach (the others keep their fixed part)
    let i = snear[k];
    wsum[i] = ff[i] + structure_sum(wpos[i]);
}

@compute @workgroup_size(64)
fn wall_sums_structure(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (k >= prm.n_structure) {
        return;
    }
    let x = spos[k];
    var sum_w = 0.0;
    let b = search_box(x);
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = wcell[cell_linear(vec3<u32>(b.lo.x, y, z))];
            let s1 = wcell[cell_linear(vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let j = wsorted[s];
                let r = x - wpos[j];
                let r2 = dot(r, r);
                if (r2 < prm.s2) {
                    sum_w += kernel_w(sqrt(r2));
                }
            }
        }
    }
    ssum[k] = sum_w + structure_sum(x);
}

@compute @workgroup_size(64)
fn forces_on_fluid(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    let continuity = prm.density == 2u;
    let xi = fpos[i];
    let vi = fvel[i];
    let rhoi = frho[i];
    let pi = fp[i];
    let inv_rhoi = 1.0 / rhoi;
    var a = acc[i];
    var dr = drho[i];
    var bi0 = vec4<f32>(0.0);
    var bi1 = vec4<f32>(0.0);
    if (prm.corrected == 1u) {
        bi0 = corr[2u * i];
        bi1 = corr[2u * i + 1u];
    }
    let g = sgrid;
    let b = search_box_g(g, xi);
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = scell[cell_linear_g(g, vec3<u32>(b.lo.x, y, z))];
            let s1 = scell[cell_linear_g(g, vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let j = ssorted[s];
                let r = xi - spos[j];
                let r2 = dot(r, r);
                if (r2 < prm.s2) {
                    let gf = kernel_gf(sqrt(r2));
                    let sw = sscale[j];
                    let vw = svel[j];
                    wall_pair(&a, r, r2, gf, vi, rhoi, pi, inv_rhoi, vw, svisc[j], srho[j], sp[j], sw, bi0, bi1);
                    if (continuity) {
                        dr += prm.mass * sw * dot(vi - vw, r * gf);
                    }
                }
            }
        }
    }
    acc[i] = a + stp.gravity;
    drho[i] = dr;
}

@compute @workgroup_size(64)
fn force_on_structure(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (k >= prm.n_structure) {
        return;
    }
    let xw = spos[k];
    let vw = svel[k];
    let vw_visc = svisc[k];
    let rhow = srho[k];
    let pw = sp[k];
    let sw = sscale[k];
    var a = vec4<f32>(0.0);
    let b = search_box(xw);
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = fcell[cell_linear(vec3<u32>(b.lo.x, y, z))];
            let s1 = fcell[cell_linear(vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let i = fsorted[s];
                let r = fpos[i] - xw;
                let r2 = dot(r, r);
                if (r2 < prm.s2) {
                    let gf = kernel_gf(sqrt(r2));
                    let rhoi = frho[i];
                    var bi0 = vec4<f32>(0.0);
                    var bi1 = vec4<f32>(0.0);
                    if (prm.corrected == 1u) {
                        bi0 = corr[2u * i];
                        bi1 = corr[2u * i + 1u];
                    }
                    wall_pair(&a, r, r2, gf, fvel[i], rhoi, fp[i], 1.0 / rhoi, vw, vw_visc, rhow, pw, sw, bi0, bi1);
                }
            }
        }
    }
    sforce[k] = -a * prm.mass;
}

@compute @workgroup_size(64)
fn correction_structure(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    let xi = fpos[i];
    var m0 = corr[2u * i];
    var m1 = corr[2u * i + 1u];
    let g = sgrid;
    let b = search_box_g(g, xi);
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = scell[cell_linear_g(g, vec3<u32>(b.lo.x, y, z))];
            let s1 = scell[cell_linear_g(g, vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let j = ssorted[s];
                let r = xi - spos[j];
                let r2 = dot(r, r);
                if (r2 < prm.s2) {
                    moment_add(&m0, &m1, r, (prm.mass * sscale[j] / srho[j]) * kernel_gf(sqrt(r2)));
                }
            }
        }
    }
    let bm = correction_of(m0, m1);
    corr[2u * i] = bm[0];
    corr[2u * i + 1u] = bm[1];
}
