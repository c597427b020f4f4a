//! SIGINT and SIGTERM during training: the handler only records the signal; the training loop
//! checks it between updates ([`requested`]), writes a final checkpoint and the other files, and
//! ends with [`BenchError::Interrupted`](crate::error::BenchError::Interrupted) (exit code 7).
//! `--resume` then continues bit-identically, as after any checkpoint. A second signal while the
//! first is being handled ends the process at once (the default action is restored), so a stuck
//! run can still be stopped.

use std::sync::atomic::{AtomicI32, Ordering};

static RECEIVED: AtomicI32 = AtomicI32::new(0);

extern "C" fn record(signal: libc::c_int) {
    RECEIVED.store(signal, Ordering::SeqCst);
    // SAFETY: signal() is async-signal-safe; restoring the default action makes a second signal
    // end the process.
    unsafe {
        libc::signal(signal, libc::SIG_DFL);
    }
}

/// Installs the handler for SIGINT and SIGTERM (idempotent).
pub fn install() {
    let handler = record as extern "C" fn(libc::c_int) as libc::sighandler_t;
    for s in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores into an atomic and calls signal(), both
        // async-signal-safe.
        unsafe {
            libc::signal(s, handler);
        }
    }
}

/// The signal received since [`install`], if any: `"SIGINT"` or `"SIGTERM"`.
pub fn requested() -> Option<&'static str> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        libc::SIGINT => Some("SIGINT"),
        _ => Some("SIGTERM"),
    }
}
