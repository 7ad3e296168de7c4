//! The element type and its GEMM: `f32` for training, on the register tile of [`super::sgemm`] in
//! AVX-512 or AVX2 where the machine has either and on `matrixmultiply` elsewhere, and `f64` for
//! gradient checks, on `matrixmultiply`.

use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Numbers the CPU backend computes with: `f32` for training, `f64` for gradient checks.
pub trait Real:
    Copy
    + Send
    + Sync
    + PartialOrd
    + std::fmt::Debug
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
    + std::ops::AddAssign
    + 'static
{
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// Conversion from f64 (rounding for f32).
    fn of(x: f64) -> Self;
    /// Conversion to f64.
    fn f64(self) -> f64;
    /// e^x.
    fn exp(self) -> Self;
    /// ln x.
    fn ln(self) -> Self;
    /// tanh x.
    fn tanh(self) -> Self;
    /// √x.
    fn sqrt(self) -> Self;
    /// The larger of two numbers (vectorises, unlike a branch).
    fn max(self, other: Self) -> Self;
    /// Zero in place of a subnormal number (one below the smallest normal in magnitude), else
    /// the number itself: arithmetic on subnormals costs tens of times more on x86, and Adam's
    /// first moment decays into them wherever a gradient stays at zero.
    fn flush_subnormal(self) -> Self;
    /// `C ← A·B` for A (m×k) and B (k×n) read through their strides and a row-major m×n block
    /// C, every one of whose numbers is written (so C may be uninitialised).
    fn product(a: Strided<'_, Self>, b: Strided<'_, Self>, c: &mut [MaybeUninit<Self>]);
}

/// A matrix read through strides: number (i, j) of its `rows × cols` is
/// `data[i·row_stride + j·col_stride]`.
#[derive(Debug, Clone, Copy)]
pub struct Strided<'a, F> {
    /// The numbers the matrix is read from.
    pub data: &'a [F],
    /// Rows of the matrix as read.
    pub rows: usize,
    /// Columns of the matrix as read.
    pub cols: usize,
    /// Numbers from one row to the next.
    pub row_stride: usize,
    /// Numbers from one column to the next.
    pub col_stride: usize,
}

impl<'a, F> Strided<'a, F> {
    /// `data` as the row-major `rows × cols` matrix it holds.
    pub fn row_major(data: &'a [F], rows: usize, cols: usize) -> Self {
        Self { data, rows, cols, row_stride: cols, col_stride: 1 }
    }

    /// The transpose of the row-major `cols × rows` matrix `data` holds, read as `rows × cols`
    /// without moving a number.
    pub fn transpose_of(data: &'a [F], rows: usize, cols: usize) -> Self {
        Self { data, rows, cols, row_stride: 1, col_stride: rows }
    }

    /// Rows `first..first + count` of the matrix.
    pub fn rows_of(self, first: usize, count: usize) -> Self {
        assert!(first + count <= self.rows, "rows within the matrix");
        Self { data: &self.data[(first * self.row_stride).min(self.data.len())..], rows: count, ..self }
    }

    /// Whether each row's numbers lie next to one another.
    pub fn rows_contiguous(&self) -> bool {
        self.col_stride == 1
    }
}

macro_rules! real {
    ($t:ty, $gemm:path) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            fn of(x: f64) -> Self {
                x as $t
            }
            fn f64(self) -> f64 {
                self as f64
            }
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            fn ln(self) -> Self {
                <$t>::ln(self)
            }
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            fn flush_subnormal(self) -> Self {
                if self.abs() < <$t>::MIN_POSITIVE {
                    0.0
                } else {
                    self
                }
            }
            fn product(a: Strided<'_, Self>, b: Strided<'_, Self>, c: &mut [MaybeUninit<Self>]) {
                assert_eq!(a.cols, b.rows, "A's columns meet B's rows");
                super::clock::timed(super::clock::ProductShape::of(&a, &b), || $gemm(a, b, c))
            }
        }
    };
}

