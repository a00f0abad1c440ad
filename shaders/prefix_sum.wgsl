// Exclusive prefix sum of u32, in place, by blocks of 256: `scan_blocks` scans each block and writes
// its total to `sums`; the host scans `sums` the same way (recursively) and `add_offsets` adds each
// block's offset back. Standalone (common.wgsl is not prepended).

struct ScanParams {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> sp: ScanParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> sums: array<u32>;

var<workgroup> tmp: array<u32, 256>;

@compute @workgroup_size(256)
fn scan_blocks(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    // blocks are laid out over a 2D dispatch grid (x <= 65535 workgroups): b is the block
    let b = wid.x + wid.y * nwg.x;
    if (b * 256u >= sp.n) {
        return;
    }
    let l = lid.x;
    let i = b * 256u + l;
    var v = 0u;
    if (i < sp.n) {
        v = data[i];
    }
    tmp[l] = v;
    workgroupBarrier();
    for (var off = 1u; off < 256u; off = off * 2u) {
        var t = 0u;
        if (l >= off) {
            t = tmp[l - off];
        }
        workgroupBarrier();
        tmp[l] = tmp[l] + t;
        workgroupBarrier();
    }
    if (i < sp.n) {
        data[i] = tmp[l] - v;
    }
    if (l == 255u) {
        sums[b] = tmp[255];
    }
}

@compute @workgroup_size(256)
fn add_offsets(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let b = wid.x + wid.y * nwg.x;
    let i = b * 256u + lid.x;
    if (i < sp.n) {
        data[i] = data[i] + sums[b];
    }
}
