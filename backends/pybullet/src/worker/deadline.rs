//! Pipe ends with a deadline: every `read` and `write` waits (`poll(2)`) at most until the
//! deadline of the current request, so a worker that stops answering (stopped, stuck, or
//! holding the pipe open without writing) is an error after a bounded time, never a hang.

use crate::python::BACKEND;
use rat_core::error::BackendError;
use std::io::{self, Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::time::{Duration, Instant};

/// The default bound on one reply of a worker (s), except `INIT`: a healthy request takes
/// milliseconds (one physics step is ~0.1 ms, a reset or snapshot a few ms), so 60 s is only
/// reached by a worker that no longer works, even on a machine loaded many times over.
pub const DEFAULT_REPLY_TIMEOUT_S: f64 = 60.0;

/// The least bound on the `INIT` reply (s): the worker imports Python and pybullet and builds the
/// scene (about 1 s here; 300 s leaves room for a cold disk and a loaded machine).
pub const INIT_TIMEOUT_S: f64 = 300.0;

/// The range of `$RAT_PYBULLET_WORKER_TIMEOUT_S` (s).
pub const TIMEOUT_RANGE_S: (f64, f64) = (0.1, 86_400.0);

/// The environment variable that sets the bound on one reply (s, default
/// [`DEFAULT_REPLY_TIMEOUT_S`]; `INIT` gets at least [`INIT_TIMEOUT_S`]).
pub const TIMEOUT_ENV: &str = "RAT_PYBULLET_WORKER_TIMEOUT_S";

/// The bound on one reply from `$RAT_PYBULLET_WORKER_TIMEOUT_S`, or the default.
///
/// # Errors
/// As [`parse_reply_timeout`].
pub fn reply_timeout_from_env() -> Result<Duration, BackendError> {
    parse_reply_timeout(std::env::var_os(TIMEOUT_ENV).as_deref())
}

/// The bound on one reply given the value of `$RAT_PYBULLET_WORKER_TIMEOUT_S` (unset or empty: the
/// default).
///
/// # Errors
/// [`BackendError::Invalid`] naming the variable, its value and [`TIMEOUT_RANGE_S`] for a value
/// that is not a number in range.
pub fn parse_reply_timeout(value: Option<&std::ffi::OsStr>) -> Result<Duration, BackendError> {
    let Some(v) = value.filter(|v| !v.is_empty()) else {
        return Ok(Duration::from_secs_f64(DEFAULT_REPLY_TIMEOUT_S));
    };
    let text = v.to_string_lossy();
    let (low, high) = TIMEOUT_RANGE_S;
    match text.trim().parse::<f64>() {
        Ok(s) if (low..=high).contains(&s) => Ok(Duration::from_secs_f64(s)),
        _ => Err(BackendError::Invalid {
            backend: BACKEND.into(),
            field: format!("${TIMEOUT_ENV}"),
            value: format!("{text:?}"),
            reason: format!("must be a number of seconds in [{low}, {high}]"),
        }),
    }
}

/// The deadline shared by a pipe's two ends for the request under way.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Deadline(pub Instant);

/// Waits until `fd` is ready for `events` or `deadline` passes.
fn wait(fd: RawFd, events: libc::c_short, deadline: Instant, what: &str) -> io::Result<()> {
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(io::Error::new(io::ErrorKind::TimedOut, what.to_string()));
        }
        let ms = left.as_millis().clamp(1, i32::MAX as u128) as libc::c_int;
        let mut p = libc::pollfd {
            fd,
            events,
            revents: 0,
        };
        // SAFETY: one valid pollfd for the duration of the call.
        let n = unsafe { libc::poll(&mut p, 1, ms) };
        if n > 0 {
            // Readable, writable, or hung up / in error: the read or write reports which.
            return Ok(());
        }
        if n < 0 {
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
    }
}

/// A pipe end whose reads and writes wait at most until [`deadline`](Self::deadline).
#[derive(Debug)]
pub(crate) struct Timed<T> {
    pub inner: T,
    pub deadline: Deadline,
}

impl<T> Timed<T> {
    pub fn new(inner: T) -> Timed<T> {
        Timed {
            inner,
            deadline: Deadline(Instant::now()),
        }
    }
}

impl<T: Read + AsRawFd> Read for Timed<T> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        wait(
            self.inner.as_raw_fd(),
            libc::POLLIN,
            self.deadline.0,
            "no reply in time",
        )?;
        self.inner.read(buf)
    }
}

impl<T: Write + AsRawFd> Write for Timed<T> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        wait(
            self.inner.as_raw_fd(),
            libc::POLLOUT,
            self.deadline.0,
            "the request not taken in time",
        )?;
        self.inner.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::{Command, Stdio};

    #[test]
    fn a_silent_pipe_times_out_at_its_deadline_and_a_live_one_reads() {
        let mut child = Command::new("sh")
            .args(["-c", "printf ok; exec sleep 30"])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut r = Timed::new(child.stdout.take().unwrap());
        r.deadline = Deadline(Instant::now() + Duration::from_secs(20));
        let mut two = [0u8; 2];
        r.read_exact(&mut two).unwrap();
        assert_eq!(&two, b"ok");
        let t0 = Instant::now();
        r.deadline = Deadline(t0 + Duration::from_millis(300));
        let e = r.read(&mut two).unwrap_err();
        let waited = t0.elapsed();
        assert_eq!(e.kind(), io::ErrorKind::TimedOut);
        assert!(
            waited >= Duration::from_millis(300) && waited < Duration::from_secs(10),
            "{waited:?}"
        );
        child.kill().unwrap();
        child.wait().unwrap();
    }

    #[test]
    fn the_timeout_variable_is_checked() {
        use std::ffi::OsStr;
        for (value, ok) in [("2.5", true), ("0", false), ("nan", false), ("1e9", false)] {
            let got = parse_reply_timeout(Some(OsStr::new(value)));
            assert_eq!(got.is_ok(), ok, "{value}: {got:?}");
            if let Err(e) = got {
                let m = e.to_string();
                assert!(m.contains(TIMEOUT_ENV) && m.contains(value), "{m}");
            }
        }
        assert_eq!(
            parse_reply_timeout(Some(OsStr::new("2.5"))),
            Ok(Duration::from_millis(2500))
        );
        let default = Ok(Duration::from_secs_f64(DEFAULT_REPLY_TIMEOUT_S));
        assert_eq!(parse_reply_timeout(None), default);
        assert_eq!(parse_reply_timeout(Some(OsStr::new(""))), default);
    }
}