/// matrixmultiply's product with β = 0, which writes C without reading it ("C does not need to
/// be initialized").
macro_rules! matrixmultiply_product {
    ($name:ident, $t:ty, $gemm:path) => {
        fn $name(a: Strided<'_, $t>, b: Strided<'_, $t>, c: &mut [MaybeUninit<$t>]) {
            let (m, k, n) = (a.rows, a.cols, b.cols);
            assert!(c.len() >= m * n);
            // SAFETY: the caller's strides address `a` as m×k and `b` as k×n within their slices
            // (checked by the debug assertions of each call site's shape checks), and `c` is a
            // contiguous row-major m×n block of at least m·n elements.
            unsafe {
                $gemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.data.as_ptr(),
                    a.row_stride as isize,
                    a.col_stride as isize,
                    b.data.as_ptr(),
                    b.row_stride as isize,
                    b.col_stride as isize,
                    0.0,
                    c.as_mut_ptr().cast(),
                    n as isize,
                    1,
                )
            }
        }
    };
}
matrixmultiply_product!(matrixmultiply_f32, f32, matrixmultiply::sgemm);
matrixmultiply_product!(matrixmultiply_f64, f64, matrixmultiply::dgemm);

/// The `f32` product: the widest tile the machine has, else matrixmultiply.
fn product_f32(a: Strided<'_, f32>, b: Strided<'_, f32>, c: &mut [MaybeUninit<f32>]) {
    ProductKernel::chosen().write(a, b, c)
}

real!(f32, product_f32);
real!(f64, matrixmultiply_f64);

/// The kernel `bench --cpu-product` asked for in place of the machine's best: its place in
/// [`ProductKernel::ALL`] plus one, or 0 for none.
static ASKED: AtomicUsize = AtomicUsize::new(0);

/// A kernel for `f32` products, named for the benchmarks that compare them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProductKernel {
    /// The tile of [`super::sgemm`] in AVX-512, the backend's choice where AVX-512 is.
    Avx512Tile,
    /// The same tile in AVX2 with FMA, the backend's choice where AVX2 is and AVX-512 is not.
    Avx2Tile,
    /// matrixmultiply, the backend's choice elsewhere.
    Matrixmultiply,
}

impl ProductKernel {
    /// Whether this machine can run the kernel.
    pub fn available(self) -> bool {
        use std::sync::OnceLock;
        // Decided once: the kernel is chosen at every product.
        static PRESENT: OnceLock<[bool; 2]> = OnceLock::new();
        #[cfg(target_arch = "x86_64")]
        let present = || {
            use super::sgemm::{Avx2, Avx512, Isa};
            [Avx512::present(), Avx2::present()]
        };
        #[cfg(not(target_arch = "x86_64"))]
        let present = || [false; 2];
        let [avx512, avx2] = *PRESENT.get_or_init(present);
        match self {
            ProductKernel::Avx512Tile => avx512,
            ProductKernel::Avx2Tile => avx2,
            ProductKernel::Matrixmultiply => true,
        }
    }

    /// Every kernel, the backend's first choice first.
    pub const ALL: [ProductKernel; 3] =
        [ProductKernel::Avx512Tile, ProductKernel::Avx2Tile, ProductKernel::Matrixmultiply];

    /// The kernel the backend uses: the one [`choose`](Self::choose) was given, else the first of
    /// [`ProductKernel::ALL`] this machine can run.
    pub fn chosen() -> Self {
        match ASKED.load(Ordering::Relaxed) {
            0 => Self::ALL.into_iter().find(|kernel| kernel.available()).unwrap_or(ProductKernel::Matrixmultiply),
            asked => Self::ALL[asked - 1],
        }
    }

    /// Makes this kernel the backend's for every product from now on, in every thread (with the
    /// elementwise loops in its vectors' lanes), where the machine can run it; for benchmarks that
    /// compare kernels in the whole update.
    pub fn choose(self) -> Result<(), String> {
        if !self.available() {
            return Err(format!(
                "this machine cannot run the {} products: its processor lacks the instructions",
                self.name()
            ));
        }
        let place = Self::ALL.iter().position(|&kernel| kernel == self).expect("every kernel is in ALL");
        ASKED.store(place + 1, Ordering::Relaxed);
        Ok(())
    }

