//! The in-process backend: one pybullet DIRECT client in this process's embedded Python.
//!
//! - `mod.rs`: the backend, its constructors and accessors;
//! - `options.rs`: [`PyBulletOptions`] and its parts;
//! - `build.rs`: a [`PyBulletModel`] built in a fresh client (terrain, robot, dynamics);
//! - `step.rs`: servo commands, state read-back, divergence checks;
//! - `physics.rs`: the `PhysicsBackend` implementation.

mod build;
mod faithful;
mod options;
mod physics;
mod step;

pub(crate) use build::configure_engine;
pub use options::{ConstraintSolver, ContactCompliance, PyBulletOptions};
pub(crate) use step::{BodyLink, body_links};

use crate::client::{Client, engine_err};
use crate::faithful::MAX_PASSIVE;
use crate::model::PyBulletModel;
use crate::python;
use crate::servo::JointServo;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use rat_core::backend::SensorFrame;
use rat_core::error::BackendError;
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex};

/// A contact counts as a foot touch when its signed distance is at most this (m). Bullet keeps
/// manifold points up to its contact-breaking threshold; only touching ones count.
pub const CONTACT_DISTANCE_M: f64 = 1e-4;
/// Body speeds above this (m/s) are a divergence: the 0.34 kg robot walks at 0.1-0.3 m/s.
pub const MAX_BODY_SPEED_MPS: f64 = 50.0;
/// Joint speeds above this (rad/s) are a divergence (the servos peak at ~20 rad/s).
pub const MAX_JOINT_SPEED_RADPS: f64 = 500.0;

static NEXT_UID: AtomicU64 = AtomicU64::new(1);

/// The Rust-side dynamic state that pybullet's `saveState` does not hold.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Dynamic {
    steps: u64,
    targets: [f64; NUM_JOINTS],
    /// `(q, qdot, applied motor torque)` per joint, as read after the last step.
    joints: [[f64; 3]; NUM_JOINTS],
    /// `(q, qdot, applied torque)` per passive joint (the first `n` of the faithful twin's).
    passive: [[f64; 3]; MAX_PASSIVE],
    /// Torques applied on the passive joints for the last step (N m).
    passive_torque: [f64; MAX_PASSIVE],
    /// The tendons' torques on the servo joints for the last step (N m; zero but on reels).
    tendon_reel_nm: [f64; NUM_JOINTS],
    /// Reactions of the passive joints' torques on the servo joints of their parents (N m).
    reaction_nm: [f64; NUM_JOINTS],
    /// Joint velocities before the last step, for the armature torque.
    previous_qdot: [f64; NUM_JOINTS],
    /// Servo actuator torques of the last step (N m).
    actuator: [f64; NUM_JOINTS],
    frame: SensorFrame,
    /// `joints` and `frame` describe the current engine state.
    fresh: bool,
    /// The motors hold `targets` with the implicit PD (sent by `raw_step`).
    holding: bool,
}

/// A state of a [`PyBulletBackend`]: a pybullet `saveState` plus the Rust-side state. Cloning is
/// cheap; the pybullet state is removed (`removeState`) when the last clone is dropped.
#[derive(Debug, Clone)]
pub struct PyBulletSnapshot {
    owner: u64,
    state: Arc<StateHandle>,
    dynamic: Dynamic,
}

#[derive(Debug)]
struct StateHandle {
    id: i32,
    graveyard: Arc<Mutex<Vec<i32>>>,
}

impl Drop for StateHandle {
    fn drop(&mut self) {
        // No Python here: the owning backend removes it before its next save or restore (if it
        // is gone, its client and every state went with it).
        if let Ok(mut g) = self.graveyard.lock() {
            g.push(self.id);
        }
    }
}

/// PyBullet 3.2.7 running the rat twin on one terrain in this process (DIRECT mode, its own
/// physics client).
///
/// PyBullet never releases the GIL, so backends in one process step one at a time (each call is
/// correct from any thread); use [`PyBulletWorker`](crate::PyBulletWorker) for parallel
/// environments.
pub struct PyBulletBackend {
    model: Arc<PyBulletModel>,
    uid: u64,
    client: Client,
    robot: i32,
    num_links: i32,
    joint_ids: [i32; NUM_JOINTS],
    joints: Py<PyTuple>,
    foot_links: [i32; 4],
    /// The faithful twin's joints in pybullet (`None` for the rigid twin).
    faithful: Option<faithful::Handles>,
    implicit_gains: Py<PyTuple>,
    forces: Py<PyTuple>,
    zeros: Py<PyTuple>,
    /// Physics timestep (s): the scene's, through the model.
    dt: f64,
    /// IMU site in the trunk frame (m).
    imu: Vector3<f64>,
    /// Base inertial frame (pybullet's base frame) in the trunk frame.
    com_position: Vector3<f64>,
    com_rotation: UnitQuaternion<f64>,
    rest_state: i32,
    graveyard: Arc<Mutex<Vec<i32>>>,
    st: Dynamic,
}

