//! The CPU backend's tensor, numbers in host memory with their shape, and its rearrangements:
//! rows gathered, columns sliced and joined, runs repeated, summed and picked, one-hot codes.

use super::{check, CpuBackend, Real};
use crate::backend::{Shape, TensorOps};

/// A tensor in host memory: `data` is row-major `[runs, rows, cols]`.
#[derive(Debug, Clone, PartialEq)]
pub struct CpuTensor<F> {
    /// The numbers.
    pub data: Vec<F>,
    /// `[runs, rows, cols]`.
    pub shape: Shape,
}

impl<F: Real> CpuTensor<F> {
    pub(super) fn zeros(shape: Shape) -> Self {
        Self { data: vec![F::ZERO; shape.iter().product()], shape }
    }
    pub(super) fn map(&self, f: impl Fn(F) -> F) -> Self {
        Self { data: self.data.iter().map(|&x| f(x)).collect(), shape: self.shape }
    }
    pub(super) fn run(&self, p: usize) -> &[F] {
        let n = self.shape[1] * self.shape[2];
        &self.data[p * n..(p + 1) * n]
    }
    pub(super) fn label(&self, i: usize) -> usize {
        self.data[i].f64() as usize
    }
    /// Run p's softmax width (at most `k`) and ln n, from a `[P, 1, 2]` skills table.
    pub(super) fn softmax_of(&self, p: usize, k: usize) -> (usize, F) {
        let width = self.label(2 * p);
        check(width >= 1 && width <= k, "softmax width within the logits");
        (width, self.data[2 * p + 1])
    }
    /// `parts` (of one shape) one after another along the run axis.
    pub(super) fn stacked(parts: &[Self]) -> Self {
        let [p, r, c] = parts[0].shape;
        check(parts.iter().all(|t| t.shape == [p, r, c]), "stacked shapes");
        Self { data: parts.iter().flat_map(|t| t.data.iter().copied()).collect(), shape: [p * parts.len(), r, c] }
    }
}

impl<F: Real> TensorOps for CpuBackend<F> {
    fn gather_rows(&self, src: &CpuTensor<F>, idx: &Vec<usize>) -> CpuTensor<F> {
        let cols = src.shape[2];
        check(idx.iter().all(|&i| i < src.shape[1]), "gather_rows index");
        CpuTensor { data: rows_of(&src.data, cols, cols, idx), shape: [1, idx.len(), cols] }
    }

    fn slice_cols(&self, t: &CpuTensor<F>, start: usize, len: usize) -> CpuTensor<F> {
        let [p, r, c] = t.shape;
        check(start + len <= c, "slice_cols range");
        let data = t.data.chunks(c).flat_map(|row| row[start..start + len].iter().copied()).collect();
        CpuTensor { data, shape: [p, r, len] }
    }

    fn concat_cols(&self, parts: &[&CpuTensor<F>]) -> CpuTensor<F> {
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

    fn repeat_runs(&self, t: &CpuTensor<F>, times: usize) -> CpuTensor<F> {
        let [p, r, c] = t.shape;
        CpuTensor { data: t.data.repeat(times), shape: [p * times, r, c] }
    }

    fn sum_runs(&self, t: &CpuTensor<F>, times: usize) -> CpuTensor<F> {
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

    fn one_hot(&self, z: &CpuTensor<F>, width: usize) -> CpuTensor<F> {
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

    fn concat_one_hot(&self, stacks: &[&CpuTensor<F>], z: &CpuTensor<F>, width: usize) -> CpuTensor<F> {
        let hot = self.one_hot(z, width);
        let parts: Vec<CpuTensor<F>> = stacks.iter().map(|t| self.concat_cols(&[t, &hot])).collect();
        CpuTensor::stacked(&parts)
    }

    fn runs(&self, t: &CpuTensor<F>, start: usize, count: usize) -> CpuTensor<F> {
        let [p, r, c] = t.shape;
        check(start + count <= p, "runs range");
        CpuTensor { data: t.data[start * r * c..(start + count) * r * c].to_vec(), shape: [count, r, c] }
    }

    fn add_scalar(&self, a: &CpuTensor<F>, s: f32) -> CpuTensor<F> {
        let s = F::of(s as f64);
        a.map(|x| x + s)
    }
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
