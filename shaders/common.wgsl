// Prepended to every kernel file by the GPU backend: the parameter block and the bindings that
// every kernel shares (each entry point uses some of them; inputs are read-only, outputs are
// read-write).
struct Params {
    p: u32,
    rows: u32,
    cols: u32,
    k: u32,
    a: u32,
    b: u32,
    c: u32,
    d: u32,
    f0: f32,
    f1: f32,
    f2: f32,
    f3: f32,
    e: u32,
    f: u32,
    g: u32,
    h: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> in0: array<f32>;
@group(0) @binding(2) var<storage, read> in1: array<f32>;
@group(0) @binding(3) var<storage, read> in2: array<f32>;
@group(0) @binding(4) var<storage, read> in3: array<f32>;
@group(0) @binding(5) var<storage, read_write> out0: array<f32>;
@group(0) @binding(6) var<storage, read_write> out1: array<f32>;
@group(0) @binding(7) var<storage, read_write> out2: array<f32>;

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
