// The discriminator's softmax: `rows` rows per run, `runs` runs, `cols` logits per row; each
// run's softmax width w (over its first w logits) and ln n are two numbers per run in `skills`.

struct SoftmaxParams {
    runs: u32,
    rows: u32,
    cols: u32,
    // 1: log q(z|s) + ln n, the pseudo-reward (pick only).
    add_log_n: u32,
}

@group(0) @binding(0) var<uniform> shape: SoftmaxParams;
@group(0) @binding(1) var<storage, read> logits: array<f32>;
@group(0) @binding(2) var<storage, read> labels: array<f32>;
@group(0) @binding(3) var<storage, read> skills: array<f32>;
@group(0) @binding(5) var<storage, read_write> log_q: array<f32>;
@group(0) @binding(6) var<storage, read_write> hit: array<f32>;
@group(0) @binding(5) var<storage, read_write> d_logits: array<f32>;
@group(0) @binding(6) var<storage, read_write> loss: array<f32>;

// Run `run`'s softmax width, clamped to the logits.
fn width(run: u32) -> u32 {
    return clamp(u32(skills[2u * run]), 1u, shape.cols);
}

fn log_sum_exp(row: u32, w: u32) -> vec2<f32> {
    let c = shape.cols;
    var best = 0u;
    for (var j = 1u; j < w; j++) {
        if (logits[row * c + j] > logits[row * c + best]) {
            best = j;
        }
    }
    let mx = logits[row * c + best];
    var s = 0.0;
    for (var j = 0u; j < w; j++) {
        s += exp(logits[row * c + j] - mx);
    }
    return vec2<f32>(mx + log(s), f32(best));
}

// log_q = log q(z|s), plus ln n where add_log_n = 1; hit = 1 where argmax = z.
@compute @workgroup_size(256)
fn pick(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= shape.runs * shape.rows) {
        return;
    }
    let run = i / shape.rows;
    let z = u32(labels[i]);
    let lse = log_sum_exp(i, width(run));
    log_q[i] = logits[i * shape.cols + z] - lse.x + select(0.0, skills[2u * run + 1u], shape.add_log_n == 1u);
    hit[i] = select(0.0, 1.0, u32(lse.y) == z);
}

// The mean cross-entropy of each run's rows, one workgroup per run (z): dL/dlogits (zero beyond
// w) and the loss of each run.
@compute @workgroup_size(256)
fn cross_entropy(@builtin(local_invocation_id) l: vec3<u32>, @builtin(workgroup_id) wg: vec3<u32>) {
    let run = wg.z;
    let c = shape.cols;
    let inv = 1.0 / f32(shape.rows);
    let w = width(run);
    var s = 0.0;
    for (var b = l.x; b < shape.rows; b += 256u) {
        let i = run * shape.rows + b;
        let z = u32(labels[i]);
        let lse = log_sum_exp(i, w).x;
        for (var j = 0u; j < c; j++) {
            var d = 0.0;
            if (j < w) {
                d = (exp(logits[i * c + j] - lse) - select(0.0, 1.0, j == z)) * inv;
            }
            d_logits[i * c + j] = d;
        }
        s += (lse - logits[i * c + z]) * inv;
    }
    partial[l.x] = s;
    let total = reduce(l.x);
    if (l.x == 0u) {
        loss[run] = total;
    }
}
