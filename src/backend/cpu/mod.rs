//! The CPU backend: the reference implementation of every operation, and the fallback device.
//!
//! Matrix products run on a register tile written here (`sgemm/`) in AVX-512 or AVX2, whichever
//! is the widest the machine has, else on `matrixmultiply`'s packed GEMM kernels, split over two
//! cores by a spinning helper thread. The elementwise loops of the update (bias and ReLU, masks,
//! Adam, Polyak) run in the same vectors' lanes, through `wide`. The element type is generic
//! so that gradient checks can run the same code in `f64`. One file per family of operations, as
//! the trait groups them.

mod clock;
mod layout;
mod linear;
mod loss;
mod optim;
mod pair;
mod policy;
mod random;
mod real;
#[cfg(target_arch = "x86_64")]
mod sgemm;
mod split;
mod tensor;

use std::marker::PhantomData;

pub use clock::{ProductClock, ProductShape, ProductTime, ShapeTime};
pub use real::{ProductKernel, Real};
pub use split::main_share;
pub use tensor::CpuTensor;

use super::{Activation, AdamStep, Backend, LinearGrads, Shape};
use crate::rng::{AxisKey, RngKey, RowDraw};

/// The CPU device, computing in `F`.
#[derive(Debug, Clone, Copy, Default)]
pub struct CpuBackend<F = f32>(PhantomData<F>);

impl<F: Real> CpuBackend<F> {
    /// The CPU backend. Large matrix products use two cores where the machine has them (this
    /// thread and one spinning helper), one elsewhere.
    pub fn new() -> Self {
        keep_freed_memory();
        Self(PhantomData)
    }
}

/// Every operation allocates its outputs; without this, glibc maps and unmaps each large block
/// afresh and the page faults cost more than the arithmetic of the small products.
fn keep_freed_memory() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        #[cfg(target_env = "gnu")]
        // SAFETY: mallopt only changes allocator thresholds; it is called once, before the
        // backend allocates.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        }
    });
}

/// `f()`, compiled for AVX-512F or AVX2 where the machine has it, so that an elementwise loop
/// inlined into it takes sixteen or eight lanes a step rather than the baseline's four. Its
/// operations are the same IEEE ones either way (nothing is fused into a multiply-add unasked), so
/// the numbers are the same to the bit.
#[inline(always)]
fn wide<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    match ProductKernel::chosen() {
        ProductKernel::Avx512Tile => {
            #[target_feature(enable = "avx512f")]
            fn avx512<R>(f: impl FnOnce() -> R) -> R {
                f()
            }
            // SAFETY: the machine has AVX-512F.
            return unsafe { avx512(f) };
        }
        ProductKernel::Avx2Tile => {
            #[target_feature(enable = "avx2")]
            fn avx2<R>(f: impl FnOnce() -> R) -> R {
                f()
            }
            // SAFETY: the machine has AVX2.
            return unsafe { avx2(f) };
        }
        ProductKernel::Matrixmultiply => {}
    }
    f()
}

fn check(cond: bool, what: &str) {
    assert!(cond, "shape mismatch: {what}");
}
impl<F: Real> Backend for CpuBackend<F> {
    type Tensor = CpuTensor<F>;
    type Index = Vec<usize>;

    fn name(&self) -> String {
        format!("cpu ({} GEMM threads, {} products)", gemm_threads(), ProductKernel::chosen().name())
    }

    fn zeros(&self, shape: Shape) -> CpuTensor<F> {
        CpuTensor::zeros(shape)
    }

    fn output_group(&self, shapes: &[Shape]) -> Vec<CpuTensor<F>> {
        // Operations here make new tensors and put them in place of their outputs, so the
        // members hold nothing until then.
        shapes.iter().map(|&shape| CpuTensor { data: Vec::new(), shape }).collect()
    }

    fn upload(&self, data: &[f32], shape: Shape) -> CpuTensor<F> {
        check(data.len() == shape.iter().product::<usize>(), "upload data length");
        CpuTensor { data: data.iter().map(|&x| F::of(x as f64)).collect(), shape }
    }

    fn download(&self, t: &CpuTensor<F>) -> Vec<f32> {
        t.data.iter().map(|x| x.f64() as f32).collect()
    }

    fn duplicate(&self, t: &CpuTensor<F>) -> CpuTensor<F> {
        t.clone()
    }

    fn shape(&self, t: &CpuTensor<F>) -> Shape {
        t.shape
    }

    fn write_rows(&self, dst: &mut CpuTensor<F>, row: usize, data: &[f32]) {
        layout::write_rows(dst, row, data)
    }

    fn gather_rows(&self, src: &CpuTensor<F>, idx: &Vec<usize>) -> CpuTensor<F> {
        layout::gather_rows(src, idx)
    }

    fn slice_cols(&self, t: &CpuTensor<F>, start: usize, len: usize) -> CpuTensor<F> {
        layout::slice_cols(t, start, len)
    }

    fn concat_cols(&self, parts: &[&CpuTensor<F>]) -> CpuTensor<F> {
        layout::concat_cols(parts)
    }

    fn repeat_runs(&self, t: &CpuTensor<F>, times: usize) -> CpuTensor<F> {
        layout::repeat_runs(t, times)
    }

    fn sum_runs(&self, t: &CpuTensor<F>, times: usize) -> CpuTensor<F> {
        layout::sum_runs(t, times)
    }

    fn one_hot(&self, z: &CpuTensor<F>, width: usize) -> CpuTensor<F> {
        layout::one_hot(z, width)
    }

