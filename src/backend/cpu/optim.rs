//! Optimiser steps in place: Adam and Polyak averaging.

use super::split::SPLIT_MIN_ELEMENTS;
use super::{check, wide, CpuBackend, CpuTensor, Real};
use crate::backend::{AdamStep, OptimOps};

impl<F: Real> OptimOps for CpuBackend<F> {
    fn adam(
        &self,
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

    fn polyak(&self, targets: &mut [CpuTensor<F>], sources: &[CpuTensor<F>], tau: f32) {
        check(targets.len() == sources.len(), "polyak groups");
        for (t, s) in targets.iter_mut().zip(sources) {
            polyak_one(t, s, tau);
        }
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
    use crate::backend::prelude::*;
    use crate::backend::AdamStep;

    fn subnormals(xs: &[f32]) -> usize {
        xs.iter().filter(|x| x.is_subnormal()).count()
    }

    /// Adam and Polyak run in AVX-512's sixteen lanes where the machine has it (`wide`): each
    /// number must be what the same operations give one at a time, to the bit, on both cores'
    /// halves and on a tensor too small to split, with moments at the edge of the flush.
    #[test]
    fn adam_and_polyak_give_the_numbers_of_one_number_at_a_time_bit_for_bit() {
        let be = CpuBackend::<f32>::new();
        let key = crate::rng::RngKey::new(11, crate::rng::Stream::Init);
        let s = AdamStep { lr: 3e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8, t: 7 };
        let (c1, c2) = s.bias_corrections();
        let (c1, c2) = (c1 as f32, c2 as f32);
        let flush = |x: f32| if x.abs() < f32::MIN_POSITIVE { 0.0 } else { x };
        let same = |what: &str, got: &[f32], want: &[f32]| {
            let differ: Vec<usize> = (0..want.len()).filter(|&i| got[i].to_bits() != want[i].to_bits()).collect();
            if let Some(&i) = differ.first() {
                panic!("{what}: {} numbers differ, the first at {i}: {} against {}", differ.len(), got[i], want[i]);
            }
        };
        for n in [1000, (1 << 16) + 5] {
            let draw = |at: usize, scale: f32| -> Vec<f32> {
                (0..n).map(|i| scale * (crate::rng::uniform(key, (at * n + i) as u64) - 0.5)).collect()
            };
            let (p, mut g, mut m) = (draw(0, 2.0), draw(1, 1e-2), draw(2, 1e-3));
            let mut v: Vec<f32> = draw(3, 1e-6).iter().map(|x| x.abs()).collect();
            // Gradients of zero and of -0, and moments that decay below the normal range.
            for i in (0..n).step_by(7) {
                g[i] = if i % 2 == 0 { 0.0 } else { -0.0 };
                m[i] = f32::MIN_POSITIVE * 1.05;
                v[i] = f32::MIN_POSITIVE * 1.0005;
            }
            let shape = [1, 1, n];
            let mut params = vec![be.upload(&p, shape)];
            let (mut mt, mut vt) = (vec![be.upload(&m, shape)], vec![be.upload(&v, shape)]);
            be.adam(&mut params, &[be.upload(&g, shape)], &mut mt, &mut vt, s);
            let (mut want_p, mut want_m, mut want_v) = (p.clone(), m.clone(), v.clone());
            for i in 0..n {
                want_m[i] = flush(s.beta1 * m[i] + (1.0 - s.beta1) * g[i]);
                want_v[i] = flush(s.beta2 * v[i] + (1.0 - s.beta2) * g[i] * g[i]);
                want_p[i] = p[i] - s.lr * (want_m[i] / c1) / ((want_v[i] / c2).sqrt() + s.eps);
            }
            same(&format!("Adam's parameters, {n} numbers"), &be.download(&params[0]), &want_p);
            same(&format!("Adam's m, {n} numbers"), &be.download(&mt[0]), &want_m);
            same(&format!("Adam's v, {n} numbers"), &be.download(&vt[0]), &want_v);
            let tau = 0.005f32;
            let mut targets = vec![be.upload(&m, shape)];
            be.polyak(&mut targets, &[be.upload(&p, shape)], tau);
            let want: Vec<f32> = m.iter().zip(&p).map(|(&t, &x)| (1.0 - tau) * t + tau * x).collect();
            same(&format!("Polyak, {n} numbers"), &be.download(&targets[0]), &want);
        }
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
