// Batched matrix products out0[r] = in0[r]·in1[r] (+ in2 bias, ReLU) with arbitrary strides, so
// the transposes of the backward passes are read in place. A 16×16 tile per workgroup, run in z.
//   rows × cols = the output's shape; k = inner size; a, b = in0's row and column strides;
//   c, d = in1's row and column strides; f0 = 1 adds the bias; f1 = 1 applies ReLU.

const T: u32 = 16u;
var<workgroup> ta: array<array<f32, 16>, 16>;
var<workgroup> tb: array<array<f32, 16>, 16>;

@compute @workgroup_size(16, 16, 1)
fn matmul(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let run = wg.z;
    let row = wg.y * T + lid.y;
    let col = wg.x * T + lid.x;
    let a_run = run * P.rows * P.k;
    let b_run = run * P.k * P.cols;
    var acc = 0.0;
    let tiles = (P.k + T - 1u) / T;
    for (var t = 0u; t < tiles; t++) {
        let ka = t * T + lid.x;
        let kb = t * T + lid.y;
        var va = 0.0;
        if (row < P.rows && ka < P.k) {
            va = in0[a_run + row * P.a + ka * P.b];
        }
        var vb = 0.0;
        if (kb < P.k && col < P.cols) {
            vb = in1[b_run + kb * P.c + col * P.d];
        }
        ta[lid.y][lid.x] = va;
        tb[lid.y][lid.x] = vb;
        workgroupBarrier();
        for (var i = 0u; i < T; i++) {
            acc += ta[lid.y][i] * tb[i][lid.x];
        }
        workgroupBarrier();
    }
    if (row < P.rows && col < P.cols) {
        if (P.f0 > 0.5) {
            acc += in2[run * P.cols + col];
        }
        if (P.f1 > 0.5) {
            acc = max(acc, 0.0);
        }
        out0[run * P.rows * P.cols + row * P.cols + col] = acc;
    }
}

// ReLU's backward: out0 = in0 (dy) where in1 (y) > 0; `rows` elements.
@compute @workgroup_size(256)
fn relu_mask(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i < P.rows) {
        out0[i] = select(0.0, in0[i], in1[i] > 0.0);
    }
}

// The bias gradient: out0[r, j] = Σ_row in0[r, row, j]; run in z.
@compute @workgroup_size(64)
fn col_sum(@builtin(global_invocation_id) g: vec3<u32>) {
    let j = g.x;
    let run = g.z;
    if (j < P.cols) {
        var s = 0.0;
        for (var r = 0u; r < P.rows; r++) {
            s += in0[run * P.rows * P.cols + r * P.cols + j];
        }
        out0[run * P.cols + j] = s;
    }
}
