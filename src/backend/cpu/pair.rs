//! A helper thread that spins for work, so two halves of a product can run on two cores without
//! the wake-up latency of a sleeping thread pool (tens of microseconds on a virtual machine, per
//! product). One caller at a time gets the helper; any other caller runs both halves itself, and
//! a caller done with its half before the helper has taken the other takes it back and runs it
//! too, so results never depend on who computed them and nobody waits for a helper that has not
//! started (parked, or off its core while another process runs there).

use std::cell::UnsafeCell;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Mutex, OnceLock};
use std::thread::{self, Thread};
use std::time::{Duration, Instant};

const IDLE: u8 = 0;
const READY: u8 = 1;
const DONE: u8 = 2;
/// The helper has taken the job (from READY), so the caller waits for DONE.
const TAKEN: u8 = 3;

/// How long the helper spins for its next job before it parks.
const SPIN: Duration = Duration::from_micros(200);

type Job = *const (dyn Fn() + Sync);

struct Helper {
    state: AtomicU8,
    sleeping: AtomicBool,
    job: UnsafeCell<Option<Job>>,
    panicked: AtomicBool,
    owner: Mutex<()>,
    thread: OnceLock<Thread>,
}

// SAFETY: `job` is written only by the caller holding `owner`, while the state is IDLE or after it
// took READY back to IDLE, and read only by the helper after it moved READY to TAKEN
// (acquire/release on `state` order the accesses; only one of the two can move READY on).
unsafe impl Sync for Helper {}

static HELPER: OnceLock<&'static Helper> = OnceLock::new();

fn helper() -> &'static Helper {
    HELPER.get_or_init(|| {
        let h: &'static Helper = Box::leak(Box::new(Helper {
            state: AtomicU8::new(IDLE),
            sleeping: AtomicBool::new(false),
            job: UnsafeCell::new(None),
            panicked: AtomicBool::new(false),
            owner: Mutex::new(()),
            thread: OnceLock::new(),
        }));
        let t = thread::Builder::new()
            .name("gemm-helper".into())
            .spawn(move || h.serve())
            .expect("the GEMM helper thread starts");
        h.thread.set(t.thread().clone()).expect("set once");
        h
    })
}

impl Helper {
    fn serve(&self) {
        loop {
            let start = Instant::now();
            let mut spins = 0u32;
            // Wait for a job and take it, unless its caller takes it back first. The spin only
            // reads the state (a compare-exchange at every spin would take the line from the
            // caller's core each time).
            while self.state.load(Ordering::Relaxed) != READY
                || self.state.compare_exchange(READY, TAKEN, Ordering::Acquire, Ordering::Relaxed).is_err()
            {
                std::hint::spin_loop();
                spins += 1;
                polite(spins);
                if spins.is_multiple_of(256) && start.elapsed() > SPIN {
                    self.sleeping.store(true, Ordering::SeqCst);
                    if self.state.load(Ordering::SeqCst) != READY {
                        thread::park_timeout(Duration::from_millis(50));
                    }
                    self.sleeping.store(false, Ordering::SeqCst);
                }
            }
            // SAFETY: READY was published after `job` was written; the caller no longer touches
            // it once the job is TAKEN, and keeps the closure alive until it sees DONE.
            let job = unsafe { (*self.job.get()).take().expect("a job is set when READY") };
            let ok = panic::catch_unwind(AssertUnwindSafe(|| unsafe { (*job)() })).is_ok();
            self.panicked.store(!ok, Ordering::Relaxed);
            self.state.store(DONE, Ordering::Release);
        }
    }
}

/// Every 256 spins, give the core to any other thread that wants it: free when the machine is
/// idle (the call returns at once), and on a busy machine (other processes, tests side by side)
/// a spinning thread no longer takes the time slice of the thread it waits for.
fn polite(spins: u32) {
    if spins.is_multiple_of(256) {
        thread::yield_now();
    }
}

