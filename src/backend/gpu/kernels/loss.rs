//! The SAC losses (`loss.wgsl`): the soft Bellman target, the state value's targets, the
//! critics' squared error, the actor's loss, per-run means and the temperature's gradient.

use super::super::shaders::{param_block, ParamLayout};
use super::super::{GpuBackend, GpuTensor};
use crate::backend::LossOps;

const FILE: &str = "loss";

param_block!(
    /// `loss.wgsl`'s `soft_target`, `value_target`, `mse`, `actor_loss` and `soft_value`.
    LossParams {
        runs: u32,
        /// Rows per run (the batch).
        rows: u32,
        /// γ (the targets only).
        gamma: f32,
        /// Networks whose values `mse` reads per run: 2 (the twin critics) or 1 (V).
        critics: u32,
    }
);

param_block!(
    /// `loss.wgsl`'s `mean`.
    MeanParams {
        /// Rows and columns of each run.
        rows: u32,
        cols: u32,
        /// 1: −(mean + target_entropy), the temperature's gradient.
        alpha_grad: u32,
        target_entropy: f32,
    }
);

/// The parameter blocks of `loss.wgsl`.
pub(crate) const LAYOUTS: &[ParamLayout] = &[ParamLayout::of::<LossParams>(FILE), ParamLayout::of::<MeanParams>(FILE)];

impl LossOps for GpuBackend {
    fn mean(&self, t: &GpuTensor) -> GpuTensor {
        let [p, r, c] = t.shape;
        let out = self.tensor([p, 1, 1]);
        let params = MeanParams { rows: r as u32, cols: c as u32, alpha_grad: 0, target_entropy: 0.0 };
        self.run(FILE, "mean", params, &[t], &[&out], [1, 1, p as u32]);
        out
    }

    fn soft_target(
        &self,
        reward: &GpuTensor,
        done: &GpuTensor,
        q_next: &GpuTensor,
        logp_next: &GpuTensor,
        log_alpha: &GpuTensor,
        gamma: f32,
    ) -> GpuTensor {
        let [p, rows, _] = reward.shape;
        GpuBackend::check(
            q_next.shape == [2 * p, rows, 1] && done.shape == reward.shape && log_alpha.shape == [p, 1, 1],
            "soft_target operands",
        );
        let out = self.tensor(reward.shape);
        let params = LossParams { runs: p as u32, rows: rows as u32, gamma, critics: 2 };
        // log α rides in the second output slot, which the kernel only reads.
        let ins = [reward, done, q_next, logp_next];
        self.elementwise(FILE, "soft_target", p * rows, params, &ins, &[&out, log_alpha]);
        out
    }

    fn value_target(&self, reward: &GpuTensor, done: &GpuTensor, v_next: &GpuTensor, gamma: f32) -> GpuTensor {
        let [p, rows, _] = reward.shape;
        GpuBackend::check(done.shape == reward.shape && v_next.shape == reward.shape, "value_target operands");
        let out = self.tensor(reward.shape);
        let params = LossParams { runs: p as u32, rows: rows as u32, gamma, critics: 1 };
        self.elementwise(FILE, "value_target", p * rows, params, &[reward, done, v_next], &[&out]);
        out
    }

    fn soft_value(&self, q: &GpuTensor, logp: &GpuTensor, log_alpha: &GpuTensor) -> GpuTensor {
        let [p, rows, _] = logp.shape;
        GpuBackend::check(q.shape == [2 * p, rows, 1] && log_alpha.shape == [p, 1, 1], "soft_value operands");
        let out = self.tensor(logp.shape);
        let params = LossParams { runs: p as u32, rows: rows as u32, gamma: 0.0, critics: 2 };
        self.elementwise(FILE, "soft_value", p * rows, params, &[logp, q, log_alpha], &[&out]);
        out
    }

    fn mse(&self, q: &GpuTensor, target: &GpuTensor) -> (GpuTensor, GpuTensor) {
        let [p, rows, _] = target.shape;
        let critics = q.shape[0] / p.max(1);
        GpuBackend::check(q.shape == [critics * p, rows, 1] && (1..=2).contains(&critics), "mse operands");
        let (loss, dq) = (self.tensor([p, 1, 1]), self.tensor(q.shape));
        let params = LossParams { runs: p as u32, rows: rows as u32, gamma: 0.0, critics: critics as u32 };
        self.run(FILE, "mse", params, &[q, target], &[&loss, &dq], [1, 1, p as u32]);
        (loss, dq)
    }

    fn actor_loss(&self, logp: &GpuTensor, q: &GpuTensor, log_alpha: &GpuTensor) -> (GpuTensor, GpuTensor, GpuTensor) {
        let [p, rows, _] = logp.shape;
        GpuBackend::check(q.shape == [2 * p, rows, 1] && log_alpha.shape == [p, 1, 1], "actor_loss operands");
        let (loss, d_logp, d_q) = (self.tensor([p, 1, 1]), self.tensor(logp.shape), self.tensor(q.shape));
        let params = LossParams { runs: p as u32, rows: rows as u32, gamma: 0.0, critics: 2 };
        self.run(FILE, "actor_loss", params, &[logp, q, log_alpha], &[&loss, &d_logp, &d_q], [1, 1, p as u32]);
        (loss, d_logp, d_q)
    }

    fn alpha_grad(&self, logp: &GpuTensor, target_entropy: f32) -> GpuTensor {
        let [p, r, c] = logp.shape;
        let out = self.tensor([p, 1, 1]);
        // The mean kernel negates mean + target itself.
        let params = MeanParams { rows: r as u32, cols: c as u32, alpha_grad: 1, target_entropy };
        self.run(FILE, "mean", params, &[logp], &[&out], [1, 1, p as u32]);
        out
    }
}
