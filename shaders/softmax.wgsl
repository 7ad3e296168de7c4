// The discriminator's softmax: rows = B per run, p runs, cols logits per row, labels in in1; in2
// holds each run's softmax width w (over the first w logits) and ln n, two numbers per run.

// Run `run`'s softmax width, clamped to the logits.
fn width(run: u32) -> u32 {
    return clamp(u32(in2[2u * run]), 1u, P.cols);
}

fn log_sum_exp(row: u32, w: u32) -> vec2<f32> {
    var best = 0u;
    for (var j = 1u; j < w; j++) {
        if (in0[row * P.cols + j] > in0[row * P.cols + best]) {
            best = j;
        }
    }
    let m = in0[row * P.cols + best];
    var s = 0.0;
    for (var j = 0u; j < w; j++) {
        s += exp(in0[row * P.cols + j] - m);
    }
    return vec2<f32>(m + log(s), f32(best));
}

// out0 = log q(z|s), plus ln n where a = 1; out1 = 1 where argmax = z.
@compute @workgroup_size(256)
fn pick(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.p * P.rows) {
        return;
    }
    let run = i / P.rows;
    let z = u32(in1[i]);
    let lse = log_sum_exp(i, width(run));
    out0[i] = in0[i * P.cols + z] - lse.x + select(0.0, in2[2u * run + 1u], P.a == 1u);
    out1[i] = select(0.0, 1.0, u32(lse.y) == z);
}

// The mean cross-entropy of each run's rows, one workgroup per run (z): dL/dlogits into out0
// (zero beyond w) and the loss into out1[run].
@compute @workgroup_size(256)
fn cross_entropy(@builtin(local_invocation_id) l: vec3<u32>, @builtin(workgroup_id) wg: vec3<u32>) {
    let run = wg.z;
    let inv = 1.0 / f32(P.rows);
    let w = width(run);
    var s = 0.0;
    for (var b = l.x; b < P.rows; b += 256u) {
        let i = run * P.rows + b;
        let z = u32(in1[i]);
        let lse = log_sum_exp(i, w).x;
        for (var j = 0u; j < P.cols; j++) {
            var d = 0.0;
            if (j < w) {
                d = (exp(in0[i * P.cols + j] - lse) - select(0.0, 1.0, j == z)) * inv;
            }
            out0[i * P.cols + j] = d;
        }
        s += (lse - in0[i * P.cols + z]) * inv;
    }
    partial[l.x] = s;
    let total = reduce(l.x);
    if (l.x == 0u) {
        out1[run] = total;
    }
}
