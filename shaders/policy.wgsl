// The tanh-squashed Gaussian policy head: `rows` rows (over all runs) of 2A columns, the means
// then log σ clamped to [-20, 2] (as in the SAC reference implementation), A = `actions`.

const LOG_STD_MIN: f32 = -20.0;
const LOG_STD_MAX: f32 = 2.0;
const HALF_LOG_2PI: f32 = 0.91893853320467274178;

struct HeadParams {
    rows: u32,
    actions: u32,
}

@group(0) @binding(0) var<uniform> shape: HeadParams;
@group(0) @binding(1) var<storage, read> head: array<f32>;
@group(0) @binding(2) var<storage, read> eps: array<f32>;
@group(0) @binding(3) var<storage, read> d_action: array<f32>;
@group(0) @binding(4) var<storage, read> d_logp: array<f32>;
@group(0) @binding(5) var<storage, read_write> action: array<f32>;
@group(0) @binding(6) var<storage, read_write> logp: array<f32>;
@group(0) @binding(5) var<storage, read_write> d_head: array<f32>;

// action = tanh(μ + σ·eps), logp = log π per row (with the tanh correction).
@compute @workgroup_size(256)
fn sample(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= shape.rows) {
        return;
    }
    let a = shape.actions;
    var lp = 0.0;
    for (var j = 0u; j < a; j++) {
        let log_std = clamp(head[i * 2u * a + a + j], LOG_STD_MIN, LOG_STD_MAX);
        let e = eps[i * a + j];
        let act = tanh(head[i * 2u * a + j] + exp(log_std) * e);
        action[i * a + j] = act;
        lp += -0.5 * e * e - log_std - HALF_LOG_2PI - log(1.0 - act * act + 1e-6);
    }
    logp[i] = lp;
}

// action = tanh(μ).
@compute @workgroup_size(256)
fn mean_action(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= shape.rows * shape.actions) {
        return;
    }
    let row = i / shape.actions;
    let j = i % shape.actions;
    action[i] = tanh(head[row * 2u * shape.actions + j]);
}

// The backward of `sample`: dL/dhead from dL/da and dL/dlogπ.
@compute @workgroup_size(256)
fn sample_backward(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= shape.rows) {
        return;
    }
    let a = shape.actions;
    let gl = d_logp[i];
    for (var j = 0u; j < a; j++) {
        let raw = head[i * 2u * a + a + j];
        let log_std = clamp(raw, LOG_STD_MIN, LOG_STD_MAX);
        let sigma = exp(log_std);
        let e = eps[i * a + j];
        let act = tanh(head[i * 2u * a + j] + sigma * e);
        let one_minus = 1.0 - act * act;
        let du = d_action[i * a + j] * one_minus + gl * 2.0 * act * one_minus / (one_minus + 1e-6);
        d_head[i * 2u * a + j] = du;
        let inside = raw > LOG_STD_MIN && raw < LOG_STD_MAX;
        d_head[i * 2u * a + a + j] = select(0.0, du * sigma * e - gl, inside);
    }
}
