//! Keeping pybullet's C-level `printf` output off the process's real standard output.
//!
//! pybullet writes to C `stdout` (its build time on import, `b3Warning`s for URDF problems or a
//! failed `restoreState`). Into a pipe that output is fully buffered and would surface in the
//! middle of a program's JSON. Two tools:
//!
//! - [`with_c_stdout_on_stderr`], scoped, for library use: file descriptor 1 points at stderr
//!   while the closure runs, and C stdio is flushed *before* it is restored, so nothing printed
//!   inside leaks onto stdout later. The backend wraps every non-hot pybullet call in it (import,
//!   connect, loading, building terrain, save/restore). Other threads writing to fd 1 at that
//!   moment also land on stderr.
//! - [`claim_stdout`], permanent, for processes whose stdout is data (the worker's protocol pipe):
//!   the real stdout is moved to a private descriptor that only the returned file writes to, and
//!   fd 1 becomes stderr for everybody else.
//!
//! No Rust lock is held while the closure runs: it calls into Python, and pyo3 may release and
//! re-take the GIL inside, so a thread holding the GIL and waiting for such a lock would deadlock
//! against the lock's holder waiting for the GIL. A depth counter shares one redirection between
//! nested and concurrent scopes; its mutex only guards the `dup`/`dup2` calls.

use std::fs::File;
use std::io::Write;
use std::os::fd::FromRawFd;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

static CLAIMED: AtomicBool = AtomicBool::new(false);

struct Redirect {
    depth: usize,
    saved_fd: i32,
}

static REDIRECT: Mutex<Redirect> = Mutex::new(Redirect {
    depth: 0,
    saved_fd: -1,
});

fn flush_all() {
    let _ = std::io::stdout().flush();
    // SAFETY: fflush(NULL) flushes every C output stream; it has no preconditions.
    unsafe {
        libc::fflush(std::ptr::null_mut());
    }
}

/// Permanently points fd 1 at stderr and returns a file that writes to the original stdout.
///
/// Call it first thing in a process whose stdout carries data, before Python starts. Returns
/// `Ok(None)` when stdout was already claimed in this process.
///
/// # Errors
/// The OS error of `fcntl`/`dup2`.
pub fn claim_stdout() -> std::io::Result<Option<File>> {
    if CLAIMED.swap(true, Ordering::SeqCst) {
        return Ok(None);
    }
    flush_all();
    // SAFETY: plain descriptor syscalls; `saved` is a fresh descriptor owned by the returned File.
    unsafe {
        let saved = libc::fcntl(1, libc::F_DUPFD_CLOEXEC, 3);
        if saved < 0 {
            return Err(std::io::Error::last_os_error());
        }
        if libc::dup2(2, 1) < 0 {
            let e = std::io::Error::last_os_error();
            libc::close(saved);
            return Err(e);
        }
        Ok(Some(File::from_raw_fd(saved)))
    }
}

/// Runs `f` with fd 1 pointing at stderr (a no-op redirection once [`claim_stdout`] was called).
pub fn with_c_stdout_on_stderr<R>(f: impl FnOnce() -> R) -> R {
    if CLAIMED.load(Ordering::SeqCst) {
        return f();
    }
    struct Scope;
    impl Drop for Scope {
        fn drop(&mut self) {
            leave();
        }
    }
    enter();
    let _scope = Scope;
    f()
}

fn enter() {
    let mut r = REDIRECT.lock().unwrap_or_else(|e| e.into_inner());
    if r.depth == 0 {
        flush_all();
        // SAFETY: plain descriptor syscalls on fds 1 and 2 and a fresh private descriptor.
        unsafe {
            let saved = libc::fcntl(1, libc::F_DUPFD_CLOEXEC, 3);
            r.saved_fd = if saved >= 0 && libc::dup2(2, 1) >= 0 {
                saved
            } else {
                if saved >= 0 {
                    libc::close(saved);
                }
                -1
            };
        }
    }
    r.depth += 1;
}

fn leave() {
    let mut r = REDIRECT.lock().unwrap_or_else(|e| e.into_inner());
    r.depth -= 1;
    if r.depth == 0 && r.saved_fd >= 0 {
        // Flush what C code printed into the (buffered) stream while fd 1 was stderr.
        flush_all();
        // SAFETY: restores fd 1 from the descriptor saved in `enter` and closes that copy.
        unsafe {
            libc::dup2(r.saved_fd, 1);
            libc::close(r.saved_fd);
        }
        r.saved_fd = -1;
    }
}
