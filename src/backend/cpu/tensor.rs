//! The CPU backend's tensor: numbers in host memory with their shape.

use super::{check, Real};
use crate::backend::Shape;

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
