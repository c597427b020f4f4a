//! Process-based backend: [`PyBulletWorker`] runs a [`PyBulletBackend`] in a worker process and
//! proxies it over pipes.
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
//! | `INIT` | servo mode `u8`, solver iterations `u32`, constraint solver `u8`, compliance flag `u8` (+ 2 `f64`), robot TOML, terrain TOML (`u32`-prefixed) | timestep `f64` |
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
//! k`, IMU position, 8 joint angles, velocities, torques) and two bytes (contacts known, contact
//! bits): 306 bytes, so a step is one round trip of 80 bytes out and 311 back.

use crate::backend::{
    ConstraintSolver, ContactCompliance, PyBulletBackend, PyBulletOptions, PyBulletSnapshot,
};
use crate::python::BACKEND;
use crate::servo::ServoMode;
use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use std::collections::HashMap;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// The argument that turns an executable into a worker (see [`serve_if_requested`]).
pub const WORKER_ARG: &str = "__rat-pybullet-worker";
/// Environment variable naming the worker executable explicitly.
pub const WORKER_ENV: &str = "RAT_PYBULLET_WORKER";
/// File name of this crate's worker binary.
pub const WORKER_BIN: &str = "rat-pybullet-worker";

const OP_INIT: u8 = 1;
const OP_RESET: u8 = 2;
const OP_STEP: u8 = 3;
const OP_RAW_STEP: u8 = 4;
const OP_SENSORS: u8 = 5;
const OP_SNAPSHOT: u8 = 6;
const OP_RESTORE: u8 = 7;
const OP_QUIT: u8 = 8;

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

// ------------------------------------------------------------------------------------ encoding

#[derive(Default)]
struct Out(Vec<u8>);

impl Out {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }
    fn str(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
    }
    fn frame(&mut self, f: &SensorFrame) {
        self.f64(f.sim_time_s);
        self.f64s(f.imu_velocity_body.as_slice());
        self.f64s(f.imu_gyro_body.as_slice());
        let q = f.orientation.quaternion();
        self.f64s(&[q.w, q.i, q.j, q.k]);
        self.f64s(f.imu_position_world.as_slice());
        self.f64s(&f.joint_positions);
        self.f64s(&f.joint_velocities);
        self.f64s(&f.joint_torques);
        match f.foot_contacts {
            Some(c) => {
                self.u8(1);
                self.u8(c
                    .iter()
                    .enumerate()
                    .fold(0u8, |m, (i, b)| m | (u8::from(*b) << i)));
            }
            None => {
                self.u8(0);
                self.u8(0);
            }
        }
    }
    fn error(&mut self, e: &BackendError) {
        match e {
            BackendError::Diverged {
                backend,
                sim_time_s,
                reason,
            } => {
                self.u8(0);
                self.str(backend);
                self.f64(*sim_time_s);
                match reason {
                    DivergenceReason::NonFinite { quantity } => {
                        self.u8(0);
                        self.str(quantity);
                    }
                    DivergenceReason::EngineWarning { message } => {
                        self.u8(1);
                        self.str(message);
                    }
                    DivergenceReason::OutOfBounds {
                        quantity,
                        value,
                        limit,
                    } => {
                        self.u8(2);
                        self.str(quantity);
                        self.f64(*value);
                        self.f64(*limit);
                    }
                }
            }
            BackendError::MissingDependency {
                backend,
                what,
                install,
            } => {
                self.u8(1);
                self.str(backend);
                self.str(what);
                self.str(install);
            }
            BackendError::VersionMismatch {
                backend,
                expected,
                found,
                install,
            } => {
                self.u8(2);
                self.str(backend);
                self.str(expected);
                self.str(found);
                self.str(install);
            }
            BackendError::Build { backend, message } => {
                self.u8(3);
                self.str(backend);
                self.str(message);
            }
            BackendError::Engine { backend, message } => {
                self.u8(4);
                self.str(backend);
                self.str(message);
            }
            BackendError::Snapshot { backend, message } => {
                self.u8(5);
                self.str(backend);
                self.str(message);
            }
        }
    }
}

