// Batched matrix products out0[r] = in0[r]·in1[r] (+ in2 bias, ReLU) with arbitrary strides, so
// the transposes of the backward passes are read in place. A 16×16 tile per workgroup, run in z.
//   rows × cols = the output's shape; k = inner size; a, b = in0's row and column strides;
//   c, d = in1's row and column strides; f0 = 1 adds the bias; f1 = 1 applies ReLU.
// ReLU's backward is folded into the products that read dz = dy ⊙ (y > 0): f2 = 1 reads in0 as
// zero where in3 (y, laid out as in0) is not positive, f3 = 1 does the same for in1.
// g > 0: in1 and the bias have g runs, repeated over the output's (one network, stacked inputs).
// e = 1 also writes the column sums of in1 as read (Σ over k, mask applied) to out1[run, col]:
// the bias gradient Σ_rows dz beside dW = xᵀ·dz. The top row of workgroups writes them, each
// thread summing what it staged and the workgroup adding those partial sums up at the end.

const T: u32 = 16u;

// The run of in1 and the bias that output run `run` reads.
fn b_run_of(run: u32) -> u32 {
    return select(run, run % P.g, P.g > 0u);
}
var<workgroup> ta: array<array<f32, 16>, 16>;
var<workgroup> tb: array<array<f32, 16>, 16>;

@compute @workgroup_size(16, 16, 1)
fn matmul(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let run = wg.z;
    let row = wg.y * T + lid.y;
    let col = wg.x * T + lid.x;
    let a_run = run * P.rows * P.k;
    let b_run = b_run_of(run) * P.k * P.cols;
    var acc = 0.0;
    var staged_sum = 0.0;
    let tiles = (P.k + T - 1u) / T;
    for (var t = 0u; t < tiles; t++) {
        let ka = t * T + lid.x;
        let kb = t * T + lid.y;
        var va = 0.0;
        if (row < P.rows && ka < P.k) {
            let at = a_run + row * P.a + ka * P.b;
            va = in0[at];
            if (P.f2 > 0.5 && in3[at] <= 0.0) {
                va = 0.0;
            }
        }
        var vb = 0.0;
        if (kb < P.k && col < P.cols) {
            let at = b_run + kb * P.c + col * P.d;
            vb = in1[at];
            if (P.f3 > 0.5 && in3[at] <= 0.0) {
                vb = 0.0;
            }
        }
        ta[lid.y][lid.x] = va;
        tb[lid.y][lid.x] = vb;
        staged_sum += vb;
        workgroupBarrier();
        for (var i = 0u; i < T; i++) {
            acc += ta[lid.y][i] * tb[i][lid.x];
        }
        workgroupBarrier();
    }
    // Column col's 16 partial sums, one per row of threads, added by the first row.
    tb[lid.y][lid.x] = staged_sum;
    workgroupBarrier();
    if (P.e == 1u && wg.y == 0u && lid.y == 0u && col < P.cols) {
        var s = 0.0;
        for (var i = 0u; i < T; i++) {
            s += tb[i][lid.x];
        }
        out1[run * P.cols + col] = s;
    }
    if (row < P.rows && col < P.cols) {
        if (P.f0 > 0.5) {
            acc += in2[b_run_of(run) * P.cols + col];
        }
        if (P.f1 > 0.5) {
            acc = max(acc, 0.0);
        }
        out0[run * P.rows * P.cols + row * P.cols + col] = acc;
    }
}

// The same product for large outputs (rows and cols of at least 64, chosen by the host): a 64×64
// tile per workgroup of 16×16 threads, each computing 4×4 outputs (rows ly + 16i, columns
// lx + 16j of the tile) from 16-deep slices of in0 and in1 staged in workgroup memory, so each
// pair of barriers serves 256 multiply-adds per thread instead of 16. Parameters as above.
const BIG: u32 = 64u;
const DEPTH: u32 = 16u;
var<workgroup> sa: array<array<f32, 64>, 16>;
var<workgroup> sb: array<array<f32, 64>, 16>;