impl std::fmt::Debug for PyBulletBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PyBulletBackend")
            .field("client", &self.client.cid)
            .field("robot", &self.robot)
            .field("options", &self.model.options)
            .field("steps", &self.st.steps)
            .finish_non_exhaustive()
    }
}

fn quat_to_pb(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

fn quat_from_pb(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(q[3], q[0], q[1], q[2]))
}

impl PyBulletBackend {
    /// The shipped servo mode and solver settings on `scene`.
    ///
    /// # Errors
    /// [`BackendError::MissingDependency`] / [`BackendError::VersionMismatch`] when the venv,
    /// numpy or pybullet 3.2.7 is missing; [`BackendError::Build`] when the scene cannot be built
    /// (frictions Bullet cannot combine as the spec says); [`BackendError::Engine`] for pybullet
    /// failures.
    pub fn new(scene: &CompiledScene) -> Result<PyBulletBackend, BackendError> {
        Self::with_options(scene, PyBulletOptions::default())
    }

    /// As [`new`](Self::new) with explicit options: [`PyBulletModel::compile`], then
    /// [`from_model`](Self::from_model).
    ///
    /// # Errors
    /// As [`new`](Self::new); also [`BackendError::Invalid`] for an option out of its range.
    pub fn with_options(
        scene: &CompiledScene,
        options: PyBulletOptions,
    ) -> Result<PyBulletBackend, BackendError> {
        Self::from_model(Arc::new(PyBulletModel::compile(scene, options)?))
    }

    /// Builds a compiled model in a fresh pybullet client of this process.
    ///
    /// # Errors
    /// [`BackendError::MissingDependency`] / [`BackendError::VersionMismatch`] when Python or
    /// pybullet is missing; [`BackendError::Build`] when pybullet loads something else than the
    /// model (a joint missing, another trunk mass); [`BackendError::Engine`] for pybullet failures.
    pub fn from_model(model: Arc<PyBulletModel>) -> Result<PyBulletBackend, BackendError> {
        python::ensure()?;
        Python::attach(|py| Self::build(py, model))
    }

    /// The compiled model this simulation runs.
    pub fn model(&self) -> &Arc<PyBulletModel> {
        &self.model
    }

    /// The options this backend was built with.
    pub fn options(&self) -> PyBulletOptions {
        self.model.options
    }

    /// pybullet's physics client id of this backend.
    pub fn client_id(&self) -> i32 {
        self.client.cid
    }

    /// pybullet's body id of the robot.
    pub fn robot_body(&self) -> i32 {
        self.robot
    }

    /// pybullet's joint indices of the eight servo joints, crate-wide order.
    pub fn joint_indices(&self) -> [i32; NUM_JOINTS] {
        self.joint_ids
    }

    /// The servo model of each joint (crate-wide order).
    pub fn servos(&self) -> &[JointServo; NUM_JOINTS] {
        &self.model.servos
    }

    /// Pose of pybullet's base frame (the trunk's inertial frame) in the trunk frame: position (m)
    /// and rotation.
    pub fn base_inertial_frame(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        (self.com_position, self.com_rotation)
    }

    /// Runs `f` with this backend's pybullet module and client id, for diagnostics and tools
    /// (`f` must pass the client id to every call).
    ///
    /// # Errors
    /// What `f` returns, or [`BackendError`] if Python is unavailable.
    pub fn with_pybullet<R>(
        &self,
        f: impl for<'py> FnOnce(Python<'py>, &Bound<'py, PyModule>, i32) -> R,
    ) -> Result<R, BackendError> {
        python::with_python(|py| f(py, self.client.module.bind(py), self.client.cid))
    }

    fn drain_graveyard(&self, py: Python<'_>) -> Result<(), BackendError> {
        let dead: Vec<i32> = match self.graveyard.lock() {
            Ok(mut g) => std::mem::take(&mut *g),
            Err(p) => std::mem::take(&mut *p.into_inner()),
        };
        for id in dead {
            self.client
                .fns
                .remove_state
                .bind(py)
                .call1((id, self.client.cid))
                .map_err(engine_err("removeState"))?;
        }
        Ok(())
    }
}