struct In<'a>(&'a [u8]);

type Decode<T> = Result<T, String>;

impl In<'_> {
    fn take(&mut self, n: usize) -> Decode<&[u8]> {
        if self.0.len() < n {
            return Err(format!(
                "truncated message: need {n} more bytes, have {}",
                self.0.len()
            ));
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }
    fn u8(&mut self) -> Decode<u8> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Decode<u32> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn f64(&mut self) -> Decode<f64> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }
    fn f64s<const N: usize>(&mut self) -> Decode<[f64; N]> {
        let mut out = [0.0; N];
        for o in &mut out {
            *o = self.f64()?;
        }
        Ok(out)
    }
    fn str(&mut self) -> Decode<String> {
        let n = self.u32()? as usize;
        String::from_utf8(self.take(n)?.to_vec()).map_err(|e| format!("bad string: {e}"))
    }
    fn frame(&mut self) -> Decode<SensorFrame> {
        let sim_time_s = self.f64()?;
        let v = self.f64s::<3>()?;
        let g = self.f64s::<3>()?;
        let q = self.f64s::<4>()?;
        let p = self.f64s::<3>()?;
        let joint_positions = self.f64s::<NUM_JOINTS>()?;
        let joint_velocities = self.f64s::<NUM_JOINTS>()?;
        let joint_torques = self.f64s::<NUM_JOINTS>()?;
        let known = self.u8()?;
        let bits = self.u8()?;
        Ok(SensorFrame {
            sim_time_s,
            imu_velocity_body: Vector3::from(v),
            imu_gyro_body: Vector3::from(g),
            orientation: UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3])),
            imu_position_world: Vector3::from(p),
            joint_positions,
            joint_velocities,
            joint_torques,
            foot_contacts: (known == 1).then(|| std::array::from_fn(|i| bits & (1 << i) != 0)),
        })
    }
    fn error(&mut self) -> Decode<BackendError> {
        Ok(match self.u8()? {
            0 => {
                let backend = self.str()?;
                let sim_time_s = self.f64()?;
                let reason = match self.u8()? {
                    0 => DivergenceReason::NonFinite {
                        quantity: self.str()?,
                    },
                    1 => DivergenceReason::EngineWarning {
                        message: self.str()?,
                    },
                    _ => DivergenceReason::OutOfBounds {
                        quantity: self.str()?,
                        value: self.f64()?,
                        limit: self.f64()?,
                    },
                };
                BackendError::Diverged {
                    backend,
                    sim_time_s,
                    reason,
                }
            }
            1 => BackendError::MissingDependency {
                backend: self.str()?,
                what: self.str()?,
                install: self.str()?,
            },
            2 => BackendError::VersionMismatch {
                backend: self.str()?,
                expected: self.str()?,
                found: self.str()?,
                install: self.str()?,
            },
            3 => BackendError::Build {
                backend: self.str()?,
                message: self.str()?,
            },
            4 => BackendError::Engine {
                backend: self.str()?,
                message: self.str()?,
            },
            _ => BackendError::Snapshot {
                backend: self.str()?,
                message: self.str()?,
            },
        })
    }
}

fn write_frame(w: &mut impl Write, tag: u8, body: &[u8]) -> std::io::Result<()> {
    let mut head = [0u8; 5];
    head[..4].copy_from_slice(&(body.len() as u32).to_le_bytes());
    head[4] = tag;
    w.write_all(&head)?;
    w.write_all(body)?;
    w.flush()
}

fn read_frame(r: &mut impl Read, buf: &mut Vec<u8>) -> std::io::Result<u8> {
    let mut head = [0u8; 5];
    r.read_exact(&mut head)?;
    let len = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
    buf.resize(len, 0);
    r.read_exact(buf)?;
    Ok(head[4])
}

