//! The tanh-squashed Gaussian policy head: sampling with its log-probability, the mean action,
//! and the backward of both.

use super::{check, CpuBackend, CpuTensor, Real};
use crate::backend::{PolicyOps, TensorOps, LOG_STD_MAX, LOG_STD_MIN};

impl<F: Real> PolicyOps for CpuBackend<F> {
    fn tanh_gaussian(&self, head: &CpuTensor<F>, eps: &CpuTensor<F>) -> (CpuTensor<F>, CpuTensor<F>) {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        check(eps.shape == [p, rows, a], "tanh_gaussian noise");
        let mut action = CpuTensor::zeros([p, rows, a]);
        let mut logp = CpuTensor::zeros([p, rows, 1]);
        let half_log_2pi = F::of(0.5 * (2.0 * std::f64::consts::PI).ln());
        for i in 0..p * rows {
            let h = &head.data[i * two_a..(i + 1) * two_a];
            let mut lp = F::ZERO;
            for j in 0..a {
                let log_std = clamp_log_std(h[a + j]);
                let e = eps.data[i * a + j];
                let act = (h[j] + log_std.exp() * e).tanh();
                action.data[i * a + j] = act;
                // Gaussian log-density at u = μ + σ·eps, then the tanh change of variables
                // (SAC paper, appendix C; the 1e-6 keeps the log finite as |a| → 1).
                lp += F::of(-0.5) * e * e - log_std - half_log_2pi;
                lp += -(F::ONE - act * act + F::of(1e-6)).ln();
            }
            logp.data[i] = lp;
        }
        (action, logp)
    }

    fn tanh_mean(&self, head: &CpuTensor<F>) -> CpuTensor<F> {
        let a = head.shape[2] / 2;
        let mean = self.slice_cols(head, 0, a);
        mean.map(|m| m.tanh())
    }

    fn tanh_gaussian_backward(
        &self,
        head: &CpuTensor<F>,
        eps: &CpuTensor<F>,
        d_action: &CpuTensor<F>,
        d_logp: &CpuTensor<F>,
    ) -> CpuTensor<F> {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        check(d_action.shape == [p, rows, a] && d_logp.shape == [p, rows, 1], "tanh_gaussian_backward");
        let mut d_head = CpuTensor::zeros(head.shape);
        for i in 0..p * rows {
            let h = &head.data[i * two_a..(i + 1) * two_a];
            let gl = d_logp.data[i];
            for j in 0..a {
                let raw = h[a + j];
                let log_std = clamp_log_std(raw);
                let std = log_std.exp();
                let e = eps.data[i * a + j];
                let act = (h[j] + std * e).tanh();
                let one_minus = F::ONE - act * act;
                // u = μ + σ·eps reaches the loss through a = tanh u and through the
                // correction −log(1 − a² + 1e-6); the Gaussian term depends on σ only.
                let du = d_action.data[i * a + j] * one_minus
                    + gl * F::of(2.0) * act * one_minus / (one_minus + F::of(1e-6));
                d_head.data[i * two_a + j] = du;
                let inside = raw > F::of(LOG_STD_MIN) && raw < F::of(LOG_STD_MAX);
                d_head.data[i * two_a + a + j] = if inside { du * std * e - gl } else { F::ZERO };
            }
        }
        d_head
    }
}

fn clamp_log_std<F: Real>(x: F) -> F {
    let (lo, hi) = (F::of(LOG_STD_MIN), F::of(LOG_STD_MAX));
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}
