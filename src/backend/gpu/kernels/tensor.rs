//! Data movement (`tensor.wgsl`): gathers, column slices and joins, run repeats and sums,
//! one-hot codes, a scalar added.

use super::super::shaders::{param_block, ParamLayout};
use super::super::{GpuBackend, GpuTensor};
use crate::backend::TensorOps;

const FILE: &str = "tensor";

param_block!(
    /// `tensor.wgsl`'s `copy_cols`.
    CopyColsParams {
        /// Rows over all runs.
        rows: u32,
        dst_cols: u32,
        /// Columns copied.
        len: u32,
        dst_start: u32,
        src_start: u32,
        src_cols: u32,
    }
);

param_block!(
    /// `tensor.wgsl`'s `concat`.
    ConcatParams {
        rows: u32,
        dst_cols: u32,
        /// The first column of dst written.
        dst_start: u32,
        /// The columns of each part (0: not given).
        width0: u32,
        width1: u32,
        width2: u32,
        width3: u32,
        /// Copies along the run axis.
        copies: u32,
    }
);

param_block!(
    /// `tensor.wgsl`'s `stack_one_hot`.
    StackOneHotParams {
        /// Rows per stack.
        rows: u32,
        /// A stack's columns and then the one-hot's.
        dst_cols: u32,
        stack_cols: u32,
        stacks: u32,
        /// The first element of dst written.
        dst_start: u32,
    }
);

param_block!(
    /// `tensor.wgsl`'s `gather` and `one_hot`.
    RowsParams {
        rows: u32,
        cols: u32,
    }
);

param_block!(
    /// `tensor.wgsl`'s `sum_groups`.
    SumGroupsParams {
        /// Elements of dst, and its columns.
        len: u32,
        cols: u32,
        /// Groups of runs summed, and src's elements per group.
        groups: u32,
        group_len: u32,
        src_start: u32,
        src_cols: u32,
    }
);

param_block!(
    /// `tensor.wgsl`'s `add_scalar`.
    AddScalarParams {
        len: u32,
        value: f32,
    }
);

/// The parameter blocks of `tensor.wgsl`.
pub(crate) const LAYOUTS: &[ParamLayout] = &[
    ParamLayout::of::<CopyColsParams>(FILE),
    ParamLayout::of::<ConcatParams>(FILE),
    ParamLayout::of::<StackOneHotParams>(FILE),
    ParamLayout::of::<RowsParams>(FILE),
    ParamLayout::of::<SumGroupsParams>(FILE),
    ParamLayout::of::<AddScalarParams>(FILE),
];

impl TensorOps for GpuBackend {
    fn gather_rows(&self, src: &GpuTensor, idx: &GpuTensor) -> GpuTensor {
        let (n, cols) = (idx.len(), src.shape[2]);
        let out = self.tensor([1, n, cols]);
        let params = RowsParams { rows: n as u32, cols: cols as u32 };
        self.elementwise(FILE, "gather", n * cols, params, &[src, idx], &[&out]);
        out
    }

    fn slice_cols(&self, t: &GpuTensor, start: usize, len: usize) -> GpuTensor {
        let [p, r, c] = t.shape;
        GpuBackend::check(start + len <= c, "slice_cols range");
        let out = self.tensor([p, r, len]);
        let params = CopyColsParams {
            rows: (p * r) as u32,
            dst_cols: len as u32,
            len: len as u32,
            dst_start: 0,
            src_start: start as u32,
            src_cols: c as u32,
        };
        self.elementwise(FILE, "copy_cols", p * r * len, params, &[t], &[&out]);
        out
    }

    fn concat_cols(&self, parts: &[&GpuTensor]) -> GpuTensor {
        self.concat_cols_repeated(parts, 1)
    }

    fn concat_cols_repeated(&self, parts: &[&GpuTensor], times: usize) -> GpuTensor {
        let [p, r, _] = parts[0].shape;
        GpuBackend::check(parts.iter().all(|t| t.shape[0] == p && t.shape[1] == r), "concat_cols runs and rows");
        let total: usize = parts.iter().map(|t| t.shape[2]).sum();
        let out = self.tensor([p * times, r, total]);
        let mut offset = 0;
        // Four parts per dispatch, one per input binding.
        for group in parts.chunks(4) {
            let width = |i: usize| group.get(i).map_or(0, |t| t.shape[2] as u32);
            let params = ConcatParams {
                rows: (p * r) as u32,
                dst_cols: total as u32,
                dst_start: offset,
                width0: width(0),
                width1: width(1),
                width2: width(2),
                width3: width(3),
                copies: times as u32,
            };
            let n = (0..4).map(width).sum::<u32>();
            self.elementwise(FILE, "concat", p * r * n as usize, params, group, &[&out]);
            offset += n;
        }
        out
    }