fn servo_code(m: ServoMode) -> u8 {
    match m {
        ServoMode::Emulated => 0,
        ServoMode::ImplicitPd => 1,
        ServoMode::ExplicitTorque => 2,
    }
}

fn servo_from(code: u8) -> Decode<ServoMode> {
    match code {
        0 => Ok(ServoMode::Emulated),
        1 => Ok(ServoMode::ImplicitPd),
        2 => Ok(ServoMode::ExplicitTorque),
        c => Err(format!("unknown servo mode code {c}")),
    }
}

// -------------------------------------------------------------------------------------- server

fn protocol_error(message: String) -> BackendError {
    BackendError::Engine {
        backend: BACKEND.into(),
        message: format!("worker protocol: {message}"),
    }
}

/// The worker's main loop on stdin/stdout; returns the process exit code (0 after `QUIT` or when
/// the parent goes away, 2 when stdout cannot be claimed).
pub fn serve() -> i32 {
    let out = match crate::stdio::claim_stdout() {
        Ok(Some(f)) => f,
        Ok(None) | Err(_) => {
            eprintln!("rat-pybullet worker: cannot claim stdout for the protocol");
            return 2;
        }
    };
    let mut w = BufWriter::new(out);
    let mut r = BufReader::new(std::io::stdin().lock());
    let mut backend: Option<PyBulletBackend> = None;
    let mut snapshots: HashMap<u32, PyBulletSnapshot> = HashMap::new();
    let mut next_handle = 1u32;
    let mut buf = Vec::new();
    loop {
        let op = match read_frame(&mut r, &mut buf) {
            Ok(op) => op,
            Err(_) => return 0,
        };
        let mut reply = Out::default();
        let mut input = In(&buf);
        let result = (|| -> Result<(), BackendError> {
            let dropped = input.u32().map_err(protocol_error)?;
            for _ in 0..dropped {
                snapshots.remove(&input.u32().map_err(protocol_error)?);
            }
            if op == OP_INIT {
                let mode =
                    servo_from(input.u8().map_err(protocol_error)?).map_err(protocol_error)?;
                let iterations = input.u32().map_err(protocol_error)?;
                let constraint_solver = match input.u8().map_err(protocol_error)? {
                    0 => ConstraintSolver::SequentialImpulse,
                    _ => ConstraintSolver::Dantzig,
                };
                let compliance = match input.u8().map_err(protocol_error)? {
                    0 => None,
                    _ => Some(ContactCompliance {
                        stiffness_n_per_m: input.f64().map_err(protocol_error)?,
                        damping_ns_per_m: input.f64().map_err(protocol_error)?,
                    }),
                };
                let robot = input.str().map_err(protocol_error)?;
                let terrain = input.str().map_err(protocol_error)?;
                let env = input.str().map_err(protocol_error)?;
                let bad = |e: rat_core::error::SpecError| BackendError::Build {
                    backend: BACKEND.into(),
                    message: e.to_string(),
                };
                let scene = CompiledScene::new(
                    Scene {
                        robot: RobotSpec::from_toml_str(&robot, "<worker>").map_err(bad)?,
                        terrain: TerrainSpec::from_toml_str(&terrain, "<worker>").map_err(bad)?,
                    },
                    EnvSpec::from_toml_str(&env, "<worker>").map_err(bad)?,
                )
                .map_err(bad)?;
                let b = PyBulletBackend::with_options(
                    &scene,
                    PyBulletOptions {
                        servo: mode,
                        contact_compliance: compliance,
                        constraint_solver,
                        solver_iterations: iterations,
                    },
                )?;
                reply.f64(b.timestep());
                backend = Some(b);
                return Ok(());
            }
            if op == OP_QUIT {
                return Ok(());
            }
            let b = backend
                .as_mut()
                .ok_or_else(|| protocol_error("request before INIT".into()))?;
            match op {
                OP_RESET => {
                    let v = input.f64s::<23>().map_err(protocol_error)?;
                    let initial = InitialState {
                        body_position_m: Vector3::new(v[0], v[1], v[2]),
                        body_orientation: UnitQuaternion::new_unchecked(Quaternion::new(
                            v[3], v[4], v[5], v[6],
                        )),
                        joint_angles: std::array::from_fn(|j| v[7 + j]),
                        joint_targets: std::array::from_fn(|j| v[15 + j]),
                    };
                    b.reset(&initial)?;
                    reply.frame(&b.sensors()?);
                }
                OP_STEP => {
                    let t = input.f64s::<NUM_JOINTS>().map_err(protocol_error)?;
                    b.set_joint_targets(&t);
                    b.step()?;
                    reply.frame(&b.sensors()?);
                }
                OP_RAW_STEP => b.raw_step()?,
                OP_SENSORS => reply.frame(&b.sensors()?),
                OP_SNAPSHOT => {
                    let s = b.snapshot()?;
                    snapshots.insert(next_handle, s);
                    reply.u32(next_handle);
                    next_handle = next_handle.wrapping_add(1).max(1);
                }
                OP_RESTORE => {
                    let h = input.u32().map_err(protocol_error)?;
                    let s = snapshots.get(&h).ok_or_else(|| BackendError::Snapshot {
                        backend: BACKEND.into(),
                        message: format!("unknown worker snapshot {h}"),
                    })?;
                    b.restore(s)?;
                    reply.frame(&b.sensors()?);
                }
                other => return Err(protocol_error(format!("unknown op {other}"))),
            }
            Ok(())
        })();
        let written = match result {
            Ok(()) => write_frame(&mut w, 0, &reply.0),
            Err(e) => {
                let mut err = Out::default();
                err.error(&e);
                write_frame(&mut w, 1, &err.0)
            }
        };
        if written.is_err() || op == OP_QUIT {
            return 0;
        }
    }
}

