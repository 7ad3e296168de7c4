//! Data movement (`tensor.wgsl`): gathers, column slices and joins, run repeats and sums,
//! one-hot codes, a scalar added.

use super::super::shaders::Params;
use super::super::{GpuBackend, GpuTensor};
use crate::backend::Backend;

pub(crate) fn gather_rows(be: &GpuBackend, src: &GpuTensor, idx: &GpuTensor) -> GpuTensor {
    let (n, cols) = (idx.len(), src.shape[2]);
    let out = be.tensor([1, n, cols]);
    let params = Params { rows: n as u32, cols: cols as u32, ..Params::default() };
    be.elementwise("tensor", "gather", n * cols, params, &[src, idx], &[&out]);
    out
}

pub(crate) fn slice_cols(be: &GpuBackend, t: &GpuTensor, start: usize, len: usize) -> GpuTensor {
    let [p, r, c] = t.shape;
    GpuBackend::check(start + len <= c, "slice_cols range");
    let out = be.tensor([p, r, len]);
    let params = Params {
        rows: (p * r) as u32,
        cols: len as u32,
        k: len as u32,
        a: 0,
        b: start as u32,
        c: c as u32,
        ..Params::default()
    };
    be.elementwise("tensor", "copy_cols", p * r * len, params, &[t], &[&out]);
    out
}

pub(crate) fn concat_cols(be: &GpuBackend, parts: &[&GpuTensor]) -> GpuTensor {
    be.concat_cols_repeated(parts, 1)
}

pub(crate) fn concat_cols_repeated(be: &GpuBackend, parts: &[&GpuTensor], times: usize) -> GpuTensor {
    let [p, r, _] = parts[0].shape;
    GpuBackend::check(parts.iter().all(|t| t.shape[0] == p && t.shape[1] == r), "concat_cols runs and rows");
    let total: usize = parts.iter().map(|t| t.shape[2]).sum();
    let out = be.tensor([p * times, r, total]);
    let mut offset = 0;
    // Four parts per dispatch, one per input binding.
    for group in parts.chunks(4) {
        let width = |i: usize| group.get(i).map_or(0, |t| t.shape[2] as u32);
        let params = Params {
            rows: (p * r) as u32,
            cols: total as u32,
            k: offset,
            a: width(0),
            b: width(1),
            c: width(2),
            d: width(3),
            e: times as u32,
            ..Params::default()
        };
        let n = (0..4).map(width).sum::<u32>();
        be.elementwise("tensor", "concat", p * r * n as usize, params, group, &[&out]);
        offset += n;
    }
    out
}

pub(crate) fn concat_one_hot(be: &GpuBackend, stacks: &[&GpuTensor], z: &GpuTensor, width: usize) -> GpuTensor {
    let [p, r, c] = stacks[0].shape;
    GpuBackend::check(stacks.iter().all(|t| t.shape == [p, r, c]) && z.shape == [p, r, 1], "concat_one_hot operands");
    let out = be.tensor([p * stacks.len(), r, c + width]);
    // Three stacks per dispatch at in0–in2, the labels at in3.
    for (i, group) in stacks.chunks(3).enumerate() {
        let params = Params {
            rows: (p * r) as u32,
            cols: (c + width) as u32,
            a: c as u32,
            d: width as u32,
            e: group.len() as u32,
            k: (3 * i * p * r * (c + width)) as u32,
            ..Params::default()
        };
        let ins: Vec<&GpuTensor> = (0..3).map(|s| *group.get(s).unwrap_or(&group[0])).chain([z]).collect();
        be.elementwise("tensor", "stack_one_hot", group.len() * p * r * (c + width), params, &ins, &[&out]);
    }
    out
}

pub(crate) fn runs(be: &GpuBackend, t: &GpuTensor, start: usize, count: usize) -> GpuTensor {
    let [p, r, c] = t.shape;
    GpuBackend::check(start + count <= p, "runs range");
    let offset = t.offset + (start * r * c * 4) as u64;
    if offset.is_multiple_of(be.storage_align) {
        // A view: the same storage, bound from its own offset.
        return GpuTensor { buf: t.buf.clone(), offset, shape: [count, r, c] };
    }
    let out = be.tensor([count, r, c]);
    be.with_encoder(1, |enc| enc.copy_buffer_to_buffer(&t.buf, offset, &out.buf, out.offset, out.bytes()));
    out
}

pub(crate) fn repeat_runs(be: &GpuBackend, t: &GpuTensor, times: usize) -> GpuTensor {
    let [p, r, c] = t.shape;
    let out = be.tensor([p * times, r, c]);
    let size = t.bytes();
    be.with_encoder(times, |enc| {
        for i in 0..times as u64 {
            enc.copy_buffer_to_buffer(&t.buf, t.offset, &out.buf, i * size, size);
        }
    });
    out
}

pub(crate) fn sum_runs(be: &GpuBackend, t: &GpuTensor, times: usize) -> GpuTensor {
    be.sum_runs_cols(t, times, 0, t.shape[2])
}

pub(crate) fn sum_runs_cols(be: &GpuBackend, t: &GpuTensor, times: usize, start: usize, len: usize) -> GpuTensor {
    let [pt, r, c] = t.shape;
    GpuBackend::check(pt.is_multiple_of(times) && start + len <= c, "sum_runs groups and columns");
    let out = be.tensor([pt / times, r, len]);
    let n = out.len();
    let params = Params {
        rows: n as u32,
        cols: len as u32,
        k: times as u32,
        b: start as u32,
        c: c as u32,
        d: (pt / times * r * c) as u32,
        ..Params::default()
    };
    be.elementwise("tensor", "sum_groups", n, params, &[t], &[&out]);
    out
}

pub(crate) fn one_hot(be: &GpuBackend, z: &GpuTensor, width: usize) -> GpuTensor {
    let [p, r, c] = z.shape;
    GpuBackend::check(c == 1, "one_hot labels are one column");
    let out = be.tensor([p, r, width]);
    let params = Params { rows: (p * r) as u32, cols: width as u32, ..Params::default() };
    be.elementwise("tensor", "one_hot", p * r * width, params, &[z], &[&out]);
    out
}

pub(crate) fn add_scalar(be: &GpuBackend, a: &GpuTensor, s: f32) -> GpuTensor {
    let out = be.tensor(a.shape);
    let n = a.len();
    be.elementwise("tensor", "map", n, Params { rows: n as u32, f0: s, ..Params::default() }, &[a], &[&out]);
    out
}
