//! The time the CPU backend's threads spend in products, for `bench`'s measure of how much of an
//! update its products are, and so how fast the update could be were everything else free.
//!
//! Off unless a [`ProductClock`] is running; when off, a product pays one relaxed load.

use std::cell::Cell;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use super::Strided;

static ON: AtomicBool = AtomicBool::new(false);
static NANOS: AtomicU64 = AtomicU64::new(0);
static CALLS: AtomicU64 = AtomicU64::new(0);
static MULTIPLY_ADDS: AtomicU64 = AtomicU64::new(0);
/// Per shape: calls, nanoseconds, multiply-adds.
static BY_SHAPE: Mutex<Option<HashMap<ProductShape, [u64; 3]>>> = Mutex::new(None);

thread_local! {
    /// The rows of the product that the one now computed on this thread stands for, where that
    /// is a product of its rows other than zero ([`rows_skipped`]).
    static ASKED_ROWS: Cell<Option<usize>> = const { Cell::new(None) };
}

/// A product as the backend computes it: C (m×n) ← A (m×k) · B (k×n), each operand row-major or
/// read as a transpose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ProductShape {
    /// Rows of A and C.
    pub m: usize,
    /// Columns of A, rows of B.
    pub k: usize,
    /// Columns of B and C.
    pub n: usize,
    /// A is read as a transpose (its columns are contiguous).
    pub a_transposed: bool,
    /// B is read as a transpose.
    pub b_transposed: bool,
    /// Only A's rows other than zero were multiplied (m counts them all).
    pub zero_rows_skipped: bool,
}

impl ProductShape {
    /// The shape of a product whose A and B have these column strides (1: row-major).
    pub(super) fn of<F>(a: &Strided<'_, F>, b: &Strided<'_, F>) -> Self {
        let (m, k, n) = (a.rows, a.cols, b.cols);
        Self {
            m,
            k,
            n,
            a_transposed: !a.rows_contiguous() && k > 1,
            b_transposed: !b.rows_contiguous() && n > 1,
            zero_rows_skipped: false,
        }
    }
}

/// Run `product`, a product of the rows other than zero of one of `m` rows, counted as that
/// product with its zero rows skipped (so that `bench` lists one shape, not one per count of
/// zero rows), its multiply-adds those computed.
pub(super) fn rows_skipped<R>(m: usize, product: impl FnOnce() -> R) -> R {
    ASKED_ROWS.set(Some(m));
    let result = product();
    ASKED_ROWS.set(None);
    result
}

/// Time `product` of `shape` when a clock is running (on whichever thread computes it).
#[inline]
pub(super) fn timed(shape: ProductShape, product: impl FnOnce()) {
    if !ON.load(Ordering::Relaxed) {
        return product();
    }
    let start = Instant::now();
    product();
    let nanos = start.elapsed().as_nanos() as u64;
    let multiply_adds = (shape.m * shape.k * shape.n) as u64;
    NANOS.fetch_add(nanos, Ordering::Relaxed);
    CALLS.fetch_add(1, Ordering::Relaxed);
    MULTIPLY_ADDS.fetch_add(multiply_adds, Ordering::Relaxed);
    let shape = match ASKED_ROWS.get() {
        Some(m) => ProductShape { m, zero_rows_skipped: true, ..shape },
        None => shape,
    };
    let mut by_shape = BY_SHAPE.lock().unwrap_or_else(|e| e.into_inner());
    let counts = by_shape.get_or_insert_with(HashMap::new).entry(shape).or_default();
    for (count, add) in counts.iter_mut().zip([1, nanos, multiply_adds]) {
        *count += add;
    }
}

/// Counts the products computed, and the thread time they take, from its start to its stop. One
/// clock at a time: a second one started while one runs would share its counts.
#[derive(Debug)]
pub struct ProductClock {
    wall: Instant,
}

/// What a [`ProductClock`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct ProductTime {
    /// Thread time inside products, summed over the threads that computed them.
    pub busy: Duration,
    /// Products computed (halves of a split product count one each).
    pub calls: u64,
    /// Their multiply-adds (m·k·n each).
    pub multiply_adds: u64,
    /// Wall time from start to stop.
    pub wall: Duration,
    /// Each shape computed, with its calls and their thread time, the longest first.
    pub by_shape: Vec<ShapeTime>,
}

/// The products of one shape that a [`ProductClock`] counted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeTime {
    /// The shape.
    pub shape: ProductShape,
    /// Products of it computed (halves of a split product count one each, of half the rows).
    pub calls: u64,
    /// Their thread time.
    pub busy: Duration,
    /// Their multiply-adds (fewer than m·k·n each where zero rows were skipped).
    pub multiply_adds: u64,
}

