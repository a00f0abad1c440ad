// Summation density (K-2), as cpu::density: rho_i = m (sum_f W + (sum_w W + sum_s s_k W)), self
// included, over the same cells and in the same order as the CPU (fluid, fixed walls, then the
// structure particles of a coupled run, each with its mass scale s_k); `summation-corrected` takes
// max(rho, rho0). Not run with the continuity density.

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> fpos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> fsorted: array<u32>;
@group(0) @binding(3) var<storage, read> fcell: array<u32>;
@group(0) @binding(4) var<storage, read> wpos: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> wsorted: array<u32>;
@group(0) @binding(6) var<storage, read> wcell: array<u32>;
@group(0) @binding(7) var<storage, read_write> rho: array<f32>;
@group(0) @binding(8) var<storage, read> spos: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> ssorted: array<u32>;
@group(0) @binding(10) var<storage, read> scell: array<u32>;
@group(0) @binding(11) var<storage, read> sscale: array<f32>;
@group(0) @binding(12) var<uniform> sgrid: Params;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    let xi = fpos[i];
    let b = search_box(xi);
    var sum_f = kernel_w(0.0);
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = fcell[cell_linear(vec3<u32>(b.lo.x, y, z))];
            let s1 = fcell[cell_linear(vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let j = fsorted[s];
                let r = xi - fpos[j];
                let r2 = dot(r, r);
                if (r2 < prm.s2 && j != i) {
                    sum_f += kernel_w(sqrt(r2));
                }
            }
        }
    }
    var sum_w = 0.0;
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = wcell[cell_linear(vec3<u32>(b.lo.x, y, z))];
            let s1 = wcell[cell_linear(vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let j = wsorted[s];
                let r = xi - wpos[j];
                let r2 = dot(r, r);
                if (r2 < prm.s2) {
                    sum_w += kernel_w(sqrt(r2));
                }
            }
        }
    }
    var sum_s = 0.0;
    if (prm.n_structure > 0u) {
        let g = sgrid;
        let bs = search_box_g(g, xi);
        for (var z = bs.lo.z; z <= bs.hi.z; z++) {
            for (var y = bs.lo.y; y <= bs.hi.y; y++) {
                let s0 = scell[cell_linear_g(g, vec3<u32>(bs.lo.x, y, z))];
                let s1 = scell[cell_linear_g(g, vec3<u32>(bs.hi.x, y, z)) + 1u];
                for (var s = s0; s < s1; s++) {
                    let j = ssorted[s];
                    let r = xi - spos[j];
                    let r2 = dot(r, r);
                    if (r2 < prm.s2) {
                        sum_s += kernel_w(sqrt(r2)) * sscale[j];
                    }
                }
            }
        }
    }
    let rr = prm.mass * (sum_f + (sum_w + sum_s));
    if (prm.density == 0u) {
        rho[i] = max(rr, prm.rho0);
    } else if (prm.density == 1u) {
        rho[i] = rr;
    }
}
