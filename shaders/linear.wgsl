// Batched matrix products c[r] = a[r]·b[r] (+ bias, ReLU) with arbitrary strides, so the
// transposes of the backward passes are read in place. A 16×16 tile per workgroup, run in z.
// ReLU's backward is folded into the products that read dz = dy ⊙ (y > 0): `mask_a` reads a as
// zero where `mask` (y, laid out as a) is not positive, `mask_b` does the same for b.
// `col_sums` = 1 also writes the column sums of b as read (Σ over the inner size, mask applied):
// the bias gradient Σ_rows dz beside dW = xᵀ·dz. The top row of workgroups writes them, each
// thread summing what it staged and the workgroup adding those partial sums up at the end.

struct ProductParams {
    // The output's rows and columns, and the inner size.
    rows: u32,
    cols: u32,
    inner: u32,
    // a's row and column strides, then b's.
    a_row_stride: u32,
    a_col_stride: u32,
    b_row_stride: u32,
    b_col_stride: u32,
    // Flags (0 or 1).
    add_bias: u32,
    relu: u32,
    mask_a: u32,
    mask_b: u32,
    col_sums: u32,
    // > 0: b and the bias have this many runs, repeated over the output's (one network over
    // stacked inputs); 0: as many as the output.
    b_runs: u32,
}

@group(0) @binding(0) var<uniform> shape: ProductParams;
@group(0) @binding(1) var<storage, read> a: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f32>;
@group(0) @binding(3) var<storage, read> bias: array<f32>;
@group(0) @binding(4) var<storage, read> mask: array<f32>;
@group(0) @binding(5) var<storage, read_write> c: array<f32>;
@group(0) @binding(6) var<storage, read_write> b_col_sums: array<f32>;

const T: u32 = 16u;

// The run of b and the bias that output run `run` reads.
fn b_run_of(run: u32) -> u32 {
    return select(run, run % shape.b_runs, shape.b_runs > 0u);
}
var<workgroup> ta: array<array<f32, 16>, 16>;
var<workgroup> tb: array<array<f32, 16>, 16>;

@compute @workgroup_size(16, 16, 1)
fn matmul(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let s = shape;
    let run = wg.z;
    let row = wg.y * T + lid.y;
    let col = wg.x * T + lid.x;
    let a_run = run * s.rows * s.inner;
    let b_run = b_run_of(run) * s.inner * s.cols;
    var acc = 0.0;
    var staged_sum = 0.0;
    let tiles = (s.inner + T - 1u) / T;
    for (var t = 0u; t < tiles; t++) {
        let ka = t * T + lid.x;
        let kb = t * T + lid.y;
        var va = 0.0;
        if (row < s.rows && ka < s.inner) {
            let at = a_run + row * s.a_row_stride + ka * s.a_col_stride;
            va = a[at];
            if (s.mask_a == 1u && mask[at] <= 0.0) {
                va = 0.0;
            }
        }
        var vb = 0.0;
        if (kb < s.inner && col < s.cols) {
            let at = b_run + kb * s.b_row_stride + col * s.b_col_stride;
            vb = b[at];
            if (s.mask_b == 1u && mask[at] <= 0.0) {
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
    if (s.col_sums == 1u && wg.y == 0u && lid.y == 0u && col < s.cols) {
        var total = 0.0;
        for (var i = 0u; i < T; i++) {
            total += tb[i][lid.x];
        }
        b_col_sums[run * s.cols + col] = total;
    }
    if (row < s.rows && col < s.cols) {
        if (s.add_bias == 1u) {
            acc += bias[b_run_of(run) * s.cols + col];
        }
        if (s.relu == 1u) {
            acc = max(acc, 0.0);
        }
        c[run * s.rows * s.cols + row * s.cols + col] = acc;
    }
}

// The same product for large outputs (rows and cols of at least 64, chosen by the host): a 64×64
// tile per workgroup of 16×16 threads, each computing 4×4 outputs (rows ly + 16i, columns
// lx + 16j of the tile) from 16-deep slices of a and b staged in workgroup memory, so each pair
// of barriers serves 256 multiply-adds per thread instead of 16. Parameters as above.
const BIG: u32 = 64u;
const DEPTH: u32 = 16u;
var<workgroup> sa: array<array<f32, 64>, 16>;
var<workgroup> sb: array<array<f32, 64>, 16>;

// Where the e-th of a thread group's 1024 staged numbers sits: (row or column of the tile, step of
// the slice), with consecutive e along the slice when the operand is contiguous along the inner
// size, else along the tile.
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
    let s = shape;
    let run = wg.z;
    let row0 = wg.y * BIG;
    let col0 = wg.x * BIG;
    let a_run = run * s.rows * s.inner;
    let b_run = b_run_of(run) * s.inner * s.cols;
    var acc: array<array<f32, 4>, 4>;
    // What this thread staged of b, summed per q; its column is the same in every slice.
    var staged_sums: array<f32, 4>;
    let slices = (s.inner + DEPTH - 1u) / DEPTH;
    for (var t = 0u; t < slices; t++) {
        // 64 rows × 16 of a and 16 × 64 columns of b: four numbers of each per thread, with
        // neighbouring threads on neighbouring addresses (along the inner size where a row is
        // contiguous, as for x·W, along the rows where a column is, as for xᵀ in xᵀ·dz).
        for (var q = 0u; q < 4u; q++) {
            let e = li + 256u * q;
            let sa_at = staged(e, s.a_col_stride == 1u);
            let r = sa_at.x;
            let ka = t * DEPTH + sa_at.y;
            var va = 0.0;
            if (row0 + r < s.rows && ka < s.inner) {
                let at = a_run + (row0 + r) * s.a_row_stride + ka * s.a_col_stride;
                va = a[at];
                if (s.mask_a == 1u && mask[at] <= 0.0) {
                    va = 0.0;
                }
            }
            sa[sa_at.y][r] = va;
            let sb_at = staged(e, s.b_row_stride == 1u);
            let cc = sb_at.x;
            let kb = t * DEPTH + sb_at.y;
            var vb = 0.0;
            if (kb < s.inner && col0 + cc < s.cols) {
                let at = b_run + kb * s.b_row_stride + (col0 + cc) * s.b_col_stride;
                vb = b[at];
                if (s.mask_b == 1u && mask[at] <= 0.0) {
                    vb = 0.0;
                }
            }
            sb[sb_at.y][cc] = vb;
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
        let sb_at = staged(li + 256u * q, s.b_row_stride == 1u);
        sb[sb_at.y][sb_at.x] = staged_sums[q];
    }
    workgroupBarrier();
    if (s.col_sums == 1u && wg.y == 0u && li < BIG && col0 + li < s.cols) {
        var total = 0.0;
        for (var i = 0u; i < DEPTH; i++) {
            total += sb[i][li];
        }
        b_col_sums[run * s.cols + col0 + li] = total;
    }
    for (var i = 0u; i < 4u; i++) {
        let row = row0 + lid.y + 16u * i;
        for (var j = 0u; j < 4u; j++) {
            let col = col0 + lid.x + 16u * j;
            if (row < s.rows && col < s.cols) {
                var v = acc[i][j];
                if (s.add_bias == 1u) {
                    v += bias[b_run_of(run) * s.cols + col];
                }
                if (s.relu == 1u) {
                    v = max(v, 0.0);
                }
                c[run * s.rows * s.cols + row * s.cols + col] = v;
            }
        }
    }
}
