// Stage 3 of the counting sort. `scatter`: each particle takes a slot of its cell (atomic cursor, so
// the order within a cell is arbitrary); `cell_sort`: one thread per cell sorts its slots by particle
// index (insertion sort; cells hold a few particles), which makes the result equal to the CPU's stable
// counting sort exactly; `identity`: after a reorder the particles are in cell order, sorted[k] = k.

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> cell_of: array<u32>;
@group(0) @binding(2) var<storage, read> cell_start: array<u32>;
@group(0) @binding(3) var<storage, read_write> cursor: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> sorted: array<u32>;

@compute @workgroup_size(64)
fn scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    let c = cell_of[i];
    let slot = cell_start[c] + atomicAdd(&cursor[c], 1u);
    sorted[slot] = i;
}

@compute @workgroup_size(64)
fn cell_sort(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let c = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (c >= prm.dims.w) {
        return;
    }
    let s0 = cell_start[c];
    let s1 = cell_start[c + 1u];
    for (var a = s0 + 1u; a < s1; a++) {
        let v = sorted[a];
        var b = a;
        loop {
            if (b <= s0) {
                break;
            }
            let u = sorted[b - 1u];
            if (u <= v) {
                break;
            }
            sorted[b] = u;
            b = b - 1u;
        }
        sorted[b] = v;
    }
}

@compute @workgroup_size(64)
fn identity(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (k >= prm.n_fluid) {
        return;
    }
    sorted[k] = k;
}