// -------------------------------------------------------------------------------------- client

static NEXT_UID: AtomicU64 = AtomicU64::new(1);

/// A state of a [`PyBulletWorker`]: a handle to a snapshot held in the worker process. Cloning
/// is cheap; the worker frees it after the last clone is dropped.
#[derive(Debug, Clone)]
pub struct PyBulletWorkerSnapshot {
    owner: u64,
    handle: Arc<WorkerHandle>,
}

#[derive(Debug)]
struct WorkerHandle {
    id: u32,
    graveyard: Arc<Mutex<Vec<u32>>>,
}

impl Drop for WorkerHandle {
    fn drop(&mut self) {
        if let Ok(mut g) = self.graveyard.lock() {
            g.push(self.id);
        }
    }
}

/// A [`PyBulletBackend`] in a worker process of its own, behind the same [`PhysicsBackend`]
/// trait. `set_joint_targets` only buffers, `step` sends the targets and receives the new sensor
/// frame in one round trip, `sensors` returns that frame.
///
/// Each instance owns one worker process; a thread owning an instance steps in parallel with the
/// other threads' workers.
pub struct PyBulletWorker {
    uid: u64,
    child: Child,
    writer: BufWriter<ChildStdin>,
    reader: BufReader<ChildStdout>,
    request: Out,
    reply: Vec<u8>,
    targets: [f64; NUM_JOINTS],
    frame: SensorFrame,
    dt: f64,
    graveyard: Arc<Mutex<Vec<u32>>>,
}

impl std::fmt::Debug for PyBulletWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PyBulletWorker")
            .field("pid", &self.child.id())
            .field("dt", &self.dt)
            .finish_non_exhaustive()
    }
}

impl PyBulletWorker {
    /// Physics timestep of the simulation (s): the scene's.
    pub fn timestep(&self) -> f64 {
        self.dt
    }

