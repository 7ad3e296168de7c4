//! The discriminator's softmax (`softmax.wgsl`): log q(z|s) picks and the cross-entropy with its
//! gradient.

use super::super::shaders::{param_block, ParamLayout};
use super::super::{GpuBackend, GpuTensor};
use crate::backend::{Pick, SoftmaxOps};

const FILE: &str = "softmax";

param_block!(
    /// `softmax.wgsl`'s kernels.
    SoftmaxParams {
        runs: u32,
        /// Rows per run.
        rows: u32,
        /// Logits per row.
        cols: u32,
        /// 1: log q(z|s) + ln n (`pick` only).
        add_log_n: u32,
    }
);

/// The parameter blocks of `softmax.wgsl`.
pub(crate) const LAYOUTS: &[ParamLayout] = &[ParamLayout::of::<SoftmaxParams>(FILE)];

impl SoftmaxOps for GpuBackend {
    fn log_softmax_pick(
        &self,
        logits: &GpuTensor,
        z: &GpuTensor,
        skills: &GpuTensor,
        pick: Pick,
    ) -> (GpuTensor, GpuTensor) {
        let [p, rows, k] = logits.shape;
        GpuBackend::check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "log_softmax_pick operands");
        let (logq, hit) = (self.tensor([p, rows, 1]), self.tensor([p, rows, 1]));
        let params = SoftmaxParams {
            runs: p as u32,
            rows: rows as u32,
            cols: k as u32,
            add_log_n: (pick == Pick::PseudoReward) as u32,
        };
        self.elementwise(FILE, "pick", p * rows, params, &[logits, z, skills], &[&logq, &hit]);
        (logq, hit)
    }

    fn softmax_cross_entropy(&self, logits: &GpuTensor, z: &GpuTensor, skills: &GpuTensor) -> (GpuTensor, GpuTensor) {
        let [p, rows, k] = logits.shape;
        GpuBackend::check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "softmax_cross_entropy operands");
        let (d, loss) = (self.tensor(logits.shape), self.tensor([p, 1, 1]));
        let params = SoftmaxParams { runs: p as u32, rows: rows as u32, cols: k as u32, add_log_n: 0 };
        // One workgroup per run, summing its rows' losses as it writes their gradients.
        self.run(FILE, "cross_entropy", params, &[logits, z, skills], &[&d, &loss], [1, 1, p as u32]);
        (loss, d)
    }
}
