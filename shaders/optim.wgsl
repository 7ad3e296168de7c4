// Optimiser steps, in place, over rows elements.

// Adam: out0 = parameter, out1 = m, out2 = v, in0 = gradient; f0 = lr, f1 = β1, f2 = β2,
// f3 = ε; the bias corrections 1 − β1^t and 1 − β2^t as f32 bits in a and b.
@compute @workgroup_size(256)
fn adam(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows) {
        return;
    }
    let grad = in0[i];
    let m = P.f1 * out1[i] + (1.0 - P.f1) * grad;
    let v = P.f2 * out2[i] + (1.0 - P.f2) * grad * grad;
    out1[i] = m;
    out2[i] = v;
    let c1 = bitcast<f32>(P.a);
    let c2 = bitcast<f32>(P.b);
    out0[i] = out0[i] - P.f0 * (m / c1) / (sqrt(v / c2) + P.f3);
}

// Polyak averaging: out0 = (1 − τ) out0 + τ in0; f0 = τ.
@compute @workgroup_size(256)
fn polyak(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows) {
        return;
    }
    out0[i] = (1.0 - P.f0) * out0[i] + P.f0 * in0[i];
}