    fn concat_one_hot(&self, stacks: &[&GpuTensor], z: &GpuTensor, width: usize) -> GpuTensor {
        let [p, r, c] = stacks[0].shape;
        GpuBackend::check(
            stacks.iter().all(|t| t.shape == [p, r, c]) && z.shape == [p, r, 1],
            "concat_one_hot operands",
        );
        let out = self.tensor([p * stacks.len(), r, c + width]);
        // Three stacks per dispatch at in0–in2, the labels at in3.
        for (i, group) in stacks.chunks(3).enumerate() {
            let params = StackOneHotParams {
                rows: (p * r) as u32,
                dst_cols: (c + width) as u32,
                stack_cols: c as u32,
                stacks: group.len() as u32,
                dst_start: (3 * i * p * r * (c + width)) as u32,
            };
            let ins: Vec<&GpuTensor> = (0..3).map(|s| *group.get(s).unwrap_or(&group[0])).chain([z]).collect();
            self.elementwise(FILE, "stack_one_hot", group.len() * p * r * (c + width), params, &ins, &[&out]);
        }
        out
    }

    fn runs(&self, t: &GpuTensor, start: usize, count: usize) -> GpuTensor {
        let [p, r, c] = t.shape;
        GpuBackend::check(start + count <= p, "runs range");
        let offset = t.offset + (start * r * c * 4) as u64;
        if offset.is_multiple_of(self.storage_align) {
            // A view: the same storage, bound from its own offset.
            return GpuTensor { buf: t.buf.clone(), offset, shape: [count, r, c] };
        }
        let out = self.tensor([count, r, c]);
        self.with_encoder(1, |enc| enc.copy_buffer_to_buffer(&t.buf, offset, &out.buf, out.offset, out.bytes()));
        out
    }

    fn repeat_runs(&self, t: &GpuTensor, times: usize) -> GpuTensor {
        let [p, r, c] = t.shape;
        let out = self.tensor([p * times, r, c]);
        let size = t.bytes();
        self.with_encoder(times, |enc| {
            for i in 0..times as u64 {
                enc.copy_buffer_to_buffer(&t.buf, t.offset, &out.buf, i * size, size);
            }
        });
        out
    }

    fn sum_runs(&self, t: &GpuTensor, times: usize) -> GpuTensor {
        self.sum_runs_cols(t, times, 0, t.shape[2])
    }

    fn sum_runs_cols(&self, t: &GpuTensor, times: usize, start: usize, len: usize) -> GpuTensor {
        let [pt, r, c] = t.shape;
        GpuBackend::check(pt.is_multiple_of(times) && start + len <= c, "sum_runs groups and columns");
        let out = self.tensor([pt / times, r, len]);
        let n = out.len();
        let params = SumGroupsParams {
            len: n as u32,
            cols: len as u32,
            groups: times as u32,
            group_len: (pt / times * r * c) as u32,
            src_start: start as u32,
            src_cols: c as u32,
        };
        self.elementwise(FILE, "sum_groups", n, params, &[t], &[&out]);
        out
    }

    fn one_hot(&self, z: &GpuTensor, width: usize) -> GpuTensor {
        let [p, r, c] = z.shape;
        GpuBackend::check(c == 1, "one_hot labels are one column");
        let out = self.tensor([p, r, width]);
        let params = RowsParams { rows: (p * r) as u32, cols: width as u32 };
        self.elementwise(FILE, "one_hot", p * r * width, params, &[z], &[&out]);
        out
    }

    fn add_scalar(&self, a: &GpuTensor, s: f32) -> GpuTensor {
        let out = self.tensor(a.shape);
        let n = a.len();
        self.elementwise(FILE, "add_scalar", n, AddScalarParams { len: n as u32, value: s }, &[a], &[&out]);
        out
    }
}
