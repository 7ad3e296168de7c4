// Prepended to every kernel file by the GPU backend: helpers every family uses. Each family
// declares its own parameter block at binding 0 (a struct with named fields, mirrored by a
// `#[repr(C)]` struct in src/backend/gpu/kernels/<family>.rs) and names its operands: inputs at
// bindings 1–4 (read-only), outputs at 5–7 (read-write).

// The flat index of a 1-D dispatch tiled over x and y (at most 65535 workgroups of 256 in x).
fn flat(g: vec3<u32>) -> u32 {
    return g.x + g.y * 65535u * 256u;
}

// Per-run reductions use one workgroup of 256 per run (z): each thread leaves its partial sum in
// `partial`, and `reduce` adds them up in a tree, returning the total to every thread.
var<workgroup> partial: array<f32, 256>;

fn reduce(lid: u32) -> f32 {
    workgroupBarrier();
    for (var s = 128u; s > 0u; s >>= 1u) {
        if (lid < s) {
            partial[lid] += partial[lid + s];
        }
        workgroupBarrier();
    }
    return partial[0];
}
