//! The time the CPU backend's threads spend in products, for `bench`'s measure of how much of an
//! update its products are, and so how fast the update could be were everything else free.
//!
//! Off unless a [`ProductClock`] is running; when off, a product pays one relaxed load.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

static ON: AtomicBool = AtomicBool::new(false);
static NANOS: AtomicU64 = AtomicU64::new(0);
static CALLS: AtomicU64 = AtomicU64::new(0);
static MULTIPLY_ADDS: AtomicU64 = AtomicU64::new(0);

/// Time `product` of `multiply_adds` when a clock is running (on whichever thread computes it).
#[inline]
pub(super) fn timed(multiply_adds: usize, product: impl FnOnce()) {
    if !ON.load(Ordering::Relaxed) {
        return product();
    }
    let start = Instant::now();
    product();
    NANOS.fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
    CALLS.fetch_add(1, Ordering::Relaxed);
    MULTIPLY_ADDS.fetch_add(multiply_adds as u64, Ordering::Relaxed);
}

/// Counts the products computed, and the thread time they take, from its start to its stop. One
/// clock at a time: a second one started while one runs would share its counts.
#[derive(Debug)]
pub struct ProductClock {
    wall: Instant,
}

/// What a [`ProductClock`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProductTime {
    /// Thread time inside products, summed over the threads that computed them.
    pub busy: Duration,
    /// Products computed (halves of a split product count one each).
    pub calls: u64,
    /// Their multiply-adds (m·k·n each).
    pub multiply_adds: u64,
    /// Wall time from start to stop.
    pub wall: Duration,
}

impl ProductClock {
    /// Start counting.
    pub fn start() -> Self {
        NANOS.store(0, Ordering::Relaxed);
        CALLS.store(0, Ordering::Relaxed);
        MULTIPLY_ADDS.store(0, Ordering::Relaxed);
        ON.store(true, Ordering::Relaxed);
        Self { wall: Instant::now() }
    }

    /// Stop counting and read the counts.
    pub fn stop(self) -> ProductTime {
        ON.store(false, Ordering::Relaxed);
        ProductTime {
            busy: Duration::from_nanos(NANOS.load(Ordering::Relaxed)),
            calls: CALLS.load(Ordering::Relaxed),
            multiply_adds: MULTIPLY_ADDS.load(Ordering::Relaxed),
            wall: self.wall.elapsed(),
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
    }
}