impl ProductClock {
    /// Start counting.
    pub fn start() -> Self {
        NANOS.store(0, Ordering::Relaxed);
        CALLS.store(0, Ordering::Relaxed);
        MULTIPLY_ADDS.store(0, Ordering::Relaxed);
        *BY_SHAPE.lock().unwrap_or_else(|e| e.into_inner()) = None;
        ON.store(true, Ordering::Relaxed);
        Self { wall: Instant::now() }
    }

    /// Stop counting and read the counts.
    pub fn stop(self) -> ProductTime {
        ON.store(false, Ordering::Relaxed);
        let wall = self.wall.elapsed();
        let counted = BY_SHAPE.lock().unwrap_or_else(|e| e.into_inner()).take().unwrap_or_default();
        let mut by_shape: Vec<ShapeTime> = counted
            .into_iter()
            .map(|(shape, [calls, busy, multiply_adds])| ShapeTime {
                shape,
                calls,
                busy: Duration::from_nanos(busy),
                multiply_adds,
            })
            .collect();
        by_shape.sort_by_key(|s| (std::cmp::Reverse(s.busy), s.shape.m, s.shape.k, s.shape.n));
        ProductTime {
            busy: Duration::from_nanos(NANOS.load(Ordering::Relaxed)),
            calls: CALLS.load(Ordering::Relaxed),
            multiply_adds: MULTIPLY_ADDS.load(Ordering::Relaxed),
            wall,
            by_shape,
        }
    }
}

impl ProductTime {
    /// The share of `threads` threads' time spent in products.
    pub fn share(&self, threads: usize) -> f64 {
        self.busy.as_secs_f64() / (threads as f64 * self.wall.as_secs_f64()).max(f64::MIN_POSITIVE)
    }

    /// Floating-point operations per second of thread time inside products (two per multiply-add).
    pub fn flops_per_thread_second(&self) -> f64 {
        2.0 * self.multiply_adds as f64 / self.busy.as_secs_f64().max(f64::MIN_POSITIVE)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{CpuBackend, CpuTensor};
    use super::*;
    use crate::backend::{Activation, LinearOps};

    #[test]
    fn the_clock_counts_the_products_computed_while_it_runs() {
        let x = CpuTensor::<f32> { data: vec![1.0; 256 * 300], shape: [1, 256, 300] };
        // Three rows in four zero: the product of the others stands for the whole.
        let mut sparse = x.clone();
        sparse.data.chunks_mut(300).enumerate().filter(|(i, _)| i % 4 != 0).for_each(|(_, row)| row.fill(0.0));
        let (w, b) = (CpuTensor::<f32>::zeros([1, 300, 300]), CpuTensor::<f32>::zeros([1, 1, 300]));
        let be = CpuBackend::<f32>::new();
        let clock = ProductClock::start();
        for _ in 0..4 {
            be.linear(&x, &w, &b, Activation::Relu);
        }
        be.linear(&sparse, &w, &b, Activation::Relu);
        let t = clock.stop();
        let skipped: Vec<_> = t.by_shape.iter().filter(|s| s.shape.zero_rows_skipped).collect();
        assert!(!skipped.is_empty(), "{:?}", t.by_shape);
        for s in skipped {
            let ProductShape { m, k, n, .. } = s.shape;
            assert_eq!((k, n), (300, 300));
            assert_eq!(s.multiply_adds, s.calls * (m / 4 * k * n) as u64, "a quarter of the rows computed");
        }
        // Other tests compute products beside this one, so these are lower bounds.
        assert!(t.calls >= 4 && t.multiply_adds >= 4 * 256 * 300 * 300, "{t:?}");
        assert!(t.flops_per_thread_second() > 0.0);
        assert!(t.busy > Duration::ZERO && t.wall > Duration::ZERO, "{t:?}");
        assert!(t.share(2) > 0.0);
        // The layer's product, by its shape (split in halves of rows where two cores are).
        let layer = t.by_shape.iter().filter(|s| {
            let ProductShape { k, n, a_transposed, zero_rows_skipped, .. } = s.shape;
            (k, n, a_transposed, zero_rows_skipped) == (300, 300, false, false)
        });
        let rows: u64 = layer.map(|s| s.calls * s.shape.m as u64).sum();
        assert!(rows >= 4 * 256, "{:?}", t.by_shape);
        assert!(t.by_shape.windows(2).all(|w| w[0].busy >= w[1].busy), "the longest first");
    }
}
