// The tanh-squashed Gaussian policy head: rows = P·B rows, k = action width A; the head has 2A
// columns (means, then log σ clamped to [-20, 2], as in the SAC reference implementation).

const LOG_STD_MIN: f32 = -20.0;
const LOG_STD_MAX: f32 = 2.0;
const HALF_LOG_2PI: f32 = 0.91893853320467274178;

// out0 = tanh(μ + σ·eps) (in1 = eps), out1 = log π per row (with the tanh correction).
@compute @workgroup_size(256)
fn sample(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows) {
        return;
    }
    let a = P.k;
    var lp = 0.0;
    for (var j = 0u; j < a; j++) {
        let log_std = clamp(in0[i * 2u * a + a + j], LOG_STD_MIN, LOG_STD_MAX);
        let e = in1[i * a + j];
        let act = tanh(in0[i * 2u * a + j] + exp(log_std) * e);
        out0[i * a + j] = act;
        lp += -0.5 * e * e - log_std - HALF_LOG_2PI - log(1.0 - act * act + 1e-6);
    }
    out1[i] = lp;
}

// out0 = tanh(μ).
@compute @workgroup_size(256)
fn mean_action(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows * P.k) {
        return;
    }
    let row = i / P.k;
    let j = i % P.k;
    out0[i] = tanh(in0[row * 2u * P.k + j]);
}

// The backward of `sample`: in0 = head, in1 = eps, in2 = dL/da, in3 = dL/dlogπ; out0 = dL/dhead.
@compute @workgroup_size(256)
fn sample_backward(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows) {
        return;
    }
    let a = P.k;
    let gl = in3[i];
    for (var j = 0u; j < a; j++) {
        let raw = in0[i * 2u * a + a + j];
        let log_std = clamp(raw, LOG_STD_MIN, LOG_STD_MAX);
        let sigma = exp(log_std);
        let e = in1[i * a + j];
        let act = tanh(in0[i * 2u * a + j] + sigma * e);
        let one_minus = 1.0 - act * act;
        let du = in2[i * a + j] * one_minus + gl * 2.0 * act * one_minus / (one_minus + 1e-6);
        out0[i * 2u * a + j] = du;
        let inside = raw > LOG_STD_MIN && raw < LOG_STD_MAX;
        out0[i * 2u * a + a + j] = select(0.0, du * sigma * e - gl, inside);
    }
}
