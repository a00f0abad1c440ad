// The kernel-gradient correction matrices B_i (`pressure_gradient = "corrected"`, cpu::correction):
// M_i = -sum_j V_j W'(r)/r r r^T over the fluid neighbours (V = m / rho_j), then the fixed walls
// (m / rho_w), in the CPU's order. Standalone B = M^-1 (blended, common.wgsl's correction_of) is
// written here; in a coupled run M goes on over the structure in structure.wgsl
// (`correction_structure`), which inverts it.

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(2) var<storage, read> fpos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> frho: array<f32>;
@group(0) @binding(6) var<storage, read> fsorted: array<u32>;
@group(0) @binding(7) var<storage, read> fcell: array<u32>;
@group(0) @binding(8) var<storage, read> wpos: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read> wrho: array<f32>;
@group(0) @binding(13) var<storage, read> wsorted: array<u32>;
@group(0) @binding(14) var<storage, read> wcell: array<u32>;
@group(0) @binding(18) var<storage, read_write> corr: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    let xi = fpos[i];
    var m0 = vec4<f32>(0.0);
    var m1 = vec4<f32>(0.0);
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
                    moment_add(&m0, &m1, r, prm.mass * (1.0 / frho[j]) * kernel_gf(sqrt(r2)));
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
                    moment_add(&m0, &m1, r, (prm.mass * 1.0 / wrho[j]) * kernel_gf(sqrt(r2)));
                }
            }
        }
    }
    if (prm.n_structure == 0u) {
        let bm = correction_of(m0, m1);
        corr[2u * i] = bm[0];
        corr[2u * i + 1u] = bm[1];
    } else {
        corr[2u * i] = m0;
        corr[2u * i + 1u] = m1;
    }
}
