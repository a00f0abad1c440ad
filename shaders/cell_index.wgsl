// Stage 1 of the counting sort: each fluid particle's cell, and the per-cell counts (atomic).
// `counts` is the cell_start buffer before its exclusive prefix sum (cleared by the host first).

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> cell_of: array<u32>;
@group(0) @binding(3) var<storage, read_write> counts: array<atomic<u32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u; // 2D dispatch grid (x <= 65535 workgroups)
    if (i >= prm.n_fluid) {
        return;
    }
    let c = cell_linear(cell_coords(pos[i]));
    cell_of[i] = c;
    atomicAdd(&counts[c], 1u);
}
