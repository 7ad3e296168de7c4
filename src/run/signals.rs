//! SIGINT and SIGTERM (what Slurm sends before it kills a job): the first asks the training loop
//! to checkpoint and stop between iterations; a second SIGINT, a second or more after the first,
//! ends the process at once.
//!
//! One SIGINT can arrive twice: `timeout -s INT` sends it to the process and then to its process
//! group, which holds the process too. Taken for a second Ctrl-C, it ended the run without its
//! checkpoint; a SIGINT within a second of the first is therefore the same request.

use std::sync::atomic::{AtomicI32, AtomicI64, Ordering};

/// The signal that asked for a stop, 0 for none.
static REQUESTED: AtomicI32 = AtomicI32::new(0);
/// When it came, in milliseconds of the monotonic clock.
static REQUESTED_AT_MS: AtomicI64 = AtomicI64::new(0);

/// A SIGINT this long after the first is a second Ctrl-C.
const SAME_REQUEST_MS: i64 = 1000;

extern "C" fn on_signal(signal: libc::c_int) {
    let now = monotonic_ms();
    if REQUESTED.load(Ordering::SeqCst) != 0 {
        if signal == libc::SIGINT && now - REQUESTED_AT_MS.load(Ordering::SeqCst) >= SAME_REQUEST_MS {
            // Only async-signal-safe calls here: the second Ctrl-C leaves without saving.
            unsafe { libc::_exit(128 + libc::SIGINT) };
        }
        return;
    }
    REQUESTED_AT_MS.store(now, Ordering::SeqCst);
    REQUESTED.store(signal, Ordering::SeqCst);
}

/// The monotonic clock in milliseconds, through `clock_gettime` (async-signal-safe).
fn monotonic_ms() -> i64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid timespec to write; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut t) };
    t.tv_sec * 1000 + t.tv_nsec / 1_000_000
}

/// Catch SIGINT and SIGTERM from now on (the binary's `train`; library users keep their own).
pub fn install() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only touches an atomic and calls _exit, both async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// The stop signal received, if one was.
pub fn requested() -> Option<i32> {
    match REQUESTED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The signal's name.
pub fn name(signal: i32) -> &'static str {
    match signal {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
