// max |v|^2 and max |a|^2 over the fluid: a workgroup reduction, then one atomicMax per workgroup on
// the f32 bit patterns (order-preserving for non-negative floats; any NaN, either sign, compares above
// +inf, so a blow-up propagates as the CPU's nan_max does). `out` is cleared by the host first.

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> acc: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> out: array<atomic<u32>, 2>;

var<workgroup> su: array<u32, 256>;
var<workgroup> sa: array<u32, 256>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 256u; // 2D dispatch grid (x <= 65535 workgroups)
    let l = lid.x;
    var u = 0u;
    var a = 0u;
    if (i < prm.n_fluid) {
        let v = vel[i];
        let w = acc[i];
        u = bitcast<u32>(dot(v, v));
        a = bitcast<u32>(dot(w, w));
    }
    su[l] = u;
    sa[l] = a;
    workgroupBarrier();
    for (var s = 128u; s > 0u; s = s >> 1u) {
        if (l < s) {
            su[l] = max(su[l], su[l + s]);
            sa[l] = max(sa[l], sa[l + s]);
        }
        workgroupBarrier();
    }
    if (l == 0u) {
        atomicMax(&out[0], su[0]);
        atomicMax(&out[1], sa[0]);
    }
}
