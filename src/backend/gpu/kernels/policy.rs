//! The tanh-Gaussian policy head (`policy.wgsl`): sampling with log-probabilities, mean actions,
//! and their backward.

use super::super::shaders::{param_block, ParamLayout};
use super::super::{GpuBackend, GpuTensor};
use crate::backend::PolicyOps;

const FILE: &str = "policy";

param_block!(
    /// `policy.wgsl`'s kernels: the head's rows (over all runs) and the action width A (the head
    /// has 2A columns).
    HeadParams {
        rows: u32,
        actions: u32,
    }
);

/// The parameter blocks of `policy.wgsl`.
pub(crate) const LAYOUTS: &[ParamLayout] = &[ParamLayout::of::<HeadParams>(FILE)];

impl PolicyOps for GpuBackend {
    fn tanh_gaussian(&self, head: &GpuTensor, eps: &GpuTensor) -> (GpuTensor, GpuTensor) {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        GpuBackend::check(eps.shape == [p, rows, a], "tanh_gaussian noise");
        let (action, logp) = (self.tensor([p, rows, a]), self.tensor([p, rows, 1]));
        let params = HeadParams { rows: (p * rows) as u32, actions: a as u32 };
        self.elementwise(FILE, "sample", p * rows, params, &[head, eps], &[&action, &logp]);
        (action, logp)
    }

    fn tanh_mean(&self, head: &GpuTensor) -> GpuTensor {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        let out = self.tensor([p, rows, a]);
        let params = HeadParams { rows: (p * rows) as u32, actions: a as u32 };
        self.elementwise(FILE, "mean_action", p * rows * a, params, &[head], &[&out]);
        out
    }

    fn tanh_gaussian_backward(
        &self,
        head: &GpuTensor,
        eps: &GpuTensor,
        d_action: &GpuTensor,
        d_logp: &GpuTensor,
    ) -> GpuTensor {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        GpuBackend::check(d_action.shape == [p, rows, a] && d_logp.shape == [p, rows, 1], "tanh_gaussian_backward");
        let out = self.tensor(head.shape);
        let params = HeadParams { rows: (p * rows) as u32, actions: a as u32 };
        self.elementwise(FILE, "sample_backward", p * rows, params, &[head, eps, d_action, d_logp], &[&out]);
        out
    }
}