    /// A worker with the default options on `scene`, started from [`worker_executable`].
    ///
    /// # Errors
    /// [`BackendError::MissingDependency`] when no worker executable is found, or what
    /// [`PyBulletBackend::new`] returns in the worker (Python, pybullet, scene errors);
    /// [`BackendError::Engine`] when the process cannot be started.
    pub fn new(scene: &CompiledScene) -> Result<PyBulletWorker, BackendError> {
        Self::with_options(scene, PyBulletOptions::default())
    }

    /// As [`new`](Self::new) with explicit options.
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn with_options(
        scene: &CompiledScene,
        options: PyBulletOptions,
    ) -> Result<PyBulletWorker, BackendError> {
        Self::spawn(&worker_executable()?, scene, options)
    }

    /// Starts `exe __rat-pybullet-worker` and builds the scene in it.
    ///
    /// # Errors
    /// [`BackendError::Engine`] when the process cannot be started or breaks the protocol; what
    /// the worker's [`PyBulletBackend::with_options`] returns.
    pub fn spawn(
        exe: &Path,
        scene: &CompiledScene,
        options: PyBulletOptions,
    ) -> Result<PyBulletWorker, BackendError> {
        let mut child = Command::new(exe)
            .arg(WORKER_ARG)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| BackendError::Engine {
                backend: BACKEND.into(),
                message: format!("cannot start the worker {}: {e}", exe.display()),
            })?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            let _ = child.kill();
            return Err(BackendError::Engine {
                backend: BACKEND.into(),
                message: "worker pipes missing".into(),
            });
        };
        let mut w = PyBulletWorker {
            uid: NEXT_UID.fetch_add(1, Ordering::Relaxed),
            child,
            writer: BufWriter::new(stdin),
            reader: BufReader::new(stdout),
            request: Out::default(),
            reply: Vec::new(),
            targets: [0.0; NUM_JOINTS],
            frame: SensorFrame::default(),
            dt: 0.0,
            graveyard: Arc::default(),
        };
        w.begin();
        w.request.u8(servo_code(options.servo));
        w.request.u32(options.solver_iterations);
        w.request.u8(u8::from(
            options.constraint_solver == ConstraintSolver::Dantzig,
        ));
        match options.contact_compliance {
            None => w.request.u8(0),
            Some(c) => {
                w.request.u8(1);
                w.request.f64(c.stiffness_n_per_m);
                w.request.f64(c.damping_ns_per_m);
            }
        }
        w.request.str(&scene.robot().to_toml());
        w.request.str(&scene.terrain().to_toml());
        w.request.str(&scene.env().to_toml());
        w.call(OP_INIT)?;
        w.dt = In(&w.reply).f64().map_err(protocol_error)?;
        Ok(w)
    }

    /// The worker's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    fn begin(&mut self) {
        self.request.0.clear();
        let dropped: Vec<u32> = match self.graveyard.lock() {
            Ok(mut g) => std::mem::take(&mut *g),
            Err(p) => std::mem::take(&mut *p.into_inner()),
        };
        self.request.u32(dropped.len() as u32);
        for d in dropped {
            self.request.u32(d);
        }
    }

    fn call(&mut self, op: u8) -> Result<(), BackendError> {
        let dead = |e: std::io::Error| BackendError::Engine {
            backend: BACKEND.into(),
            message: format!("the worker process is gone ({e})"),
        };
        write_frame(&mut self.writer, op, &self.request.0).map_err(dead)?;
        let status = read_frame(&mut self.reader, &mut self.reply).map_err(dead)?;
        if status == 0 {
            Ok(())
        } else {
            Err(In(&self.reply).error().map_err(protocol_error)?)
        }
    }

    fn call_frame(&mut self, op: u8) -> Result<(), BackendError> {
        self.call(op)?;
        self.frame = In(&self.reply).frame().map_err(protocol_error)?;
        Ok(())
    }
}

impl Drop for PyBulletWorker {
    fn drop(&mut self) {
        self.begin();
        let _ = self.call(OP_QUIT);
        let _ = self.child.wait();
    }
}

impl PhysicsBackend for PyBulletWorker {
    type Snapshot = PyBulletWorkerSnapshot;

