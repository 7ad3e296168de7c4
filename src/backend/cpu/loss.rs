//! The losses: the soft Bellman target, the state value's targets, the critics' squared error,
//! the actor's loss, the temperature's gradient, and per-run means.

use super::{check, CpuBackend, CpuTensor, Real};
use crate::backend::LossOps;

impl<F: Real> LossOps for CpuBackend<F> {
    fn soft_target(
        &self,
        reward: &CpuTensor<F>,
        done: &CpuTensor<F>,
        q_next: &CpuTensor<F>,
        logp_next: &CpuTensor<F>,
        log_alpha: &CpuTensor<F>,
        gamma: f32,
    ) -> CpuTensor<F> {
        let [p, rows, _] = reward.shape;
        check(
            done.shape == reward.shape
                && q_next.shape == [2 * p, rows, 1]
                && logp_next.shape == reward.shape
                && log_alpha.shape == [p, 1, 1],
            "soft_target operands",
        );
        let g = F::of(gamma as f64);
        let mut y = CpuTensor::zeros(reward.shape);
        for r in 0..p {
            let alpha = log_alpha.data[r].exp();
            for b in 0..rows {
                let i = r * rows + b;
                let soft_v = twin_min(q_next, i).0 - alpha * logp_next.data[i];
                y.data[i] = reward.data[i] + g * (F::ONE - done.data[i]) * soft_v;
            }
        }
        y
    }

    fn soft_value(&self, q: &CpuTensor<F>, logp: &CpuTensor<F>, log_alpha: &CpuTensor<F>) -> CpuTensor<F> {
        let [p, rows, _] = logp.shape;
        check(q.shape == [2 * p, rows, 1] && log_alpha.shape == [p, 1, 1], "soft_value operands");
        let mut v = CpuTensor::zeros(logp.shape);
        for r in 0..p {
            let alpha = log_alpha.data[r].exp();
            for b in 0..rows {
                let i = r * rows + b;
                v.data[i] = twin_min(q, i).0 - alpha * logp.data[i];
            }
        }
        v
    }

    fn value_target(
        &self,
        reward: &CpuTensor<F>,
        done: &CpuTensor<F>,
        v_next: &CpuTensor<F>,
        gamma: f32,
    ) -> CpuTensor<F> {
        check(done.shape == reward.shape && v_next.shape == reward.shape, "value_target operands");
        let g = F::of(gamma as f64);
        let mut y = CpuTensor::zeros(reward.shape);
        for (i, y) in y.data.iter_mut().enumerate() {
            *y = reward.data[i] + g * (F::ONE - done.data[i]) * v_next.data[i];
        }
        y
    }

    fn mse(&self, q: &CpuTensor<F>, target: &CpuTensor<F>) -> (CpuTensor<F>, CpuTensor<F>) {
        let [p, rows, _] = target.shape;
        let critics = q.shape[0] / p.max(1);
        check(q.shape == [critics * p, rows, 1] && (1..=2).contains(&critics), "mse operands");
        let inv = F::ONE / F::of(rows as f64);
        let mut loss = CpuTensor::zeros([p, 1, 1]);
        let mut dq = CpuTensor::zeros(q.shape);
        for c in 0..critics {
            for r in 0..p {
                for b in 0..rows {
                    let i = (c * p + r) * rows + b;
                    let diff = q.data[i] - target.data[r * rows + b];
                    loss.data[r] += diff * diff * inv;
                    dq.data[i] = F::of(2.0) * diff * inv;
                }
            }
        }
        (loss, dq)
    }

    fn actor_loss(
        &self,
        logp: &CpuTensor<F>,
        q: &CpuTensor<F>,
        log_alpha: &CpuTensor<F>,
    ) -> (CpuTensor<F>, CpuTensor<F>, CpuTensor<F>) {
        let [p, rows, _] = logp.shape;
        check(q.shape == [2 * p, rows, 1] && log_alpha.shape == [p, 1, 1], "actor_loss operands");
        let inv = F::ONE / F::of(rows as f64);
        let mut loss = CpuTensor::zeros([p, 1, 1]);
        let mut d_logp = CpuTensor::zeros(logp.shape);
        let mut d_q = CpuTensor::zeros(q.shape);
        for r in 0..p {
            let alpha = log_alpha.data[r].exp();
            for b in 0..rows {
                let i = r * rows + b;
                let (min_q, at) = twin_min(q, i);
                loss.data[r] += (alpha * logp.data[i] - min_q) * inv;
                d_logp.data[i] = alpha * inv;
                d_q.data[at] = -inv;
            }
        }
        (loss, d_logp, d_q)
    }

    fn alpha_grad(&self, logp: &CpuTensor<F>, target_entropy: f32) -> CpuTensor<F> {
        let m = self.mean(logp);
        m.map(|x| -(x + F::of(target_entropy as f64)))
    }

    fn mean(&self, t: &CpuTensor<F>) -> CpuTensor<F> {
        let [p, r, c] = t.shape;
        let n = F::of((r * c) as f64);
        let data = (0..p).map(|i| t.run(i).iter().fold(F::ZERO, |a, &x| a + x) / n).collect();
        CpuTensor { data, shape: [p, 1, 1] }
    }
}

/// The smaller of the two critics' values for row `i` of `q: [2P, B, 1]` (the first on ties), and
/// where it is.
fn twin_min<F: Real>(q: &CpuTensor<F>, i: usize) -> (F, usize) {
    let second = q.data.len() / 2 + i;
    if q.data[i] <= q.data[second] {
        (q.data[i], i)
    } else {
        (q.data[second], second)
    }
}
