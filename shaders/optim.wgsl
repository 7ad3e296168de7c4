// Optimiser steps, in place, over `len` elements.

// The smallest normal f32: below it a number is subnormal.
const MIN_NORMAL: f32 = 1.17549435e-38;

// Zero in place of a subnormal number, else the number.
fn flush_subnormal(x: f32) -> f32 {
    return select(x, 0.0, abs(x) < MIN_NORMAL);
}

struct AdamParams {
    len: u32,
    lr: f32,
    beta1: f32,
    beta2: f32,
    eps: f32,
    // 1 − β1^t and 1 − β2^t.
    bias_correction1: f32,
    bias_correction2: f32,
}

@group(0) @binding(0) var<uniform> adam_params: AdamParams;
@group(0) @binding(1) var<storage, read> grad: array<f32>;
@group(0) @binding(5) var<storage, read_write> param: array<f32>;
@group(0) @binding(6) var<storage, read_write> m: array<f32>;
@group(0) @binding(7) var<storage, read_write> v: array<f32>;

@compute @workgroup_size(256)
fn adam(@builtin(global_invocation_id) g: vec3<u32>) {
    let s = adam_params;
    let i = flat(g);
    if (i >= s.len) {
        return;
    }
    let gi = grad[i];
    // Both moments are flushed to zero before they turn subnormal, as on the CPU.
    let mi = flush_subnormal(s.beta1 * m[i] + (1.0 - s.beta1) * gi);
    let vi = flush_subnormal(s.beta2 * v[i] + (1.0 - s.beta2) * gi * gi);
    m[i] = mi;
    v[i] = vi;
    param[i] = param[i] - s.lr * (mi / s.bias_correction1) / (sqrt(vi / s.bias_correction2) + s.eps);
}

struct PolyakParams {
    len: u32,
    tau: f32,
}

@group(0) @binding(0) var<uniform> polyak_params: PolyakParams;
@group(0) @binding(1) var<storage, read> source: array<f32>;
@group(0) @binding(5) var<storage, read_write> target_: array<f32>;

// target = (1 − τ) target + τ source.
@compute @workgroup_size(256)
fn polyak(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= polyak_params.len) {
        return;
    }
    let tau = polyak_params.tau;
    target_[i] = (1.0 - tau) * target_[i] + tau * source[i];
}
