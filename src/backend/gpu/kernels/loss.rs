//! The SAC losses (`tensor.wgsl`): the soft Bellman target, the twin critics' squared error,
//! the actor's loss, per-run means and the temperature's gradient.

use super::super::shaders::Params;
use super::super::{GpuBackend, GpuTensor};

pub(crate) fn mean(be: &GpuBackend, t: &GpuTensor) -> GpuTensor {
    let [p, r, c] = t.shape;
    let out = be.tensor([p, 1, 1]);
    let params = Params { rows: r as u32, cols: c as u32, ..Params::default() };
    be.run("tensor", "mean", params, &[t], &[&out], [1, 1, p as u32]);
    out
}

pub(crate) fn soft_target(
    be: &GpuBackend,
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
    let out = be.tensor(reward.shape);
    let params = Params { p: p as u32, rows: rows as u32, f0: gamma, ..Params::default() };
    // log α rides in the second output slot, which the kernel only reads.
    let ins = [reward, done, q_next, logp_next];
    be.elementwise("tensor", "soft_target", p * rows, params, &ins, &[&out, log_alpha]);
    out
}

pub(crate) fn mse_twin(be: &GpuBackend, q: &GpuTensor, target: &GpuTensor) -> (GpuTensor, GpuTensor) {
    let [pp, rows, _] = q.shape;
    let p = pp / 2;
    GpuBackend::check(target.shape == [p, rows, 1], "mse_twin target");
    let (loss, dq) = (be.tensor([p, 1, 1]), be.tensor(q.shape));
    let params = Params { p: p as u32, rows: rows as u32, ..Params::default() };
    be.run("tensor", "mse_twin", params, &[q, target], &[&loss, &dq], [1, 1, p as u32]);
    (loss, dq)
}

pub(crate) fn actor_loss(
    be: &GpuBackend,
    logp: &GpuTensor,
    q: &GpuTensor,
    log_alpha: &GpuTensor,
) -> (GpuTensor, GpuTensor, GpuTensor) {
    let [p, rows, _] = logp.shape;
    GpuBackend::check(q.shape == [2 * p, rows, 1] && log_alpha.shape == [p, 1, 1], "actor_loss operands");
    let (loss, d_logp, d_q) = (be.tensor([p, 1, 1]), be.tensor(logp.shape), be.tensor(q.shape));
    let params = Params { p: p as u32, rows: rows as u32, ..Params::default() };
    be.run("tensor", "actor_loss", params, &[logp, q, log_alpha], &[&loss, &d_logp, &d_q], [1, 1, p as u32]);
    (loss, d_logp, d_q)
}

pub(crate) fn alpha_grad(be: &GpuBackend, logp: &GpuTensor, target_entropy: f32) -> GpuTensor {
    let [p, r, c] = logp.shape;
    let out = be.tensor([p, 1, 1]);
    // The mean kernel negates mean + target itbe.
    let params = Params { rows: r as u32, cols: c as u32, a: 1, f0: target_entropy, ..Params::default() };
    be.run("tensor", "mean", params, &[logp], &[&out], [1, 1, p as u32]);
    out
}
