// Particle shifting (`numerics.shifting = "delta-plus"`), as cpu::shifting (same neighbours, same
// order, same operations): `main` computes each fluid particle's shift
// dr_i = -A h u_max dt sum_j [1 + 0.2 (W_ij / W(dx))^4] gradW_ij V_j over fluid and fixed-wall
// neighbours, then the structure's (moving walls, a coupled run's solid; each with its mass scale)
// (a wall's volume at the fluid particle's density), none at the free surface (the moment
// matrix's smallest eigenvalue below 0.4, by eigen_below), along it only near it (below 0.75);
// `drift_shifted` is the drift x += v dt + dr. u_max comes from the reduction run after the first
// half kick (`maxima`, the f32 bits of max |v|^2), the state is the last evaluation's (positions,
// densities, the structure where the last evaluation saw it; the continuity density is advanced and
// the structure moved after this).

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<uniform> stp: Step;
@group(0) @binding(2) var<storage, read> fpos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> frho: array<f32>;
@group(0) @binding(6) var<storage, read> fsorted: array<u32>;
@group(0) @binding(7) var<storage, read> fcell: array<u32>;
@group(0) @binding(8) var<storage, read> wpos: array<vec4<f32>>;
@group(0) @binding(13) var<storage, read> wsorted: array<u32>;
@group(0) @binding(14) var<storage, read> wcell: array<u32>;
@group(0) @binding(20) var<storage, read> maxima: array<u32, 2>;
@group(0) @binding(21) var<storage, read_write> shift: array<vec4<f32>>;
@group(0) @binding(22) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(23) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(24) var<storage, read> dr: array<vec4<f32>>;
@group(0) @binding(25) var<storage, read> spos: array<vec4<f32>>;
@group(0) @binding(26) var<storage, read> ssorted: array<u32>;
@group(0) @binding(27) var<storage, read> scell: array<u32>;
@group(0) @binding(28) var<storage, read> sscale: array<f32>;
@group(0) @binding(29) var<uniform> sgrid: Params;

// Whether the smallest eigenvalue of the symmetric M (m0 = xx, yy, zz, xy; m1 = xz, yz) is below t:
// M - t I not positive definite (Sylvester), as physics::correction::min_eigenvalue_below.
fn eigen_below(m0: vec4<f32>, m1: vec4<f32>, t: f32) -> bool {
    let a = m0.x - t;
    let b = m0.y - t;
    let xy = m0.w;
    let minor2 = a * b - xy * xy;
    if (prm.dim == 2u) {
        return !(a > 0.0 && minor2 > 0.0);
    }
    let c = m0.z - t;
    let xz = m1.x;
    let yz = m1.y;
    let det = a * (b * c - yz * yz) - xy * (xy * c - yz * xz) + xz * (xy * yz - b * xz);
    return !(a > 0.0 && minor2 > 0.0 && det > 0.0);
}

// One neighbour's terms (cpu::shifting's `add`): r = x_i - x_j, volume v; the moment term as
// common.wgsl's moment_add.
fn add(
    m0: ptr<function, vec4<f32>>,
    m1: ptr<function, vec4<f32>>,
    g: ptr<function, vec4<f32>>,
    sh: ptr<function, vec4<f32>>,
    r: vec4<f32>,
    r2: f32,
    v: f32,
) {
    let gf = kernel_gf(sqrt(r2));
    let grad = r * gf;
    let q = kernel_w(sqrt(r2)) / prm.w_dx;
    let q2 = q * q;
    let c = v * gf;
    *m0 -= vec4<f32>(r.x * r.x, r.y * r.y, r.z * r.z, r.x * r.y) * c;
    *m1 -= vec4<f32>(r.x * r.z, r.y * r.z, 0.0, 0.0) * c;
    *g += grad * v;
    *sh += grad * (v * (1.0 + 0.2 * q2 * q2));
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    let xi = fpos[i];
    let inv_rhoi = 1.0 / frho[i];
    var m0 = vec4<f32>(0.0);
    var m1 = vec4<f32>(0.0);
    var g = vec4<f32>(0.0);
    var sh = vec4<f32>(0.0);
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
                    add(&m0, &m1, &g, &sh, r, r2, prm.mass * (1.0 / frho[j]));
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
                    // a wall neighbour as a ghost of the fluid particle (its density)
                    add(&m0, &m1, &g, &sh, r, r2, prm.mass * inv_rhoi);
                }
            }
        }
    }
    if (prm.n_structure > 0u) {
        let gs = sgrid;
        let bs = search_box_g(gs, xi);
        for (var z = bs.lo.z; z <= bs.hi.z; z++) {
            for (var y = bs.lo.y; y <= bs.hi.y; y++) {
                let s0 = scell[cell_linear_g(gs, vec3<u32>(bs.lo.x, y, z))];
                let s1 = scell[cell_linear_g(gs, vec3<u32>(bs.hi.x, y, z)) + 1u];
                for (var s = s0; s < s1; s++) {
                    let j = ssorted[s];
                    let r = xi - spos[j];
                    let r2 = dot(r, r);
                    if (r2 < prm.s2) {
                        add(&m0, &m1, &g, &sh, r, r2, prm.mass * sscale[j] * inv_rhoi);
                    }
                }
            }
        }
    }
    let u_max = sqrt(bitcast<f32>(maxima[0]));
    let scale = prm.shift_ah * u_max * stp.dt;
    var d = sh * scale;
    if (eigen_below(m0, m1, 0.4)) {
        d = vec4<f32>(0.0);
    } else if (eigen_below(m0, m1, 0.75)) {
        let gn = sqrt(dot(g, g));
        if (gn > 0.0) {
            let n = g / gn;
            d -= n * dot(n, d);
        }
    }
    shift[i] = d;
}

@compute @workgroup_size(64)
fn drift_shifted(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    pos[i] = pos[i] + (vel[i] * stp.dt + dr[i]);
}
