// Data movement and small elementwise operations. Sizes: rows = how many rows (over all runs),
// cols = the output's columns; other fields as each kernel says.

// Columns: out0[row, a + j] = in0[row, b + j] for j < k; in0 has c columns, out0 has cols.
@compute @workgroup_size(256)
fn copy_cols(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows * P.k) {
        return;
    }
    let row = i / P.k;
    let j = i % P.k;
    out0[row * P.cols + P.a + j] = in0[row * P.c + P.b + j];
}

// Up to four tensors side by side into columns k.. of out0 (cols columns): out0[row, k + j] is
// in0[row, j] for j < a, then in1 (b columns), in2 (c) and in3 (d); a part not given has width 0.
// The result is written e times along the run axis (copy c at rows c·rows..).
@compute @workgroup_size(256)
fn concat(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    let width = P.a + P.b + P.c + P.d;
    if (i >= P.rows * width) {
        return;
    }
    let row = i / width;
    let j = i % width;
    var v: f32;
    if (j < P.a) {
        v = in0[row * P.a + j];
    } else if (j < P.a + P.b) {
        v = in1[row * P.b + j - P.a];
    } else if (j < P.a + P.b + P.c) {
        v = in2[row * P.c + j - P.a - P.b];
    } else {
        v = in3[row * P.d + j - P.a - P.b - P.c];
    }
    for (var copy = 0u; copy < P.e; copy++) {
        out0[(copy * P.rows + row) * P.cols + P.k + j] = v;
    }
}

// e stacks (in0, in1, in2, each of a columns) beside the one-hot of d columns of the labels in3,
// one stack after another along the run axis, from element k of out0: rows = rows per stack,
// cols = a + d.
@compute @workgroup_size(256)
fn stack_one_hot(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    let per_stack = P.rows * P.cols;
    if (i >= P.e * per_stack) {
        return;
    }
    let stack = i / per_stack;
    let row = (i % per_stack) / P.cols;
    let j = i % P.cols;
    let at = row * P.a + j;
    var v: f32;
    if (j >= P.a) {
        v = select(0.0, 1.0, u32(in3[row]) == j - P.a);
    } else if (stack == 0u) {
        v = in0[at];
    } else if (stack == 1u) {
        v = in1[at];
    } else {
        v = in2[at];
    }
    out0[P.k + i] = v;
}

// Gather rows: out0[i, :] = in0[u32(in1[i]), :]; rows = indices, cols = width.
@compute @workgroup_size(256)
fn gather(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows * P.cols) {
        return;
    }
    let row = i / P.cols;
    let j = i % P.cols;
    out0[i] = in0[u32(in1[row]) * P.cols + j];
}

// Sum of the k groups of runs, columns b..b + cols of each c-column row: out0[row, j] =
// Σ_g in0[g·d + row·c + b + j], where d = elements per group of in0; rows = elements of out0.
@compute @workgroup_size(256)
fn sum_groups(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows) {
        return;
    }
    let at = i / P.cols * P.c + P.b + i % P.cols;
    var s = 0.0;
    for (var grp = 0u; grp < P.k; grp++) {
        s += in0[grp * P.d + at];
    }
    out0[i] = s;
}

// One-hot rows of `cols` columns from labels in0; rows labels.
@compute @workgroup_size(256)
fn one_hot(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows * P.cols) {
        return;
    }
    out0[i] = select(0.0, 1.0, u32(in0[i / P.cols]) == i % P.cols);
}

// out0 = in0 + f0, over rows elements.
@compute @workgroup_size(256)
fn map(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows) {
        return;
    }
    out0[i] = in0[i] + P.f0;
}

// The twin critics' values of row i (of p·rows) in q = [2p, rows, 1]: the first critic's at i,
// the second's at p·rows + i.
fn twin_second(i: u32) -> u32 {
    return P.p * P.rows + i;
}

// Soft Bellman target: out0 = r + γ(1 − done)(min(Q'_1, Q'_2) − α log π'); in0 = r, in1 = done,
// in2 = both Q' ([2p, rows, 1]), in3 = log π', out1 (read) = log α per run; rows = B per run,
// p runs; f0 = γ.
@compute @workgroup_size(256)
fn soft_target(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.p * P.rows) {
        return;
    }
    let alpha = exp(out1[i / P.rows]);
    let min_q = min(in2[i], in2[twin_second(i)]);
    out0[i] = in0[i] + P.f0 * (1.0 - in1[i]) * (min_q - alpha * in3[i]);
}

// Mean of each run's rows·cols values into out0[run]; with a = 1, −(mean + f0) instead (the
// temperature's gradient from log π, f0 the target entropy).
@compute @workgroup_size(256)
fn mean(@builtin(local_invocation_id) l: vec3<u32>, @builtin(workgroup_id) wg: vec3<u32>) {
    let n = P.rows * P.cols;
    var s = 0.0;
    for (var i = l.x; i < n; i += 256u) {
        s += in0[wg.z * n + i];
    }
    partial[l.x] = s;
    let total = reduce(l.x);
    if (l.x == 0u) {
        let m = total / f32(n);
        out0[wg.z] = select(m, -(m + P.f0), P.a == 1u);
    }
}

// Both critics' MSE to the target: in0 = q [2P, B], in1 = y [P, B]; out0 = loss per run,
// out1 = dL/dq. rows = B.
@compute @workgroup_size(256)
fn mse_twin(@builtin(local_invocation_id) l: vec3<u32>, @builtin(workgroup_id) wg: vec3<u32>) {
    let run = wg.z;
    let inv = 1.0 / f32(P.rows);
    var s = 0.0;
    for (var c = 0u; c < 2u; c++) {
        for (var b = l.x; b < P.rows; b += 256u) {
            let i = (c * P.p + run) * P.rows + b;
            let diff = in0[i] - in1[run * P.rows + b];
            s += diff * diff * inv;
            out1[i] = 2.0 * diff * inv;
        }
    }
    partial[l.x] = s;
    let total = reduce(l.x);
    if (l.x == 0u) {
        out0[run] = total;
    }
}

// The actor's loss mean(α log π − min(Q_1, Q_2)): in0 = log π, in1 = both Q ([2p, rows, 1]),
// in2 = log α per run; out0 = loss, out1 = dL/dlogπ, out2 = dL/dQ (to the smaller critic, the first
// on ties). rows = B.
@compute @workgroup_size(256)
fn actor_loss(@builtin(local_invocation_id) l: vec3<u32>, @builtin(workgroup_id) wg: vec3<u32>) {
    let run = wg.z;
    let inv = 1.0 / f32(P.rows);
    let alpha = exp(in2[run]);
    var s = 0.0;
    for (var b = l.x; b < P.rows; b += 256u) {
        let i = run * P.rows + b;
        let j = twin_second(i);
        let first = in1[i] <= in1[j];
        s += (alpha * in0[i] - select(in1[j], in1[i], first)) * inv;
        out1[i] = alpha * inv;
        out2[i] = select(0.0, -inv, first);
        out2[j] = select(-inv, 0.0, first);
    }
    partial[l.x] = s;
    let total = reduce(l.x);
    if (l.x == 0u) {
        out0[run] = total;
    }
}
