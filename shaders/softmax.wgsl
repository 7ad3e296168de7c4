// The discriminator's softmax over the first `k` of `cols` logits; labels in in1; rows = P·B.

fn log_sum_exp(row: u32) -> vec2<f32> {
    var best = 0u;
    for (var j = 1u; j < P.k; j++) {
        if (in0[row * P.cols + j] > in0[row * P.cols + best]) {
            best = j;
        }
    }
    let m = in0[row * P.cols + best];
    var s = 0.0;
    for (var j = 0u; j < P.k; j++) {
        s += exp(in0[row * P.cols + j] - m);
    }
    return vec2<f32>(m + log(s), f32(best));
}

// out0 = log q(z|s) + f0, out1 = 1 where argmax = z.
@compute @workgroup_size(256)
fn pick(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows) {
        return;
    }
    let z = u32(in1[i]);
    let lse = log_sum_exp(i);
    out0[i] = in0[i * P.cols + z] - lse.x + P.f0;
    out1[i] = select(0.0, 1.0, u32(lse.y) == z);
}

// dL/dlogits of the mean cross-entropy into out0 (zero beyond k), per-row losses into out1;
// rows = B per run, p runs.
@compute @workgroup_size(256)
fn cross_entropy(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.p * P.rows) {
        return;
    }
    let inv = 1.0 / f32(P.rows);
    let z = u32(in1[i]);
    let lse = log_sum_exp(i).x;
    for (var j = 0u; j < P.cols; j++) {
        var d = 0.0;
        if (j < P.k) {
            d = (exp(in0[i * P.cols + j] - lse) - select(0.0, 1.0, j == z)) * inv;
        }
        out0[i * P.cols + j] = d;
    }
    out1[i] = (lse - in0[i * P.cols + z]) * inv;
}
