//! Optimiser steps in place: Adam and Polyak averaging.

use super::split::SPLIT_MIN_ELEMENTS;
use super::{check, CpuTensor, Real};
use crate::backend::AdamStep;

pub(super) fn adam<F: Real>(
    params: &mut [CpuTensor<F>],
    grads: &[CpuTensor<F>],
    m: &mut [CpuTensor<F>],
    v: &mut [CpuTensor<F>],
    s: AdamStep,
) {
    check(grads.len() == params.len() && m.len() == params.len() && v.len() == params.len(), "adam groups");
    for (((p, g), m), v) in params.iter_mut().zip(grads).zip(m).zip(v) {
        adam_one(p, g, m, v, s);
    }
}

pub(super) fn polyak<F: Real>(targets: &mut [CpuTensor<F>], sources: &[CpuTensor<F>], tau: f32) {
    check(targets.len() == sources.len(), "polyak groups");
    for (t, s) in targets.iter_mut().zip(sources) {
        polyak_one(t, s, tau);
    }
}

/// One Adam step on one tensor.
fn adam_one<F: Real>(
    param: &mut CpuTensor<F>,
    grad: &CpuTensor<F>,
    m: &mut CpuTensor<F>,
    v: &mut CpuTensor<F>,
    s: AdamStep,
) {
    check(grad.shape == param.shape && m.shape == param.shape && v.shape == param.shape, "adam operands");
    let (c1, c2) = s.bias_corrections();
    let (c1, c2) = (F::of(c1), F::of(c2));
    let (b1, b2, lr, eps) = (F::of(s.beta1 as f64), F::of(s.beta2 as f64), F::of(s.lr as f64), F::of(s.eps as f64));
    let step = |p: &mut [F], g: &[F], m: &mut [F], v: &mut [F]| {
        for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
            *m = b1 * *m + (F::ONE - b1) * g;
            *v = b2 * *v + (F::ONE - b2) * g * g;
            *p = *p - lr * (*m / c1) / ((*v / c2).sqrt() + eps);
        }
    };
    let n = param.data.len();
    if n < SPLIT_MIN_ELEMENTS {
        return step(&mut param.data, &grad.data, &mut m.data, &mut v.data);
    }
    // Large tensors: each half on its own core (elementwise, so the split changes nothing).
    let h = n / 2;
    let (p0, p1) = param.data.split_at_mut(h);
    let (m0, m1) = m.data.split_at_mut(h);
    let (v0, v1) = v.data.split_at_mut(h);
    let second = std::sync::Mutex::new((p1, m1, v1));
    super::pair::join(
        || step(p0, &grad.data[..h], m0, v0),
        || {
            let mut guard = second.lock().expect("one user");
            let (p1, m1, v1) = &mut *guard;
            step(p1, &grad.data[h..], m1, v1)
        },
    );
}

/// Polyak averaging of one tensor.
fn polyak_one<F: Real>(target: &mut CpuTensor<F>, source: &CpuTensor<F>, tau: f32) {
    check(target.shape == source.shape, "polyak operands");
    let tau = F::of(tau as f64);
    let step = |t: &mut [F], s: &[F]| {
        for (t, &s) in t.iter_mut().zip(s) {
            *t = (F::ONE - tau) * *t + tau * s;
        }
    };
    let n = target.data.len();
    if n < SPLIT_MIN_ELEMENTS {
        return step(&mut target.data, &source.data);
    }
    let h = n / 2;
    let (t0, t1) = target.data.split_at_mut(h);
    let t1 = std::sync::Mutex::new(t1);
    super::pair::join(|| step(t0, &source.data[..h]), || step(&mut t1.lock().expect("one user"), &source.data[h..]));
}
