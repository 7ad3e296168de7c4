//! The discriminator's softmax (`softmax.wgsl`): log q(z|s) picks and the cross-entropy with its
//! gradient.

use super::super::shaders::{param_block, ParamLayout};
use super::super::{GpuBackend, GpuTensor};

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

pub(crate) fn log_softmax_pick(
    be: &GpuBackend,
    logits: &GpuTensor,
    z: &GpuTensor,
    skills: &GpuTensor,
    shifted: bool,
) -> (GpuTensor, GpuTensor) {
    let [p, rows, k] = logits.shape;
    GpuBackend::check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "log_softmax_pick operands");
    let (logq, hit) = (be.tensor([p, rows, 1]), be.tensor([p, rows, 1]));
    let params = SoftmaxParams { runs: p as u32, rows: rows as u32, cols: k as u32, add_log_n: shifted as u32 };
    be.elementwise(FILE, "pick", p * rows, params, &[logits, z, skills], &[&logq, &hit]);
    (logq, hit)
}

pub(crate) fn softmax_cross_entropy(
    be: &GpuBackend,
    logits: &GpuTensor,
    z: &GpuTensor,
    skills: &GpuTensor,
) -> (GpuTensor, GpuTensor) {
    let [p, rows, k] = logits.shape;
    GpuBackend::check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "softmax_cross_entropy operands");
    let (d, loss) = (be.tensor(logits.shape), be.tensor([p, 1, 1]));
    let params = SoftmaxParams { runs: p as u32, rows: rows as u32, cols: k as u32, add_log_n: 0 };
    // One workgroup per run, summing its rows' losses as it writes their gradients.
    be.run(FILE, "cross_entropy", params, &[logits, z, skills], &[&d, &loss], [1, 1, p as u32]);
    (loss, d)
}
