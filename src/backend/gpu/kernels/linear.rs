//! Matrix products (`linear.wgsl`): a layer's forward with bias and ReLU, and its backward with
//! ReLU's mask folded into the products.

use super::super::shaders::{param_block, ParamLayout};
use super::super::{GpuBackend, GpuTensor};
use crate::backend::GpuProduct;
use crate::backend::LinearOps;
use crate::backend::{Activation, InputGrad, LinearGrads};

const FILE: &str = "linear";

param_block!(
    /// `linear.wgsl`'s `matmul` and `matmul_tiled`: `c = a·b` through strides.
    ProductParams {
        /// The output's rows and columns, and the inner size.
        rows: u32,
        cols: u32,
        inner: u32,
        a_row_stride: u32,
        a_col_stride: u32,
        b_row_stride: u32,
        b_col_stride: u32,
        /// Flags (0 or 1): add the bias, apply ReLU, read a or b as zero where the mask is not
        /// positive, write b's column sums.
        add_bias: u32,
        relu: u32,
        mask_a: u32,
        mask_b: u32,
        col_sums: u32,
        /// > 0: b and the bias have this many runs, repeated over the output's.
        b_runs: u32,
    }
);

/// The parameter blocks of `linear.wgsl`.
pub(crate) const LAYOUTS: &[ParamLayout] = &[ParamLayout::of::<ProductParams>(FILE)];

/// Which operand of a product reads as zero where ReLU's output (the tensor held) was not
/// positive: ReLU's backward folded into the products.
#[derive(Clone, Copy)]
pub(crate) enum Mask<'a> {
    None,
    A(&'a GpuTensor),
    B(&'a GpuTensor),
}

/// How a product reads an operand: each run's matrix as stored, or its transpose (through
/// strides, nothing moved).
#[derive(Clone, Copy)]
pub(crate) enum Read<'a> {
    AsStored(&'a GpuTensor),
    Transposed(&'a GpuTensor),
}

impl<'a> Read<'a> {
    fn tensor(self) -> &'a GpuTensor {
        match self {
            Read::AsStored(t) | Read::Transposed(t) => t,
        }
    }

    /// Rows and columns of each run's matrix as read, and the strides (row, column) that read it.
    fn view(self) -> ([usize; 2], [u32; 2]) {
        let [_, r, c] = self.tensor().shape;
        match self {
            Read::AsStored(_) => ([r, c], [c as u32, 1]),
            Read::Transposed(_) => ([c, r], [1, c as u32]),
        }
    }
}

impl GpuBackend {
    /// `out = act(a·b + bias)`, the bias added when given, with a or b read as zero where `mask`
    /// (laid out as that operand) is not positive; `col_sums`, when given, gets b's column sums
    /// as read (`[P, 1, cols]`). A `b` of fewer runs than `out` (and its bias) repeats over out's
    /// runs.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn matmul(
        &self,
        out: &GpuTensor,
        col_sums: Option<&GpuTensor>,
        a: Read<'_>,
        b: Read<'_>,
        bias: Option<&GpuTensor>,
        act: Activation,
        mask: Mask<'_>,
    ) {
        let [p, rows, cols] = out.shape;
        let ([a_rows, k], [a_row_stride, a_col_stride]) = a.view();
        let ([b_rows, b_cols], [b_row_stride, b_col_stride]) = b.view();
        Self::check(a_rows == rows && b_rows == k && b_cols == cols, "matmul shapes");
        let (a, b) = (a.tensor(), b.tensor());
        let b_runs = b.shape[0];
        Self::check(p.is_multiple_of(b_runs), "matmul runs");
        let params = ProductParams {
            rows: rows as u32,
            cols: cols as u32,
            inner: k as u32,
            a_row_stride,
            a_col_stride,
            b_row_stride,
            b_col_stride,
            add_bias: bias.is_some() as u32,
            relu: (act == Activation::Relu) as u32,
            mask_a: matches!(mask, Mask::A(_)) as u32,
            mask_b: matches!(mask, Mask::B(_)) as u32,
            col_sums: col_sums.is_some() as u32,
            b_runs: if b_runs < p { b_runs as u32 } else { 0 },
        };
        let mut ins = vec![a, b];
        match (bias, mask) {
            (None, Mask::None) => {}
            (Some(bias), Mask::None) => ins.push(bias),
            (bias, Mask::A(y) | Mask::B(y)) => ins.extend([bias.unwrap_or(y), y]),
        }
        // Large outputs take the register-tiled kernel; thin ones (heads, first-layer input
        // gradients) would leave most of its 64×64 tile idle.
        let tiled = match self.product {
            GpuProduct::Auto => rows >= 64 && cols >= 64,
            GpuProduct::Tiled => true,
            GpuProduct::Small => false,
        };
        let (entry, tile) = if tiled { ("matmul_tiled", 64) } else { ("matmul", 16) };
        self.run(
            FILE,
            entry,
            params,
            &ins,
            &[Some(out), col_sums].into_iter().flatten().collect::<Vec<_>>(),
            [(cols as u32).div_ceil(tile), (rows as u32).div_ceil(tile), p as u32],
        );
    }
}

impl LinearOps for GpuBackend {
    fn linear(&self, x: &GpuTensor, w: &GpuTensor, b: &GpuTensor, act: Activation) -> GpuTensor {
        let [p, rows, inp] = x.shape;
        let [pw, _, out] = w.shape;
        GpuBackend::check(p % pw == 0 && w.shape == [pw, inp, out] && b.shape == [pw, 1, out], "linear operands");
        let y = self.tensor([p, rows, out]);
        self.matmul(&y, None, Read::AsStored(x), Read::AsStored(w), Some(b), act, Mask::None);
        y
    }

    #[allow(clippy::too_many_arguments)]
    fn linear_backward(
        &self,
        x: &GpuTensor,
        w: &GpuTensor,
        y: &GpuTensor,
        dy: &GpuTensor,
        act: Activation,
        dx: InputGrad,
        into: Option<LinearGrads<&mut GpuTensor>>,
    ) -> Option<GpuTensor> {
        let [p, rows, inp] = x.shape;
        let out = w.shape[2];
        GpuBackend::check(y.shape == [p, rows, out] && dy.shape == y.shape, "linear_backward operands");
        // dz = dy where ReLU's output was positive, applied as each kernel reads dy.
        let relu = (act == Activation::Relu).then_some(y);
        let dx = (dx == InputGrad::Computed).then(|| {
            // dx = dz · Wᵀ: W read as its transpose.
            let dx = self.tensor([p, rows, inp]);
            let mask = relu.map_or(Mask::None, Mask::A);
            self.matmul(&dx, None, Read::AsStored(dy), Read::Transposed(w), None, Activation::Identity, mask);
            dx
        });
        if let Some(LinearGrads { weight: dw, bias: db }) = into {
            GpuBackend::check(dw.shape == w.shape && db.shape == [p, 1, out], "linear_backward gradients");
            // dW = xᵀ · dz, x read as its transpose, and db = Σ_rows dz in the same dispatch.
            let mask = relu.map_or(Mask::None, Mask::B);
            self.matmul(dw, Some(db), Read::Transposed(x), Read::AsStored(dy), None, Activation::Identity, mask);
        }
        dx
    }
}

// The trait method's arguments and the backend that runs it.