/// Run `a` here and `b` on the helper thread at the same time; returns when both are done, with
/// whether `b` ran on the helper (false: both ran here, one after the other, because the helper
/// was serving another caller or had not taken `b` by the time `a` was done).
pub fn join(a: impl FnOnce(), b: impl Fn() + Sync) -> bool {
    if crate::cores() < 2 {
        // One core: a helper would only take turns with the caller.
        a();
        b();
        return false;
    }
    let h = helper();
    let Ok(_guard) = h.owner.try_lock() else {
        a();
        b();
        return false;
    };
    let job: &(dyn Fn() + Sync) = &b;
    // SAFETY: the pointer's lifetime is erased; it is only used before DONE is observed below,
    // while `b` is alive.
    let job: Job = unsafe { std::mem::transmute::<&(dyn Fn() + Sync), Job>(job) };
    unsafe { *h.job.get() = Some(job) };
    h.state.store(READY, Ordering::SeqCst);
    if h.sleeping.load(Ordering::SeqCst) {
        h.thread.get().expect("helper started").unpark();
    }
    // Wait for the helper even if `a` panics, so `b` is never used after it is gone.
    let result = panic::catch_unwind(AssertUnwindSafe(a));
    if h.state.compare_exchange(READY, IDLE, Ordering::AcqRel, Ordering::Acquire).is_ok() {
        // Not taken: the job is ours again.
        // SAFETY: the helper reads `job` only after moving READY to TAKEN, which can no longer
        // happen for this job.
        unsafe { *h.job.get() = None };
        if let Err(p) = result {
            panic::resume_unwind(p);
        }
        b();
        return false;
    }
    let mut spins = 0u32;
    while h.state.load(Ordering::Acquire) != DONE {
        std::hint::spin_loop();
        spins += 1;
        polite(spins);
    }
    h.state.store(IDLE, Ordering::Release);
    let helper_panicked = h.panicked.load(Ordering::Relaxed);
    if let Err(p) = result {
        panic::resume_unwind(p);
    }
    assert!(!helper_panicked, "the helper thread's half of a product panicked");
    true
}

#[cfg(test)]
mod tests {
    #[test]
    fn both_halves_run_and_callers_can_race() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let count = AtomicUsize::new(0);
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| {
                    for _ in 0..1000 {
                        super::join(
                            || _ = count.fetch_add(1, Ordering::Relaxed),
                            || _ = count.fetch_add(1, Ordering::Relaxed),
                        );
                    }
                });
            }
        });
        assert_eq!(count.load(Ordering::Relaxed), 8000);
    }

    /// `b` runs once a join, on the helper when the join says so and here when it does not: after
    /// the helper has parked, a caller whose own half is instant takes `b` back before the helper
    /// wakes; a caller whose half is long finds `b` taken.
    #[test]
    fn the_other_half_runs_once_where_the_join_says() {
        use std::sync::Mutex;
        use std::time::{Duration, Instant};
        let busy = |d: Duration| {
            let start = Instant::now();
            while start.elapsed() < d {
                std::hint::spin_loop();
            }
        };
        let (mut here, mut there) = (0, 0);
        for i in 0..40 {
            // Long enough for the helper to park (it spins for 200 µs).
            std::thread::sleep(Duration::from_millis(2));
            let ran: Mutex<Vec<std::thread::ThreadId>> = Mutex::new(Vec::new());
            let own = if i % 2 == 0 { Duration::ZERO } else { Duration::from_millis(5) };
            let on_helper = super::join(|| busy(own), || ran.lock().unwrap().push(std::thread::current().id()));
            let ran = ran.into_inner().unwrap();
            assert_eq!(ran.len(), 1, "the other half ran {} times", ran.len());
            assert_eq!(ran[0] != std::thread::current().id(), on_helper, "join {i} says where b ran");
            if on_helper {
                there += 1;
            } else {
                here += 1;
            }
        }
        if crate::cores() >= 2 {
            assert!(here > 0 && there > 0, "taken back {here} times, taken by the helper {there} times");
        }
    }
}
