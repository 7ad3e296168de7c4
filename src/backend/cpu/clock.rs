//! The time the CPU backend's threads spend in products, for `bench`'s measure of how much of an
//! update its products are, and so how fast the update could be were everything else free.
//!
//! Off unless a [`ProductClock`] is running; when off, a product pays one relaxed load.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

static ON: AtomicBool = AtomicBool::new(false);
static NANOS: AtomicU64 = AtomicU64::new(0);
static CALLS: AtomicU64 = AtomicU64::new(0);
static MULTIPLY_ADDS: AtomicU64 = AtomicU64::new(0);
static BY_SHAPE: Mutex<Option<HashMap<ProductShape, (u64, u64)>>> = Mutex::new(None);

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
}

impl ProductShape {
    /// The shape of a product whose A and B have these column strides (1: row-major).
    pub(super) fn of(m: usize, k: usize, n: usize, csa: isize, csb: isize) -> Self {
        Self { m, k, n, a_transposed: csa != 1 && k > 1, b_transposed: csb != 1 && n > 1 }
    }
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
    NANOS.fetch_add(nanos, Ordering::Relaxed);
    CALLS.fetch_add(1, Ordering::Relaxed);
    MULTIPLY_ADDS.fetch_add((shape.m * shape.k * shape.n) as u64, Ordering::Relaxed);
    let mut by_shape = BY_SHAPE.lock().unwrap_or_else(|e| e.into_inner());
    let (calls, busy) = by_shape.get_or_insert_with(HashMap::new).entry(shape).or_default();
    *calls += 1;
    *busy += nanos;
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
            .map(|(shape, (calls, busy))| ShapeTime { shape, calls, busy: Duration::from_nanos(busy) })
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
    use super::super::{linear::linear, CpuTensor};
    use super::*;
    use crate::backend::Activation;

    #[test]
    fn the_clock_counts_the_products_computed_while_it_runs() {
        let x = CpuTensor::<f32>::zeros([1, 256, 300]);
        let (w, b) = (CpuTensor::<f32>::zeros([1, 300, 300]), CpuTensor::<f32>::zeros([1, 1, 300]));
        let clock = ProductClock::start();
        for _ in 0..4 {
            linear(&x, &w, &b, Activation::Relu);
        }
        let t = clock.stop();
        // Other tests compute products beside this one, so these are lower bounds.
        assert!(t.calls >= 4 && t.multiply_adds >= 4 * 256 * 300 * 300, "{t:?}");
        assert!(t.flops_per_thread_second() > 0.0);
        assert!(t.busy > Duration::ZERO && t.wall > Duration::ZERO, "{t:?}");
        assert!(t.share(2) > 0.0);
        // The layer's product, by its shape (split in halves of rows where two cores are).
        let layer = t.by_shape.iter().filter(|s| s.shape.k == 300 && s.shape.n == 300 && !s.shape.a_transposed);
        let rows: u64 = layer.map(|s| s.calls * s.shape.m as u64).sum();
        assert!(rows >= 4 * 256, "{:?}", t.by_shape);
        assert!(t.by_shape.windows(2).all(|w| w[0].busy >= w[1].busy), "the longest first");
    }
}
