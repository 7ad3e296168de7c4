//! Optimiser steps in place: Adam and Polyak averaging.

use super::split::SPLIT_MIN_ELEMENTS;
use super::{check, wide, CpuTensor, Real};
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
        wide(|| {
            for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                // Both moments decay geometrically where the gradient is zero; flushed to zero
                // before they turn subnormal (a step of lr·m̂/(√v̂ + ε) that small changes no
                // weight anyway), as the GPU kernel does.
                *m = (b1 * *m + (F::ONE - b1) * g).flush_subnormal();
                *v = (b2 * *v + (F::ONE - b2) * g * g).flush_subnormal();
                *p = *p - lr * (*m / c1) / ((*v / c2).sqrt() + eps);
            }
        })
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
        wide(|| {
            for (t, &s) in t.iter_mut().zip(s) {
                *t = (F::ONE - tau) * *t + tau * s;
            }
        })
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

#[cfg(test)]
mod tests {
    use super::super::CpuBackend;
    use crate::backend::{AdamStep, Backend};

    fn subnormals(xs: &[f32]) -> usize {
        xs.iter().filter(|x| x.is_subnormal()).count()
    }

    /// Adam's moments after one real gradient and then `steps` of vanishing ones: without the
    /// flush, m = 0.1·0.9^t turns subnormal after about 800 steps and v after about 85,000, and a
    /// gradient of 1e-20 squares to a subnormal at once.
    #[test]
    fn adam_leaves_no_subnormal_moments_when_gradients_vanish() {
        let be = CpuBackend::<f32>::new();
        let n = 1 << 16; // large enough to take the two-core split too
        let shape = [1, 1, n];
        let mut params = vec![be.upload(&vec![0.5; n], shape)];
        let mut m = vec![be.zeros(shape)];
        let mut v = vec![be.zeros(shape)];
        let first: Vec<f32> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { 1e-20 }).collect();
        let vanishing: Vec<f32> = (0..n).map(|i| if i % 2 == 0 { 0.0 } else { 1e-20 }).collect();
        let step = |t| AdamStep { lr: 3e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8, t };
        be.adam(&mut params, &[be.upload(&first, shape)], &mut m, &mut v, step(1));
        let zeros = be.upload(&vanishing, shape);
        let mut smallest_m = f32::MAX;
        for t in 2..=1500 {
            be.adam(&mut params, std::slice::from_ref(&zeros), &mut m, &mut v, step(t));
            let (md, vd) = (be.download(&m[0]), be.download(&v[0]));
            assert_eq!((subnormals(&md), subnormals(&vd)), (0, 0), "subnormal moments after step {t}");
            smallest_m = md.iter().copied().filter(|x| *x > 0.0).fold(smallest_m, f32::min);
        }
        // m really decayed to the edge of the normal range before it was flushed to zero.
        let md = be.download(&m[0]);
        assert!(smallest_m < 1e-37, "m decayed only to {smallest_m}");
        assert!(md.iter().step_by(2).all(|&x| x == 0.0), "m of vanished gradients is zero");
        assert_eq!(subnormals(&be.download(&params[0])), 0);
    }
}