    /// The calling thread's rate of fused multiply-adds at its best, in FLOP/s, on the widest
    /// vectors this machine has (measured, for some milliseconds, each call): the ceiling of any
    /// product on one thread, whichever kernel computes it. None off x86-64 or without AVX2.
    pub fn fma_peak() -> Option<f64> {
        #[cfg(target_arch = "x86_64")]
        {
            use super::sgemm::{fma_peak, Avx2, Avx512};
            if ProductKernel::Avx512Tile.available() {
                return Some(fma_peak::<Avx512>());
            }
            if ProductKernel::Avx2Tile.available() {
                return Some(fma_peak::<Avx2>());
            }
        }
        None
    }

    /// [`fma_peak`](Self::fma_peak) in this kernel's own vectors where they are narrower than the
    /// widest this machine has (the AVX2 tile on an AVX-512 machine): the ceiling of this kernel's
    /// products, where the widest vectors' peak is the processor's. None where the kernel's
    /// vectors are the widest, or where it has none of its own (matrixmultiply).
    pub fn narrower_fma_peak(self) -> Option<f64> {
        #[cfg(target_arch = "x86_64")]
        if self == ProductKernel::Avx2Tile && ProductKernel::Avx512Tile.available() {
            return Some(super::sgemm::fma_peak::<super::sgemm::Avx2>());
        }
        None
    }

    /// [`fma_peak`](Self::fma_peak) measured on `threads` threads at once, summed: twice one
    /// thread's where two threads run on two cores of their own, less where they share a core's
    /// multiply-add units (two hyperthreads of one core, or a host that runs both elsewhere).
    pub fn fma_peak_at_once(threads: usize) -> Option<f64> {
        std::thread::scope(|scope| {
            let each: Vec<_> = (0..threads).map(|_| scope.spawn(ProductKernel::fma_peak)).collect();
            each.into_iter().map(|t| t.join().expect("the peak's timing thread ends")).sum()
        })
    }

    /// The kernel's name, as `bench --cpu-product` takes it.
    pub fn name(self) -> &'static str {
        match self {
            ProductKernel::Avx512Tile => "avx512",
            ProductKernel::Avx2Tile => "avx2",
            ProductKernel::Matrixmultiply => "matrixmultiply",
        }
    }

    /// `C ← A·B` on this kernel, as [`Real::product`] computes it (C row-major m×n, A and B read
    /// through their strides). Panics where the kernel is not [`available`](Self::available).
    pub fn product(self, a: Strided<'_, f32>, b: Strided<'_, f32>, c: &mut [f32]) {
        assert!(self.available(), "{self:?} products do not run on this machine");
        assert_eq!(a.cols, b.rows, "A's columns meet B's rows");
        // SAFETY: initialised numbers are valid uninitialised ones; both kernels only write them.
        let c = unsafe { &mut *(c as *mut [f32] as *mut [MaybeUninit<f32>]) };
        self.write(a, b, c)
    }

    /// [`product`](Self::product) into cells that may be uninitialised.
    fn write(self, a: Strided<'_, f32>, b: Strided<'_, f32>, c: &mut [MaybeUninit<f32>]) {
        use super::sgemm;
        match self {
            #[cfg(target_arch = "x86_64")]
            ProductKernel::Avx512Tile => sgemm::product::<sgemm::Avx512>(a, b, c),
            #[cfg(target_arch = "x86_64")]
            ProductKernel::Avx2Tile => sgemm::product::<sgemm::Avx2>(a, b, c),
            #[cfg(not(target_arch = "x86_64"))]
            ProductKernel::Avx512Tile | ProductKernel::Avx2Tile => unreachable!("no x86 tile off x86-64"),
            ProductKernel::Matrixmultiply => matrixmultiply_f32(a, b, c),
        }
    }
}
