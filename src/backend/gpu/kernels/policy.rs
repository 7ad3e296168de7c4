//! The tanh-Gaussian policy head (`policy.wgsl`): sampling with log-probabilities, mean actions,
//! and their backward.

use super::super::shaders::Params;
use super::super::{GpuBackend, GpuTensor};

pub(crate) fn tanh_gaussian(be: &GpuBackend, head: &GpuTensor, eps: &GpuTensor) -> (GpuTensor, GpuTensor) {
    let [p, rows, two_a] = head.shape;
    let a = two_a / 2;
    GpuBackend::check(eps.shape == [p, rows, a], "tanh_gaussian noise");
    let (action, logp) = (be.tensor([p, rows, a]), be.tensor([p, rows, 1]));
    let params = Params { rows: (p * rows) as u32, k: a as u32, ..Params::default() };
    be.elementwise("policy", "sample", p * rows, params, &[head, eps], &[&action, &logp]);
    (action, logp)
}

pub(crate) fn tanh_mean(be: &GpuBackend, head: &GpuTensor) -> GpuTensor {
    let [p, rows, two_a] = head.shape;
    let a = two_a / 2;
    let out = be.tensor([p, rows, a]);
    let params = Params { rows: (p * rows) as u32, k: a as u32, ..Params::default() };
    be.elementwise("policy", "mean_action", p * rows * a, params, &[head], &[&out]);
    out
}

pub(crate) fn tanh_gaussian_backward(
    be: &GpuBackend,
    head: &GpuTensor,
    eps: &GpuTensor,
    d_action: &GpuTensor,
    d_logp: &GpuTensor,
) -> GpuTensor {
    let [p, rows, two_a] = head.shape;
    let a = two_a / 2;
    GpuBackend::check(d_action.shape == [p, rows, a] && d_logp.shape == [p, rows, 1], "tanh_gaussian_backward");
    let out = be.tensor(head.shape);
    let params = Params { rows: (p * rows) as u32, k: a as u32, ..Params::default() };
    be.elementwise("policy", "sample_backward", p * rows, params, &[head, eps, d_action, d_logp], &[&out]);
    out
}
