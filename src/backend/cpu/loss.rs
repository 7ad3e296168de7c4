//! The losses: the soft Bellman target, the state value's targets, the critics' squared error,
//! the actor's loss, the temperature's gradient, and the discriminator's softmax.

use super::layout::mean;
use super::{check, CpuTensor, Real};

pub(super) fn soft_target<F: Real>(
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

pub(super) fn soft_value<F: Real>(q: &CpuTensor<F>, logp: &CpuTensor<F>, log_alpha: &CpuTensor<F>) -> CpuTensor<F> {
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

pub(super) fn value_target<F: Real>(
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

pub(super) fn mse<F: Real>(q: &CpuTensor<F>, target: &CpuTensor<F>) -> (CpuTensor<F>, CpuTensor<F>) {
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

pub(super) fn actor_loss<F: Real>(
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

pub(super) fn alpha_grad<F: Real>(logp: &CpuTensor<F>, target_entropy: f32) -> CpuTensor<F> {
    let m = mean(logp);
    m.map(|x| -(x + F::of(target_entropy as f64)))
}

pub(super) fn log_softmax_pick<F: Real>(
    logits: &CpuTensor<F>,
    z: &CpuTensor<F>,
    skills: &CpuTensor<F>,
    shifted: bool,
) -> (CpuTensor<F>, CpuTensor<F>) {
    let [p, rows, k] = logits.shape;
    check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "log_softmax_pick operands");
    let mut logq = CpuTensor::zeros([p, rows, 1]);
    let mut hit = CpuTensor::zeros([p, rows, 1]);
    for i in 0..p * rows {
        let (active, ln_n) = skills.softmax_of(i / rows, k);
        let row = &logits.data[i * k..i * k + active];
        let (lse, argmax) = log_sum_exp(row);
        let label = z.label(i);
        check(label < active, "log_softmax_pick label is an active skill");
        logq.data[i] = row[label] - lse + if shifted { ln_n } else { F::ZERO };
        hit.data[i] = if argmax == label { F::ONE } else { F::ZERO };
    }
    (logq, hit)
}

pub(super) fn softmax_cross_entropy<F: Real>(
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
        let (active, _) = skills.softmax_of(i / rows, k);
        let row = &logits.data[i * k..i * k + active];
        let (lse, _) = log_sum_exp(row);
        let label = z.label(i);
        check(label < active, "softmax_cross_entropy label is an active skill");
        loss.data[i / rows] += (lse - row[label]) * inv;
        for (j, (&x, g)) in row.iter().zip(&mut d.data[i * k..i * k + active]).enumerate() {
            let target = if j == label { F::ONE } else { F::ZERO };
            *g = ((x - lse).exp() - target) * inv;
        }
    }
    (loss, d)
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
