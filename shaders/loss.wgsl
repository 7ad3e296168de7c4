// The SAC losses and per-run means. Twin critics' values come as q = [2·runs, rows, 1]: the first
// critic's of row i (of runs·rows) at i, the second's at runs·rows + i.

struct LossParams {
    runs: u32,
    // Rows per run (the batch).
    rows: u32,
    // γ, for the targets.
    gamma: f32,
    // How many networks' values the squared error reads per run: 2 (twin critics) or 1 (V).
    critics: u32,
}

@group(0) @binding(0) var<uniform> shape: LossParams;

fn twin_second(i: u32) -> u32 {
    return shape.runs * shape.rows + i;
}

@group(0) @binding(1) var<storage, read> reward: array<f32>;
@group(0) @binding(2) var<storage, read> done: array<f32>;
@group(0) @binding(3) var<storage, read> q_next: array<f32>;
@group(0) @binding(4) var<storage, read> logp_next: array<f32>;
@group(0) @binding(5) var<storage, read_write> target_q: array<f32>;
// Only read: the fifth operand, in an output slot (a dispatch binds four inputs).
@group(0) @binding(6) var<storage, read_write> target_log_alpha: array<f32>;

// Soft Bellman target: r + γ(1 − done)(min(Q'_1, Q'_2) − α log π').
@compute @workgroup_size(256)
fn soft_target(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= shape.runs * shape.rows) {
        return;
    }
    let alpha = exp(target_log_alpha[i / shape.rows]);
    let min_q = min(q_next[i], q_next[twin_second(i)]);
    target_q[i] = reward[i] + shape.gamma * (1.0 - done[i]) * (min_q - alpha * logp_next[i]);
}

@group(0) @binding(3) var<storage, read> v_next: array<f32>;

// The SAC v1 critics' target: r + γ(1 − done) V'(s').
@compute @workgroup_size(256)
fn value_target(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= shape.runs * shape.rows) {
        return;
    }
    target_q[i] = reward[i] + shape.gamma * (1.0 - done[i]) * v_next[i];
}

@group(0) @binding(1) var<storage, read> q: array<f32>;
@group(0) @binding(2) var<storage, read> y: array<f32>;
@group(0) @binding(5) var<storage, read_write> critic_loss: array<f32>;
@group(0) @binding(6) var<storage, read_write> dq: array<f32>;

// The critics' (or the state value's) mean squared error to the target y, summed over the
// networks, per run (one workgroup each), and dL/dq.
@compute @workgroup_size(256)
fn mse(@builtin(local_invocation_id) l: vec3<u32>, @builtin(workgroup_id) wg: vec3<u32>) {
    let run = wg.z;
    let inv = 1.0 / f32(shape.rows);
    var s = 0.0;
    for (var c = 0u; c < shape.critics; c++) {
        for (var b = l.x; b < shape.rows; b += 256u) {
            let i = (c * shape.runs + run) * shape.rows + b;
            let diff = q[i] - y[run * shape.rows + b];
            s += diff * diff * inv;
            dq[i] = 2.0 * diff * inv;
        }
    }
    partial[l.x] = s;
    let total = reduce(l.x);
    if (l.x == 0u) {
        critic_loss[run] = total;
    }
}

@group(0) @binding(1) var<storage, read> logp: array<f32>;
@group(0) @binding(2) var<storage, read> q_pi: array<f32>;
@group(0) @binding(3) var<storage, read> log_alpha: array<f32>;
@group(0) @binding(5) var<storage, read_write> actor_loss_out: array<f32>;
@group(0) @binding(6) var<storage, read_write> d_logp: array<f32>;
@group(0) @binding(7) var<storage, read_write> d_q: array<f32>;

// The actor's loss mean(α log π − min(Q_1, Q_2)) per run, dL/dlogπ, and dL/dQ (to the smaller
// critic, the first on ties).
@compute @workgroup_size(256)
fn actor_loss(@builtin(local_invocation_id) l: vec3<u32>, @builtin(workgroup_id) wg: vec3<u32>) {
    let run = wg.z;
    let inv = 1.0 / f32(shape.rows);
    let alpha = exp(log_alpha[run]);
    var s = 0.0;
    for (var b = l.x; b < shape.rows; b += 256u) {
        let i = run * shape.rows + b;
        let j = twin_second(i);
        let first = q_pi[i] <= q_pi[j];
        s += (alpha * logp[i] - select(q_pi[j], q_pi[i], first)) * inv;
        d_logp[i] = alpha * inv;
        d_q[i] = select(0.0, -inv, first);
        d_q[j] = select(-inv, 0.0, first);
    }
    partial[l.x] = s;
    let total = reduce(l.x);
    if (l.x == 0u) {
        actor_loss_out[run] = total;
    }
}

@group(0) @binding(5) var<storage, read_write> soft_v: array<f32>;

// The SAC v1 state value's target: min(Q_1, Q_2) − α log π at a ~ π(·|s).
@compute @workgroup_size(256)
fn soft_value(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= shape.runs * shape.rows) {
        return;
    }
    let alpha = exp(log_alpha[i / shape.rows]);
    soft_v[i] = min(q_pi[i], q_pi[twin_second(i)]) - alpha * logp[i];
}

struct MeanParams {
    // Rows and columns of each run.
    rows: u32,
    cols: u32,
    // 1: −(mean + target_entropy) instead, the temperature's gradient from log π.
    alpha_grad: u32,
    target_entropy: f32,
}

@group(0) @binding(0) var<uniform> mean_params: MeanParams;
@group(0) @binding(1) var<storage, read> values: array<f32>;
@group(0) @binding(5) var<storage, read_write> run_mean: array<f32>;

// The mean of each run's rows·cols values (one workgroup per run).
@compute @workgroup_size(256)
fn mean(@builtin(local_invocation_id) l: vec3<u32>, @builtin(workgroup_id) wg: vec3<u32>) {
    let s_ = mean_params;
    let n = s_.rows * s_.cols;
    var s = 0.0;
    for (var i = l.x; i < n; i += 256u) {
        s += values[wg.z * n + i];
    }
    partial[l.x] = s;
    let total = reduce(l.x);
    if (l.x == 0u) {
        let m = total / f32(n);
        run_mean[wg.z] = select(m, -(m + s_.target_entropy), s_.alpha_grad == 1u);
    }
}
