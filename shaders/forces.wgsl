// Accelerations (K-3..K-5) and, with the continuity density, density rates with delta-SPH, as
// cpu::forces (same pairs, same order, same expression order); with the corrected gradient
// (`prm.corrected`) the pressure term is -m (p_i B_j + p_j B_i) gradW / (rho_i rho_j) (correction.wgsl);
// with the Riemann solver (`prm.riemann`) a fluid pair's artificial viscosity gives way to D_ij
// (common.wgsl, riemann_dissipation). In a coupled run the sums go on over the structure particles in
// `structure.wgsl` (`forces_on_fluid`), which adds gravity last.

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<uniform> stp: Step;
@group(0) @binding(2) var<storage, read> fpos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> fvel: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> frho: array<f32>;
@group(0) @binding(5) var<storage, read> fp: array<f32>;
@group(0) @binding(6) var<storage, read> fsorted: array<u32>;
@group(0) @binding(7) var<storage, read> fcell: array<u32>;
@group(0) @binding(8) var<storage, read> wpos: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> wvel: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read> wrho: array<f32>;
@group(0) @binding(11) var<storage, read> wp: array<f32>;
@group(0) @binding(12) var<storage, read> wvisc: array<vec4<f32>>;
@group(0) @binding(13) var<storage, read> wsorted: array<u32>;
@group(0) @binding(14) var<storage, read> wcell: array<u32>;
@group(0) @binding(15) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(16) var<storage, read_write> drho: array<f32>;
@group(0) @binding(17) var<storage, read_write> nbrs: array<u32>;
@group(0) @binding(18) var<storage, read> corr: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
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
    let corrected = prm.corrected == 1u;
    var bi0 = vec4<f32>(0.0);
    var bi1 = vec4<f32>(0.0);
    if (corrected) {
        bi0 = corr[2u * i];
        bi1 = corr[2u * i + 1u];
    }
    var a = vec4<f32>(0.0);
    var dr = 0.0;
    var count = 0u;
    let b = search_box(xi);
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = fcell[cell_linear(vec3<u32>(b.lo.x, y, z))];
            let s1 = fcell[cell_linear(vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let j = fsorted[s];
                let r = xi - fpos[j];
                let r2 = dot(r, r);
                if (r2 < prm.s2 && j != i) {
                    count += 1u;
                    let gf = kernel_gf(sqrt(r2));
                    let grad = r * gf;
                    let rhoj = frho[j];
                    let inv_rhoj = 1.0 / rhoj;
                    let vij = vi - fvel[j];
                    let vr = dot(vij, r);
                    let inv_sum = 1.0 / (rhoi + rhoj);
                    let inv_r2e = 1.0 / (r2 + prm.eta2);
                    var visc = 0.0;
                    if (prm.riemann == 1u) {
                        // the Riemann solver's D_ij (along the plain gradient) in place of the
                        // artificial viscosity
                        visc = -prm.mass * riemann_dissipation(vr, r2) * inv_rhoi * inv_rhoj;
                    } else {
                        visc = prm.av2mh * min(vr, 0.0) * inv_r2e * inv_sum;
                    }
                    if (corrected) {
                        // p_i B_j + p_j B_i
                        let bg = corr_apply(corr[2u * j], corr[2u * j + 1u], grad) * pi
                            + corr_apply(bi0, bi1, grad) * fp[j];
                        a += bg * (-prm.mass * inv_rhoi * inv_rhoj);
                        a += grad * visc;
                    } else {
                        let scal = -prm.mass * (pi + fp[j]) * inv_rhoi * inv_rhoj + visc;
                        a += grad * scal;
                    }
                    a += vij * (prm.nu4m * gf * r2 * inv_sum * inv_r2e);
                    if (continuity) {
                        dr += prm.mass * dot(vij, grad) + prm.delta_term * (rhoj - rhoi) * (-gf) * inv_rhoj;
                    }
                }
            }
        }
    }
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = wcell[cell_linear(vec3<u32>(b.lo.x, y, z))];
            let s1 = wcell[cell_linear(vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let j = wsorted[s];
                let r = xi - wpos[j];
                let r2 = dot(r, r);
                if (r2 < prm.s2) {
                    let gf = kernel_gf(sqrt(r2));
                    let vw = wvel[j];
                    wall_pair(&a, r, r2, gf, vi, rhoi, pi, inv_rhoi, vw, wvisc[j], wrho[j], wp[j], 1.0, bi0, bi1);
                    if (continuity) {
                        dr += prm.mass * dot(vi - vw, r * gf);
                    }
                }
            }
        }
    }
    if (prm.n_structure == 0u) {
        acc[i] = a + stp.gravity;
    } else {
        // the structure's terms and gravity follow (structure.wgsl, forces_on_fluid)
        acc[i] = a;
    }
    drho[i] = dr;
    nbrs[i] = count;
}
