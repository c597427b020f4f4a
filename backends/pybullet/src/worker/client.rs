//! [`PyBulletWorker`]: the parent's side of the protocol.

use super::codec::{In, Out, protocol_error, read_frame, write_frame};
use super::deadline::{Deadline, INIT_TIMEOUT_S, Timed, reply_timeout_from_env};
use super::{
    OP_BODY_POSES, OP_CONTACT_POINTS, OP_INIT, OP_QUIT, OP_RAW_STEP, OP_RESET, OP_RESTORE,
    OP_SNAPSHOT, OP_STEP, WORKER_ARG, worker_executable,
};
use crate::backend::PyBulletOptions;
use crate::model::PyBulletModel;
use crate::python::BACKEND;
use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::error::BackendError;
use rat_core::leg::NUM_JOINTS;
use rat_core::model::RobotModel;
use rat_core::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use std::io::{BufReader, BufWriter};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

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

/// A [`PyBulletBackend`](crate::PyBulletBackend) in a worker process of its own, behind the same [`PhysicsBackend`]
/// trait. `set_joint_targets` only buffers, `step` sends the targets and receives the new sensor
/// frame in one round trip, `sensors` returns that frame.
///
/// Each instance owns one worker process; a thread owning an instance steps in parallel with the
/// other threads' workers.
///
/// # A worker that fails
/// Every reply is awaited at most [`reply_timeout`](Self::reply_timeout) (default
/// [`DEFAULT_REPLY_TIMEOUT_S`](super::DEFAULT_REPLY_TIMEOUT_S), `$RAT_PYBULLET_WORKER_TIMEOUT_S`;
/// the `INIT` reply at least [`INIT_TIMEOUT_S`](super::INIT_TIMEOUT_S)), and a frame longer than
/// [`MAX_FRAME_BYTES`](super::MAX_FRAME_BYTES) is garbage. A worker that died (killed, exited),
/// gave no reply in time, or garbled the pipe is killed, and this call and every later one fail
/// with [`BackendError::Engine`] saying which (with its pid); the owner (the trainer, the job
/// runner) adds which environment and episode it was.
pub struct PyBulletWorker {
    uid: u64,
    child: Child,
    writer: BufWriter<Timed<ChildStdin>>,
    reader: BufReader<Timed<ChildStdout>>,
    reply_timeout: Duration,
    /// Why the worker is unusable, once it is.
    broken: Option<String>,
    request: Out,
    reply: Vec<u8>,
    targets: [f64; NUM_JOINTS],
    frame: SensorFrame,
    graveyard: Arc<Mutex<Vec<u32>>>,
}

impl std::fmt::Debug for PyBulletWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PyBulletWorker")
            .field("pid", &self.child.id())
            .finish_non_exhaustive()
    }
}

impl PyBulletWorker {
    /// A worker with the default options on `scene`, started from [`worker_executable`].
    ///
    /// # Errors
    /// [`BackendError::MissingDependency`] when no worker executable is found, or what
    /// [`PyBulletModel::compile`] returns here and
    /// [`PyBulletBackend::from_model`](crate::PyBulletBackend::from_model) in the worker (Python,
    /// pybullet errors); [`BackendError::Engine`] when the process cannot be started.
    pub fn new(scene: &CompiledScene) -> Result<PyBulletWorker, BackendError> {
        Self::with_options(scene, PyBulletOptions::default())
    }

    /// As [`new`](Self::new) with explicit options.
    ///
    /// # Errors
    /// As [`new`](Self::new); [`BackendError::Invalid`] for an option out of its range.
    pub fn with_options(
        scene: &CompiledScene,
        options: PyBulletOptions,
    ) -> Result<PyBulletWorker, BackendError> {
        Self::from_model(&PyBulletModel::compile(scene, options)?)
    }

    /// A worker building a compiled model, started from [`worker_executable`].
    ///
    /// # Errors
    /// As [`new`](Self::new), without the compile errors.
    pub fn from_model(model: &PyBulletModel) -> Result<PyBulletWorker, BackendError> {
        Self::spawn_model(&worker_executable()?, model)
    }

    /// Starts `exe __rat-pybullet-worker` and builds the scene in it.
    ///
    /// # Errors
    /// As [`spawn_model`](Self::spawn_model), and [`PyBulletModel::compile`]'s errors.
    pub fn spawn(
        exe: &Path,
        scene: &CompiledScene,
        options: PyBulletOptions,
    ) -> Result<PyBulletWorker, BackendError> {
        Self::spawn_model(exe, &PyBulletModel::compile(scene, options)?)
    }

