//! SIGINT and SIGTERM (what Slurm sends before it kills a job): the first asks the training loop
//! to checkpoint and stop between iterations; a second SIGINT ends the process at once.

use std::sync::atomic::{AtomicI32, Ordering};

/// The signal that asked for a stop, 0 for none.
static REQUESTED: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(signal: libc::c_int) {
    if signal == libc::SIGINT && REQUESTED.load(Ordering::SeqCst) != 0 {
        // Only async-signal-safe calls here: the second Ctrl-C leaves without saving.
        unsafe { libc::_exit(128 + libc::SIGINT) };
    }
    REQUESTED.store(signal, Ordering::SeqCst);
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
