//! The CPU backend: the reference implementation of every operation, and the fallback device.
//!
//! Matrix products run on a register tile written here (`sgemm/`) in AVX-512 or AVX2, whichever
//! is the widest the machine has, else on `matrixmultiply`'s packed GEMM kernels, split over two
//! cores by a spinning helper thread. The elementwise loops of the update (bias and ReLU, masks,
//! Adam, Polyak) run in the same vectors' lanes, through `wide`. The element type is generic
//! so that gradient checks can run the same code in `f64`. Each op family's trait is implemented
//! in its own file (`memory`, `tensor`, `random`, `linear`, `policy`, `loss`, `softmax`, `optim`).

mod clock;
mod linear;
mod loss;
mod memory;
mod optim;
mod pair;
mod policy;
mod random;
mod real;
#[cfg(target_arch = "x86_64")]
mod sgemm;
mod softmax;
mod split;
mod tensor;

use std::marker::PhantomData;

pub use clock::{ProductClock, ProductShape, ProductTime, ShapeTime};
pub use real::{ProductKernel, Real, Strided};
pub use split::main_share;
pub use tensor::CpuTensor;

use super::Backend;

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
    fn name(&self) -> String {
        format!("cpu ({} GEMM threads, {} products)", gemm_threads(), ProductKernel::chosen().name())
    }

    fn fork<RA: Send, RB: Send>(&self, a: impl FnOnce() -> RA + Send, b: impl FnOnce() -> RB + Send) -> (RA, RB) {
        split::fork(a, b)
    }
}

/// The number of threads the CPU backend's matrix products use.
pub fn gemm_threads() -> usize {
    crate::cores().min(2)
}