    /// Starts `exe __rat-pybullet-worker` and sends it `model` to build.
    ///
    /// # Errors
    /// [`BackendError::Engine`] when the process cannot be started or breaks the protocol; what
    /// the worker's [`PyBulletBackend::from_model`](crate::PyBulletBackend::from_model) returns.
    pub fn spawn_model(exe: &Path, model: &PyBulletModel) -> Result<PyBulletWorker, BackendError> {
        let reply_timeout = reply_timeout_from_env()?;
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
            writer: BufWriter::new(Timed::new(stdin)),
            reader: BufReader::new(Timed::new(stdout)),
            reply_timeout,
            broken: None,
            request: Out::default(),
            reply: Vec::new(),
            targets: [0.0; NUM_JOINTS],
            frame: SensorFrame::default(),
            graveyard: Arc::default(),
        };
        w.begin();
        w.request.model(model);
        let init = w.reply_timeout.max(Duration::from_secs_f64(INIT_TIMEOUT_S));
        w.call_within(OP_INIT, init)?;
        Ok(w)
    }

    /// The worker's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The bound on one reply of the worker (after `INIT`).
    pub fn reply_timeout(&self) -> Duration {
        self.reply_timeout
    }

    /// Sets the bound on one reply of the worker.
    pub fn set_reply_timeout(&mut self, timeout: Duration) {
        self.reply_timeout = timeout;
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
        self.call_within(op, self.reply_timeout)
    }

    /// Sends the request and awaits the reply for at most `timeout`; a worker that fails is
    /// killed and marked broken (see the type's docs).
    fn call_within(&mut self, op: u8, timeout: Duration) -> Result<(), BackendError> {
        if let Some(why) = &self.broken {
            return Err(self.error(why.clone()));
        }
        let deadline = Deadline(Instant::now() + timeout);
        self.writer.get_mut().deadline = deadline;
        self.reader.get_mut().deadline = deadline;
        let status = match write_frame(&mut self.writer, op, &self.request.0)
            .and_then(|()| read_frame(&mut self.reader, &mut self.reply))
        {
            Ok(status) => status,
            Err(e) => {
                let why = match e.kind() {
                    std::io::ErrorKind::TimedOut => format!(
                        "the worker process gave no reply in {:.1} s (a healthy one answers in milliseconds; ${} sets the bound), so it was killed",
                        timeout.as_secs_f64(),
                        super::TIMEOUT_ENV
                    ),
                    std::io::ErrorKind::InvalidData => {
                        format!("the worker process garbled the pipe ({e}), so it was killed")
                    }
                    _ => format!(
                        "the worker process is gone ({}the pipe: {e})",
                        self.exit_status()
                    ),
                };
                return Err(self.fail(why));
            }
        };
        if status == 0 {
            Ok(())
        } else if status == 1 {
            In(&self.reply)
                .error()
                .map_or_else(|m| Err(self.fail(format!("worker protocol: {m}"))), Err)
        } else {
            Err(self.fail(format!(
                "the worker process garbled the pipe (reply status {status}), so it was killed"
            )))
        }
    }

    /// How the worker process ended, if it has (`"it ended with exit status: 3; "`), for the
    /// message.
    fn exit_status(&mut self) -> String {
        // A killed or exited worker has closed the pipe already; give it a moment to be reaped.
        for _ in 0..50 {
            if let Ok(Some(status)) = self.child.try_wait() {
                return format!("it ended with {status}; ");
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        String::new()
    }

    /// Kills the worker, marks it broken with `why`, and returns the error.
    fn fail(&mut self, why: String) -> BackendError {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.broken = Some(why.clone());
        self.error(why)
    }

    fn error(&self, why: String) -> BackendError {
        BackendError::Engine {
            backend: BACKEND.into(),
            message: format!("{why} (worker pid {})", self.child.id()),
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
        if self.broken.is_none() {
            self.begin();
            // A worker that does not acknowledge QUIT in time is killed (by `fail`).
            let quit = self.reply_timeout.min(Duration::from_secs(10));
            let _ = self.call_within(OP_QUIT, quit);
        }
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

    /// The worker's own bodies' poses (the in-process backend's `getLinkStates`), not kinematics.
    fn body_poses(
        &mut self,
        model: &RobotModel,
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), BackendError> {
        let links = crate::backend::body_links(model)?;
        self.begin();
        self.request.u32(links.len() as u32);
        for l in &links {
            let (kind, i) = match *l {
                crate::backend::BodyLink::Servo(j) => (0, j),
                crate::backend::BodyLink::Passive(p) => (1, p),
            };
            self.request.u8(kind);
            self.request.u32(i as u32);
        }
        self.call(OP_BODY_POSES)?;
        let mut r = In(&self.reply);
        let n = r.u32().map_err(protocol_error)? as usize;
        if n != links.len() + 1 {
            return Err(protocol_error(format!(
                "{n} poses for {} bodies",
                links.len() + 1
            )));
        }
        out.clear();
        for _ in 0..n {
            let v = r.f64s::<7>().map_err(protocol_error)?;
            out.push(Isometry3::from_parts(
                Translation3::new(v[0], v[1], v[2]),
                UnitQuaternion::new_unchecked(Quaternion::new(v[3], v[4], v[5], v[6])),
            ));
        }
        Ok(())
    }

    /// The worker's robot-terrain contact points.
    fn contact_points(&mut self, out: &mut Vec<Vector3<f64>>) -> Result<bool, BackendError> {
        self.begin();
        self.call(OP_CONTACT_POINTS)?;
        let mut r = In(&self.reply);
        let n = r.u32().map_err(protocol_error)? as usize;
        out.clear();
        for _ in 0..n {
            let v = r.f64s::<3>().map_err(protocol_error)?;
            out.push(Vector3::new(v[0], v[1], v[2]));
        }
        Ok(true)
    }
}
