//! Data movement: rows written and gathered, columns sliced and joined, runs repeated, summed
//! and picked, one-hot codes, per-run means.

use super::{check, CpuTensor, Real};

pub(super) fn write_rows<F: Real>(dst: &mut CpuTensor<F>, row: usize, data: &[f32]) {
    let cols = dst.shape[2];
    check(data.len().is_multiple_of(cols) && row * cols + data.len() <= dst.data.len(), "write_rows");
    for (d, &s) in dst.data[row * cols..row * cols + data.len()].iter_mut().zip(data) {
        *d = F::of(s as f64);
    }
}

pub(super) fn gather_rows<F: Real>(src: &CpuTensor<F>, idx: &[usize]) -> CpuTensor<F> {
    let cols = src.shape[2];
    check(idx.iter().all(|&i| i < src.shape[1]), "gather_rows index");
    CpuTensor { data: rows_of(&src.data, cols, cols, idx), shape: [1, idx.len(), cols] }
}

/// Rows `rows` of `data` (each `width` numbers, `stride` apart) one after another, copied as
/// slices (a number at a time, the replay's gather took 1.6 % of a real run's main thread).
pub(super) fn rows_of<F: Copy>(data: &[F], stride: usize, width: usize, rows: &[usize]) -> Vec<F> {
    let mut out = Vec::with_capacity(rows.len() * width);
    for &i in rows {
        out.extend_from_slice(&data[i * stride..][..width]);
    }
    out
}

pub(super) fn slice_cols<F: Real>(t: &CpuTensor<F>, start: usize, len: usize) -> CpuTensor<F> {
    let [p, r, c] = t.shape;
    check(start + len <= c, "slice_cols range");
    let data = t.data.chunks(c).flat_map(|row| row[start..start + len].iter().copied()).collect();
    CpuTensor { data, shape: [p, r, len] }
}

pub(super) fn concat_cols<F: Real>(parts: &[&CpuTensor<F>]) -> CpuTensor<F> {
    let [p, r, _] = parts[0].shape;
    check(parts.iter().all(|t| t.shape[0] == p && t.shape[1] == r), "concat_cols runs and rows");
    let c: usize = parts.iter().map(|t| t.shape[2]).sum();
    let mut data = Vec::with_capacity(p * r * c);
    for row in 0..p * r {
        for t in parts {
            let w = t.shape[2];
            data.extend_from_slice(&t.data[row * w..(row + 1) * w]);
        }
    }
    CpuTensor { data, shape: [p, r, c] }
}

pub(super) fn repeat_runs<F: Real>(t: &CpuTensor<F>, times: usize) -> CpuTensor<F> {
    let [p, r, c] = t.shape;
    CpuTensor { data: t.data.repeat(times), shape: [p * times, r, c] }
}

pub(super) fn sum_runs<F: Real>(t: &CpuTensor<F>, times: usize) -> CpuTensor<F> {
    let [pt, r, c] = t.shape;
    check(pt % times == 0, "sum_runs groups");
    let n = pt / times * r * c;
    let mut out = CpuTensor::zeros([pt / times, r, c]);
    for group in t.data.chunks(n) {
        for (o, &x) in out.data.iter_mut().zip(group) {
            *o += x;
        }
    }
    out
}

pub(super) fn one_hot<F: Real>(z: &CpuTensor<F>, width: usize) -> CpuTensor<F> {
    let [p, r, c] = z.shape;
    check(c == 1, "one_hot labels are one column");
    let mut out = CpuTensor::zeros([p, r, width]);
    for i in 0..p * r {
        let k = z.label(i);
        check(k < width, "one_hot label below width");
        out.data[i * width + k] = F::ONE;
    }
    out
}

pub(super) fn concat_one_hot<F: Real>(stacks: &[&CpuTensor<F>], z: &CpuTensor<F>, width: usize) -> CpuTensor<F> {
    let hot = one_hot(z, width);
    let parts: Vec<CpuTensor<F>> = stacks.iter().map(|t| concat_cols(&[t, &hot])).collect();
    CpuTensor::stacked(&parts)
}

pub(super) fn runs<F: Real>(t: &CpuTensor<F>, start: usize, count: usize) -> CpuTensor<F> {
    let [p, r, c] = t.shape;
    check(start + count <= p, "runs range");
    CpuTensor { data: t.data[start * r * c..(start + count) * r * c].to_vec(), shape: [count, r, c] }
}

pub(super) fn mean<F: Real>(t: &CpuTensor<F>) -> CpuTensor<F> {
    let [p, r, c] = t.shape;
    let n = F::of((r * c) as f64);
    let data = (0..p).map(|i| t.run(i).iter().fold(F::ZERO, |a, &x| a + x) / n).collect();
    CpuTensor { data, shape: [p, 1, 1] }
}