    fn concat_one_hot(&self, stacks: &[&CpuTensor<F>], z: &CpuTensor<F>, width: usize) -> CpuTensor<F> {
        layout::concat_one_hot(stacks, z, width)
    }

    fn runs(&self, t: &CpuTensor<F>, start: usize, count: usize) -> CpuTensor<F> {
        layout::runs(t, start, count)
    }

    fn mean(&self, t: &CpuTensor<F>) -> CpuTensor<F> {
        layout::mean(t)
    }

    fn normal(&self, key: &AxisKey, offset: u64, shape: Shape) -> CpuTensor<F> {
        random::normal(key, offset, shape)
    }

    fn normal_pair(&self, key: &AxisKey, offset: u64, shape: Shape) -> CpuTensor<F> {
        random::normal_pair(key, offset, shape)
    }

    fn random_indices(&self, key: RngKey, offset: u64, upper: usize, count: usize) -> Vec<usize> {
        random::random_indices(key, offset, upper, count)
    }

    fn sample_rows(
        &self,
        blocks: &[&CpuTensor<F>],
        key: &AxisKey,
        offset: u64,
        upper: usize,
        count: usize,
        draw: RowDraw,
    ) -> Vec<CpuTensor<F>> {
        random::sample_rows(blocks, key, offset, upper, count, draw)
    }

    fn linear(&self, x: &CpuTensor<F>, w: &CpuTensor<F>, b: &CpuTensor<F>, act: Activation) -> CpuTensor<F> {
        linear::linear(x, w, b, act)
    }

    fn linear_backward(
        &self,
        x: &CpuTensor<F>,
        w: &CpuTensor<F>,
        y: &CpuTensor<F>,
        dy: &CpuTensor<F>,
        act: Activation,
        want_dx: bool,
        into: Option<LinearGrads<&mut CpuTensor<F>>>,
    ) -> Option<CpuTensor<F>> {
        linear::linear_backward(x, w, y, dy, act, want_dx, into)
    }

    fn tanh_gaussian(&self, head: &CpuTensor<F>, eps: &CpuTensor<F>) -> (CpuTensor<F>, CpuTensor<F>) {
        policy::tanh_gaussian(head, eps)
    }

    fn tanh_mean(&self, head: &CpuTensor<F>) -> CpuTensor<F> {
        policy::tanh_mean(head)
    }

    fn tanh_gaussian_backward(
        &self,
        head: &CpuTensor<F>,
        eps: &CpuTensor<F>,
        d_action: &CpuTensor<F>,
        d_logp: &CpuTensor<F>,
    ) -> CpuTensor<F> {
        policy::tanh_gaussian_backward(head, eps, d_action, d_logp)
    }

    fn soft_target(
        &self,
        reward: &CpuTensor<F>,
        done: &CpuTensor<F>,
        q_next: &CpuTensor<F>,
        logp_next: &CpuTensor<F>,
        log_alpha: &CpuTensor<F>,
        gamma: f32,
    ) -> CpuTensor<F> {
        loss::soft_target(reward, done, q_next, logp_next, log_alpha, gamma)
    }

    fn soft_value(&self, q: &CpuTensor<F>, logp: &CpuTensor<F>, log_alpha: &CpuTensor<F>) -> CpuTensor<F> {
        loss::soft_value(q, logp, log_alpha)
    }

    fn value_target(
        &self,
        reward: &CpuTensor<F>,
        done: &CpuTensor<F>,
        v_next: &CpuTensor<F>,
        gamma: f32,
    ) -> CpuTensor<F> {
        loss::value_target(reward, done, v_next, gamma)
    }

    fn mse(&self, q: &CpuTensor<F>, target: &CpuTensor<F>) -> (CpuTensor<F>, CpuTensor<F>) {
        loss::mse(q, target)
    }

    fn actor_loss(
        &self,
        logp: &CpuTensor<F>,
        q: &CpuTensor<F>,
        log_alpha: &CpuTensor<F>,
    ) -> (CpuTensor<F>, CpuTensor<F>, CpuTensor<F>) {
        loss::actor_loss(logp, q, log_alpha)
    }

    fn alpha_grad(&self, logp: &CpuTensor<F>, target_entropy: f32) -> CpuTensor<F> {
        loss::alpha_grad(logp, target_entropy)
    }

    fn log_softmax_pick(
        &self,
        logits: &CpuTensor<F>,
        z: &CpuTensor<F>,
        skills: &CpuTensor<F>,
        shifted: bool,
    ) -> (CpuTensor<F>, CpuTensor<F>) {
        loss::log_softmax_pick(logits, z, skills, shifted)
    }

    fn softmax_cross_entropy(
        &self,
        logits: &CpuTensor<F>,
        z: &CpuTensor<F>,
        skills: &CpuTensor<F>,
    ) -> (CpuTensor<F>, CpuTensor<F>) {
        loss::softmax_cross_entropy(logits, z, skills)
    }

    fn add_scalar(&self, a: &CpuTensor<F>, s: f32) -> CpuTensor<F> {
        let s = F::of(s as f64);
        a.map(|x| x + s)
    }

    fn adam(
        &self,
        params: &mut [CpuTensor<F>],
        grads: &[CpuTensor<F>],
        m: &mut [CpuTensor<F>],
        v: &mut [CpuTensor<F>],
        s: AdamStep,
    ) {
        optim::adam(params, grads, m, v, s)
    }

    fn polyak(&self, targets: &mut [CpuTensor<F>], sources: &[CpuTensor<F>], tau: f32) {
        optim::polyak(targets, sources, tau)
    }
}

/// The number of threads the CPU backend's matrix products use.
pub fn gemm_threads() -> usize {
    crate::cores().min(2)
}
