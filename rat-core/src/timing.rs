//! CPU-time clocks for benchmarks on shared machines.
//!
//! Wall-clock timings on a loaded machine include the time other processes ran; the calling
//! thread's CPU time does not, which makes single-threaded figures repeatable there. Criterion
//! benches and `rat-bench bench-step` report it alongside (or instead of) wall time.

/// CPU time consumed by the calling thread (s), from `CLOCK_THREAD_CPUTIME_ID`.
///
/// Returns `None` where the clock is unavailable (non-Unix targets, or the call fails).
///
/// ```
/// let a = rat_core::timing::thread_cpu_seconds().unwrap();
/// let mut x = 0u64;
/// for i in 0..1_000_000u64 { x = x.wrapping_add(i * i); }
/// std::hint::black_box(x);
/// assert!(rat_core::timing::thread_cpu_seconds().unwrap() >= a);
/// ```
pub fn thread_cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes into the timespec we own; the clock id is a constant.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        (rc == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// Measures both wall time and the thread's CPU time of a block.
#[derive(Debug, Clone, Copy)]
pub struct Stopwatch {
    wall: std::time::Instant,
    cpu: Option<f64>,
}

impl Stopwatch {
    /// Starts both clocks.
    pub fn start() -> Self {
        Stopwatch {
            wall: std::time::Instant::now(),
            cpu: thread_cpu_seconds(),
        }
    }

    /// Wall seconds since start.
    pub fn wall_seconds(&self) -> f64 {
        self.wall.elapsed().as_secs_f64()
    }

    /// The thread's CPU seconds since start, or wall seconds where the CPU clock is unavailable.
    pub fn cpu_seconds(&self) -> f64 {
        match (self.cpu, thread_cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => self.wall_seconds(),
        }
    }
}
