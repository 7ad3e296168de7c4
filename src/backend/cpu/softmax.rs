//! The discriminator's softmax: log q(z|s) picks and the cross-entropy with its gradient.

use super::{check, CpuBackend, CpuTensor, Real};
use crate::backend::{Pick, SoftmaxOps};

impl<F: Real> SoftmaxOps for CpuBackend<F> {
    fn log_softmax_pick(
        &self,
        logits: &CpuTensor<F>,
        z: &CpuTensor<F>,
        skills: &CpuTensor<F>,
        pick: Pick,
    ) -> (CpuTensor<F>, CpuTensor<F>) {
        let [p, rows, _] = logits.shape;
        check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "log_softmax_pick operands");
        let mut logq = CpuTensor::zeros([p, rows, 1]);
        let mut hit = CpuTensor::zeros([p, rows, 1]);
        for i in 0..p * rows {
            let r = Row::of(logits, z, skills, i, rows, "log_softmax_pick");
            logq.data[i] = r.logits[r.label] - r.lse + if pick == Pick::PseudoReward { r.ln_n } else { F::ZERO };
            hit.data[i] = if r.argmax == r.label { F::ONE } else { F::ZERO };
        }
        (logq, hit)
    }

    fn softmax_cross_entropy(
        &self,
        logits: &CpuTensor<F>,
        z: &CpuTensor<F>,
        skills: &CpuTensor<F>,
    ) -> (CpuTensor<F>, CpuTensor<F>) {
        let [p, rows, k] = logits.shape;
        check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "softmax_cross_entropy operands");
        let inv = F::ONE / F::of(rows as f64);
        let mut loss = CpuTensor::zeros([p, 1, 1]);
        let mut d = CpuTensor::zeros(logits.shape);
        for i in 0..p * rows {
            let Row { logits: row, lse, label, .. } = Row::of(logits, z, skills, i, rows, "softmax_cross_entropy");
            loss.data[i / rows] += (lse - row[label]) * inv;
            for (j, (&x, g)) in row.iter().zip(&mut d.data[i * k..i * k + row.len()]).enumerate() {
                let target = if j == label { F::ONE } else { F::ZERO };
                *g = ((x - lse).exp() - target) * inv;
            }
        }
        (loss, d)
    }
}

/// Row i of a `[P, rows, K]` tensor of logits as both softmax operations read it: its run's
/// active skills' logits, their log-sum-exp and argmax, the row's label (checked to be active)
/// and the run's ln n.
struct Row<'a, F> {
    logits: &'a [F],
    lse: F,
    argmax: usize,
    label: usize,
    ln_n: F,
}

impl<'a, F: Real> Row<'a, F> {
    fn of(logits: &'a CpuTensor<F>, z: &CpuTensor<F>, skills: &CpuTensor<F>, i: usize, rows: usize, op: &str) -> Self {
        let k = logits.shape[2];
        let (active, ln_n) = skills.softmax_of(i / rows, k);
        let row = &logits.data[i * k..i * k + active];
        let (lse, argmax) = log_sum_exp(row);
        let label = z.label(i);
        // As `check` words it, formatted only on failure.
        assert!(label < active, "shape mismatch: {op} label is an active skill");
        Row { logits: row, lse, argmax, label, ln_n }
    }
}

/// `log Σ exp(row)` computed stably, and the index of the largest entry (first on ties).
fn log_sum_exp<F: Real>(row: &[F]) -> (F, usize) {
    let mut argmax = 0;
    for (j, &x) in row.iter().enumerate() {
        if x > row[argmax] {
            argmax = j;
        }
    }
    let max = row[argmax];
    let sum = row.iter().fold(F::ZERO, |s, &x| s + (x - max).exp());
    (max + sum.ln(), argmax)
}