    fn name(&self) -> &'static str {
        BACKEND
    }

    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError> {
        self.begin();
        let p = initial.body_position_m;
        let q = initial.body_orientation.quaternion();
        self.request.f64s(&[p.x, p.y, p.z, q.w, q.i, q.j, q.k]);
        self.request.f64s(&initial.joint_angles);
        self.request.f64s(&initial.joint_targets);
        self.targets = initial.joint_targets;
        self.call_frame(OP_RESET)
    }

    fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]) {
        self.targets = *targets;
    }

    fn step(&mut self) -> Result<(), BackendError> {
        self.begin();
        let t = self.targets;
        self.request.f64s(&t);
        self.call_frame(OP_STEP)
    }

    fn raw_step(&mut self) -> Result<(), BackendError> {
        self.begin();
        self.call(OP_RAW_STEP)
    }

    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        Ok(self.frame)
    }

    fn snapshot(&mut self) -> Result<PyBulletWorkerSnapshot, BackendError> {
        self.begin();
        self.call(OP_SNAPSHOT)?;
        let id = In(&self.reply).u32().map_err(protocol_error)?;
        Ok(PyBulletWorkerSnapshot {
            owner: self.uid,
            handle: Arc::new(WorkerHandle {
                id,
                graveyard: self.graveyard.clone(),
            }),
        })
    }

    fn restore(&mut self, snapshot: &PyBulletWorkerSnapshot) -> Result<(), BackendError> {
        if snapshot.owner != self.uid {
            return Err(BackendError::Snapshot {
                backend: BACKEND.into(),
                message: "the snapshot belongs to another PyBulletWorker".into(),
            });
        }
        self.begin();
        self.request.u32(snapshot.handle.id);
        self.call_frame(OP_RESTORE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_and_errors_round_trip() {
        let f = SensorFrame {
            sim_time_s: 1.25,
            imu_velocity_body: Vector3::new(0.1, -0.2, 0.3),
            imu_gyro_body: Vector3::new(1.0, 2.0, -3.0),
            orientation: UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
            imu_position_world: Vector3::new(0.5, 0.0, 0.064),
            joint_positions: std::array::from_fn(|j| j as f64 * 0.1),
            joint_velocities: std::array::from_fn(|j| -(j as f64)),
            joint_torques: std::array::from_fn(|j| j as f64 * 1e-3),
            foot_contacts: Some([true, false, false, true]),
        };
        let mut o = Out::default();
        o.frame(&f);
        assert_eq!(o.0.len(), 306);
        assert_eq!(In(&o.0).frame().unwrap(), f);
        let errors = [
            BackendError::Diverged {
                backend: "pybullet".into(),
                sim_time_s: 2.0,
                reason: DivergenceReason::OutOfBounds {
                    quantity: "x".into(),
                    value: 3.0,
                    limit: 1.0,
                },
            },
            BackendError::Diverged {
                backend: "pybullet".into(),
                sim_time_s: 2.0,
                reason: DivergenceReason::NonFinite {
                    quantity: "q".into(),
                },
            },
            BackendError::MissingDependency {
                backend: "pybullet".into(),
                what: "numpy".into(),
                install: "pip".into(),
            },
            BackendError::VersionMismatch {
                backend: "pybullet".into(),
                expected: "3.2.7".into(),
                found: "3.2.5".into(),
                install: "pip".into(),
            },
            BackendError::Build {
                backend: "pybullet".into(),
                message: "m".into(),
            },
            BackendError::Engine {
                backend: "pybullet".into(),
                message: "e".into(),
            },
            BackendError::Snapshot {
                backend: "pybullet".into(),
                message: "s".into(),
            },
        ];
        for e in errors {
            let mut o = Out::default();
            o.error(&e);
            assert_eq!(In(&o.0).error().unwrap(), e);
        }
        assert!(In(&[1, 2]).frame().is_err());
    }
}