// Where the e-th of a thread group's 1024 staged numbers sits: (row or column of the tile, step of
// the slice), with consecutive e along the slice when the operand is contiguous along k, else
// along the tile.
fn staged(e: u32, along_k: bool) -> vec2<u32> {
    if (along_k) {
        return vec2<u32>(e / DEPTH, e % DEPTH);
    }
    return vec2<u32>(e % BIG, e / BIG);
}

@compute @workgroup_size(16, 16, 1)
fn matmul_tiled(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
) {
    let run = wg.z;
    let row0 = wg.y * BIG;
    let col0 = wg.x * BIG;
    let a_run = run * P.rows * P.k;
    let b_run = b_run_of(run) * P.k * P.cols;
    var acc: array<array<f32, 4>, 4>;
    // What this thread staged of in1, summed per q; its column is the same in every slice.
    var staged_sums: array<f32, 4>;
    let slices = (P.k + DEPTH - 1u) / DEPTH;
    for (var t = 0u; t < slices; t++) {
        // 64 rows × 16 of in0 and 16 × 64 columns of in1: four numbers of each per thread, with
        // neighbouring threads on neighbouring addresses (along k where a row is contiguous, as
        // for x·W, along the rows where a column is, as for xᵀ in xᵀ·dz; likewise for in1).
        for (var q = 0u; q < 4u; q++) {
            let e = li + 256u * q;
            let sa_at = staged(e, P.b == 1u);
            let r = sa_at.x;
            let ka = t * DEPTH + sa_at.y;
            var va = 0.0;
            if (row0 + r < P.rows && ka < P.k) {
                let at = a_run + (row0 + r) * P.a + ka * P.b;
                va = in0[at];
                if (P.f2 > 0.5 && in3[at] <= 0.0) {
                    va = 0.0;
                }
            }
            sa[sa_at.y][r] = va;
            let sb_at = staged(e, P.c == 1u);
            let c = sb_at.x;
            let kb = t * DEPTH + sb_at.y;
            var vb = 0.0;
            if (kb < P.k && col0 + c < P.cols) {
                let at = b_run + kb * P.c + (col0 + c) * P.d;
                vb = in1[at];
                if (P.f3 > 0.5 && in3[at] <= 0.0) {
                    vb = 0.0;
                }
            }
            sb[sb_at.y][c] = vb;
            staged_sums[q] += vb;
        }
        workgroupBarrier();
        for (var kk = 0u; kk < DEPTH; kk++) {
            var av: array<f32, 4>;
            var bv: array<f32, 4>;
            for (var i = 0u; i < 4u; i++) {
                av[i] = sa[kk][lid.y + 16u * i];
                bv[i] = sb[kk][lid.x + 16u * i];
            }
            for (var i = 0u; i < 4u; i++) {
                for (var j = 0u; j < 4u; j++) {
                    acc[i][j] += av[i] * bv[j];
                }
            }
        }
        workgroupBarrier();
    }
    // Each of the tile's 64 columns has 16 partial sums, left where their numbers were staged;
    // 64 threads add them up.
    for (var q = 0u; q < 4u; q++) {
        let sb_at = staged(li + 256u * q, P.c == 1u);
        sb[sb_at.y][sb_at.x] = staged_sums[q];
    }
    workgroupBarrier();
    if (P.e == 1u && wg.y == 0u && li < BIG && col0 + li < P.cols) {
        var s = 0.0;
        for (var i = 0u; i < DEPTH; i++) {
            s += sb[i][li];
        }
        out1[run * P.cols + col0 + li] = s;
    }
    for (var i = 0u; i < 4u; i++) {
        let row = row0 + lid.y + 16u * i;
        for (var j = 0u; j < 4u; j++) {
            let col = col0 + lid.x + 16u * j;
            if (row < P.rows && col < P.cols) {
                var v = acc[i][j];
                if (P.f0 > 0.5) {
                    v += in2[b_run_of(run) * P.cols + col];
                }
                if (P.f1 > 0.5) {
                    v = max(v, 0.0);
                }
                out0[run * P.rows * P.cols + row * P.cols + col] = v;
            }
        }
    }
}
