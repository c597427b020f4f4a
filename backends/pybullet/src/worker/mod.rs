//! Process-based backend: [`PyBulletWorker`] runs a [`PyBulletBackend`](crate::PyBulletBackend)
//! in a worker process and proxies it over pipes.
//!
//! PyBullet never releases the GIL, so one process steps one simulation at a time however many
//! threads it has. A worker per environment gives process parallelism: a thread that owns a
//! `PyBulletWorker` blocks on its own pipe while its worker computes on another core.
//!
//! # Finding the worker executable
//! In this order:
//! 1. `$RAT_PYBULLET_WORKER`, if set (a path);
//! 2. the running executable, if its `main` called [`serve_if_requested`] (the `rat-bench` CLI
//!    does, so an installed `rat-bench` needs nothing else);
//! 3. `rat-pybullet-worker` (this crate's binary) next to the running executable or one directory
//!    up: `cargo build`/`cargo test` put it in `target/<profile>/`, test executables live in
//!    `target/<profile>/deps/`;
//!
//! otherwise [`PyBulletWorker::new`] fails with [`BackendError::MissingDependency`] saying how to
//! provide one. [`PyBulletWorker::spawn`] takes an explicit executable.
//!
//! # Protocol
//! The worker is invoked as `<exe> __rat-pybullet-worker`. Its stdin carries requests, its stdout
//! replies; it moves its own fd 1 to stderr before Python starts ([`crate::stdio::claim_stdout`]),
//! so pybullet's C-level prints go to the parent's stderr and never into the protocol.
//! Little-endian frames: `u32 body length | u8 op or status | body`.
//!
//! | op | request body | reply body |
//! |---|---|---|
//! | `INIT` | the compiled [`PyBulletModel`] (see below) | - |
//! | `RESET` | initial state (23 `f64`) | sensor frame |
//! | `STEP` | 8 targets `f64` | sensor frame |
//! | `RAW_STEP` | - | - |
//! | `SENSORS` | - | sensor frame |
//! | `SNAPSHOT` | - | handle `u32` |
//! | `RESTORE` | handle `u32` | sensor frame |
//! | `QUIT` | - | - |
//!
//! Every request starts with the list of snapshot handles the parent dropped since the last one
//! (`u32` count, then handles), which the worker frees first. Status 0 is success, 1 an encoded
//! [`BackendError`]. A sensor frame is 38 `f64` (time, IMU velocity and gyro, orientation `w i j

mod client;
mod codec;
mod codec_faithful;
mod deadline;
mod server;

pub use client::{PyBulletWorker, PyBulletWorkerSnapshot};
pub use deadline::{
    DEFAULT_REPLY_TIMEOUT_S, INIT_TIMEOUT_S, TIMEOUT_ENV, TIMEOUT_RANGE_S, parse_reply_timeout,
    reply_timeout_from_env,
};
pub use server::serve;

/// The longest frame of the protocol (bytes): larger than any request or reply (the biggest, a
/// model with a heightfield terrain, is well under 1 MiB), so a longer announced length is a
/// garbled pipe, refused before allocating it.
pub const MAX_FRAME_BYTES: usize = 64 << 20;

#[cfg(doc)]
use crate::PyBulletModel;
use crate::python::BACKEND;
use rat_core::error::BackendError;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// The argument that turns an executable into a worker (see [`serve_if_requested`]).
pub const WORKER_ARG: &str = "__rat-pybullet-worker";
/// Environment variable naming the worker executable explicitly.
pub const WORKER_ENV: &str = "RAT_PYBULLET_WORKER";
/// File name of this crate's worker binary.
pub const WORKER_BIN: &str = "rat-pybullet-worker";

pub(crate) const OP_INIT: u8 = 1;
pub(crate) const OP_RESET: u8 = 2;
pub(crate) const OP_STEP: u8 = 3;
pub(crate) const OP_RAW_STEP: u8 = 4;
pub(crate) const OP_SENSORS: u8 = 5;
pub(crate) const OP_SNAPSHOT: u8 = 6;
pub(crate) const OP_RESTORE: u8 = 7;
pub(crate) const OP_QUIT: u8 = 8;
/// Body poses: the request lists each body's joint ([`BodyLink`](crate::backend::BodyLink)).
pub(crate) const OP_BODY_POSES: u8 = 9;
pub(crate) const OP_CONTACT_POINTS: u8 = 10;

static HOSTS_WORKERS: AtomicBool = AtomicBool::new(false);

/// Call first thing in `main` of a binary that should host workers: when the process was started
/// as a worker (`<exe> __rat-pybullet-worker`) this serves the protocol and exits the process;
/// otherwise it returns at once and marks the running executable as a worker host for
/// [`PyBulletWorker::new`].
pub fn serve_if_requested() {
    if std::env::args_os().nth(1).is_some_and(|a| a == WORKER_ARG) {
        std::process::exit(serve());
    }
    HOSTS_WORKERS.store(true, Ordering::SeqCst);
}

/// The worker executable [`PyBulletWorker::new`] would start (see the module docs).
///
/// # Errors
/// [`BackendError::MissingDependency`] when none is found.
pub fn worker_executable() -> Result<PathBuf, BackendError> {
    if let Some(p) = std::env::var_os(WORKER_ENV).filter(|v| !v.is_empty()) {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().map_err(|e| BackendError::Engine {
        backend: BACKEND.into(),
        message: format!("current_exe: {e}"),
    })?;
    if HOSTS_WORKERS.load(Ordering::SeqCst) {
        return Ok(exe);
    }
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    for d in [Some(dir.clone()), dir.parent().map(Path::to_path_buf)]
        .into_iter()
        .flatten()
    {
        let candidate = d.join(WORKER_BIN);
        if candidate.is_file() {
            return Ok(candidate);
        }
    }
    Err(BackendError::MissingDependency {
        backend: BACKEND.into(),
        what: format!("a PyBullet worker executable (no ${WORKER_ENV}, the running program does not host workers, and no {WORKER_BIN} next to {})", exe.display()),
        install: "cargo build --release -p rat-pybullet --bin rat-pybullet-worker (it lands next to the workspace's binaries), or call rat_pybullet::worker::serve_if_requested() first in main, or set RAT_PYBULLET_WORKER".into(),
    })
}
