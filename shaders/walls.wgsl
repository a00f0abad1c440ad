// Wall particle density, pressure and viscous velocity from their fluid neighbours, as cpu::walls:
// EOS walls (summation with the precomputed wall part, or the continuity rate), Adami's extrapolated
// pressure, and no-slip `2 v_w - v~_w`.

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
@group(0) @binding(10) var<storage, read> wacc: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read> wsum: array<f32>;
@group(0) @binding(12) var<storage, read_write> wrho: array<f32>;
@group(0) @binding(13) var<storage, read_write> wp: array<f32>;
@group(0) @binding(14) var<storage, read_write> wdrho: array<f32>;
@group(0) @binding(15) var<storage, read_write> wvisc: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_wall) {
        return;
    }
    let xw = wpos[i];
    let vw = wvel[i];
    var sw = 0.0;
    var spw = 0.0;
    var srw = vec4<f32>(0.0);
    var svw = vec4<f32>(0.0);
    var dr = 0.0;
    let b = search_box(xw);
    for (var z = b.lo.z; z <= b.hi.z; z++) {
        for (var y = b.lo.y; y <= b.hi.y; y++) {
            let s0 = fcell[cell_linear(vec3<u32>(b.lo.x, y, z))];
            let s1 = fcell[cell_linear(vec3<u32>(b.hi.x, y, z)) + 1u];
            for (var s = s0; s < s1; s++) {
                let j = fsorted[s];
                let r = xw - fpos[j];
                let r2 = dot(r, r);
                if (r2 < prm.s2) {
                    let rr = sqrt(r2);
                    let wv = kernel_w(rr);
                    let gf = kernel_gf(rr);
                    sw += wv;
                    spw += fp[j] * wv;
                    srw += r * (frho[j] * wv);
                    svw += fvel[j] * wv;
                    dr += prm.mass * dot(vw - fvel[j], r * gf);
                }
            }
        }
    }
    if (prm.adami == 1u) {
        if (sw > 0.0) {
            var pw = (spw + dot(stp.gravity - wacc[i], srw)) / sw;
            if (prm.density == 0u) {
                pw = max(pw, 0.0);
            }
            wp[i] = pw;
            wrho[i] = tait_density(pw);
        } else {
            wp[i] = 0.0;
            wrho[i] = prm.rho0;
        }
    } else {
        var rho = wrho[i];
        if (prm.density == 2u) {
            wdrho[i] = dr;
        } else if (prm.density == 0u) {
            rho = max(prm.mass * (wsum[i] + sw), prm.rho0);
        } else {
            rho = prm.mass * (wsum[i] + sw);
        }
        wrho[i] = rho;
        wp[i] = tait_pressure(rho);
    }
    if (prm.no_slip == 1u && sw > 0.0) {
        wvisc[i] = vw * 2.0 - svw / sw;
    } else {
        wvisc[i] = vw;
    }
}
