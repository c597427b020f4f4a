//! The in-process backend: one pybullet DIRECT client in this process's embedded Python.

use crate::client::{Client, engine_err, kwargs, vec3, vec4};
use crate::friction::{self, BulletFriction};
use crate::python::{self, BACKEND};
use crate::servo::{JointServo, ServoMode};
use crate::stdio::with_c_stdout_on_stderr;
use crate::urdf;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::leg::{Leg, NUM_JOINTS};
use rat_core::model::RobotModel;
use rat_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use rat_core::spec::{Friction, TerrainShape};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// A compliant (spring-damper) contact for the robot's links, Bullet's `contactStiffness` and
/// `contactDamping`, instead of its default rigid contact. Not part of the robot spec: the spec
/// has no contact compliance, so the default is Bullet's own (rigid) contact; this exists to
/// measure how much of the difference to MuJoCo's soft contacts comes from compliance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactCompliance {
    /// Contact stiffness (N/m).
    pub stiffness_n_per_m: f64,
    /// Contact damping (N s/m).
    pub damping_ns_per_m: f64,
}

/// Bullet's constraint solver (`setPhysicsEngineParameter(constraintSolverType=...)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ConstraintSolver {
    /// Sequential impulse (projected Gauss-Seidel), Bullet's default.
    #[default]
    SequentialImpulse,
    /// Dantzig's pivoting LCP solver (exact for the constraint set, slower).
    Dantzig,
}

impl ConstraintSolver {
    /// `"si"` or `"dantzig"`.
    pub fn name(self) -> &'static str {
        match self {
            ConstraintSolver::SequentialImpulse => "si",
            ConstraintSolver::Dantzig => "dantzig",
        }
    }
}

impl std::str::FromStr for ConstraintSolver {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "si" => Ok(ConstraintSolver::SequentialImpulse),
            "dantzig" => Ok(ConstraintSolver::Dantzig),
            _ => Err(format!(
                "unknown constraint solver `{s}`; use si or dantzig"
            )),
        }
    }
}

/// Options of a [`PyBulletBackend`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PyBulletOptions {
    /// How the spec's servos run in Bullet (default [`ServoMode::Emulated`]).
    pub servo: ServoMode,
    /// Compliant robot contacts (default `None`: Bullet's rigid contacts).
    pub contact_compliance: Option<ContactCompliance>,
    /// Bullet's constraint solver (default [`ConstraintSolver::Dantzig`]: sequential impulse does
    /// not converge on gram-scale links against the 0.3 kg trunk; see the crate docs).
    pub constraint_solver: ConstraintSolver,
    /// Bullet's constraint-solver iterations per step (default 200; pybullet's own default, 50, leaves the gram-scale legs' motors unconverged in stance: see the crate docs).
    pub solver_iterations: u32,
}

impl Default for PyBulletOptions {
    fn default() -> Self {
        PyBulletOptions {
            servo: ServoMode::default(),
            contact_compliance: None,
            constraint_solver: ConstraintSolver::Dantzig,
            solver_iterations: 200,
        }
    }
}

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
    uid: u64,
    client: Client,
    robot: i32,
    num_links: i32,
    joint_ids: [i32; NUM_JOINTS],
    joints: Py<PyTuple>,
    foot_links: [i32; 4],
    options: PyBulletOptions,
    servos: [JointServo; NUM_JOINTS],
    implicit_gains: Py<PyTuple>,
    forces: Py<PyTuple>,
    zeros: Py<PyTuple>,
    dt: f64,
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
            .field("options", &self.options)
            .field("steps", &self.st.steps)
            .finish_non_exhaustive()
    }
}

fn build_err(message: impl Into<String>) -> BackendError {
    BackendError::Build {
        backend: BACKEND.into(),
        message: message.into(),
    }
}

fn quat_to_pb(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

fn quat_from_pb(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(q[3], q[0], q[1], q[2]))
}

impl PyBulletBackend {
    /// Physics timestep of the simulation (s): the scene's.
    pub fn timestep(&self) -> f64 {
        self.dt
    }

    /// The shipped servo mode and solver settings on `scene`.
    ///
    /// # Errors
    /// [`BackendError::MissingDependency`] / [`BackendError::VersionMismatch`] when the venv,
    /// numpy or pybullet 3.2.7 is missing; [`BackendError::Build`] when the scene cannot be built
    /// (invalid spec, frictions Bullet cannot combine as the spec says); [`BackendError::Engine`]
    /// for pybullet failures.
    pub fn new(scene: &CompiledScene) -> Result<PyBulletBackend, BackendError> {
        Self::with_options(scene, PyBulletOptions::default())
    }

    /// As [`new`](Self::new) with explicit options.
    ///
    /// # Errors
    /// As [`new`](Self::new); also [`BackendError::Build`] for zero solver iterations.
    pub fn with_options(
        scene: &CompiledScene,
        options: PyBulletOptions,
    ) -> Result<PyBulletBackend, BackendError> {
        python::ensure()?;
        if options.solver_iterations == 0 {
            return Err(build_err("solver_iterations must be at least 1"));
        }
        if let Some(c) = options.contact_compliance
            && !(c.stiffness_n_per_m.is_finite()
                && c.stiffness_n_per_m > 0.0
                && c.damping_ns_per_m.is_finite()
                && c.damping_ns_per_m >= 0.0)
        {
            return Err(build_err(format!(
                "contact compliance {c:?}: stiffness must be positive, damping non-negative, both finite"
            )));
        }
        Python::attach(|py| Self::build(py, scene, scene.model(), options))
    }

    fn build(
        py: Python<'_>,
        scene: &CompiledScene,
        model: &RobotModel,
        options: PyBulletOptions,
    ) -> Result<PyBulletBackend, BackendError> {
        let client = Client::connect(py)?;
        let dt = model.timestep_s;
        configure_engine(py, &client, dt, &options)?;
        client.call_kw(
            py,
            "setGravity",
            (0.0, 0.0, -model.gravity_mps2),
            &kwargs!(py;)?,
        )?;

        // Friction classes: robot links (body, foot), terrain bodies (ground, obstacles).
        let mut robot_classes: Vec<Friction> = vec![];
        let class_of = |f: Friction, v: &mut Vec<Friction>| -> usize {
            v.iter().position(|x| *x == f).unwrap_or_else(|| {
                v.push(f);
                v.len() - 1
            })
        };
        let link_friction = |b: &rat_core::model::BodyModel| {
            b.geoms
                .iter()
                .find(|g| g.collide && g.foot.is_none())
                .map(|g| g.friction)
        };
        let body_class: Vec<Option<usize>> = model
            .bodies
            .iter()
            .map(|b| link_friction(b).map(|f| class_of(f, &mut robot_classes)))
            .collect();
        let foot_class: Vec<usize> = model
            .feet
            .iter()
            .map(|f| {
                class_of(
                    model.bodies[f.body].geoms[f.geom].friction,
                    &mut robot_classes,
                )
            })
            .collect();
        let terrain = scene.terrain();
        let mut terrain_frictions = vec![terrain.friction];
        terrain_frictions.extend(
            terrain
                .obstacles
                .iter()
                .map(|o| o.friction_or(terrain.friction)),
        );
        let plan = friction::plan(&robot_classes, &terrain_frictions)
            .map_err(|e| build_err(format!("terrain `{}`: {e}", terrain.name)))?;

        // Terrain: a plane at z = 0 and one static body per obstacle.
        let c = client.c;
        let set_friction = |body: i32, link: i32, f: &BulletFriction| -> Result<(), BackendError> {
            client.call_kw(
                py,
                "changeDynamics",
                (body, link),
                &kwargs!(py; "lateralFriction" => f.lateral, "spinningFriction" => f.spinning, "rollingFriction" => f.rolling, "restitution" => 0.0)?,
            )?;
            Ok(())
        };
        let plane_shape = client.call_kw(
            py,
            "createCollisionShape",
            (c.geom_plane,),
            &kwargs!(py; "planeNormal" => [0.0, 0.0, 1.0])?,
        )?;
        let plane: i32 = client
            .call_kw(
                py,
                "createMultiBody",
                (),
                &kwargs!(py; "baseMass" => 0.0, "baseCollisionShapeIndex" => plane_shape)?,
            )?
            .extract()
            .map_err(engine_err("createMultiBody"))?;
        set_friction(plane, -1, &plan.terrain[0])?;
        for (k, o) in terrain.obstacles.iter().enumerate() {
            let shape = match o.shape {
                TerrainShape::Box { half_extents_m } => client.call_kw(
                    py,
                    "createCollisionShape",
                    (c.geom_box,),
                    &kwargs!(py; "halfExtents" => half_extents_m)?,
                )?,
                TerrainShape::Cylinder {
                    radius_m,
                    half_length_m,
                } => client.call_kw(
                    py,
                    "createCollisionShape",
                    (c.geom_cylinder,),
                    &kwargs!(py; "radius" => radius_m, "height" => 2.0 * half_length_m)?,
                )?,
            };
            let q = UnitQuaternion::from_rotation_matrix(&o.rotation());
            let body: i32 = client
                .call_kw(
                    py,
                    "createMultiBody",
                    (),
                    &kwargs!(py; "baseMass" => 0.0, "baseCollisionShapeIndex" => shape, "basePosition" => o.position_m, "baseOrientation" => quat_to_pb(&q))?,
                )?
                .extract()
                .map_err(engine_err("createMultiBody"))?;
            set_friction(body, -1, &plan.terrain[k + 1])?;
        }

        // The robot.
        let text = urdf::robot_urdf(model)?;
        let robot = client.load_urdf_text(py, &text, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0])?;
        let n: i32 = client
            .call_kw(py, "getNumJoints", (robot,), &kwargs!(py;)?)?
            .extract()
            .map_err(engine_err("getNumJoints"))?;
        let mut names = std::collections::HashMap::new();
        for i in 0..n {
            let info = client.call_kw(py, "getJointInfo", (robot, i), &kwargs!(py;)?)?;
            let name: Vec<u8> = info
                .get_item(1)
                .and_then(|v| v.extract())
                .map_err(engine_err("getJointInfo"))?;
            names.insert(String::from_utf8_lossy(&name).into_owned(), i);
        }
        let index = |name: &str| {
            names
                .get(name)
                .copied()
                .ok_or_else(|| build_err(format!("the loaded URDF has no joint `{name}`")))
        };
        let joint_ids: Vec<i32> = model
            .joints
            .iter()
            .map(|j| index(&j.name))
            .collect::<Result<_, _>>()?;
        let mut foot_links = [0; 4];
        for leg in Leg::ALL {
            foot_links[leg.index()] = index(&format!("{}_fixed", urdf::foot_link_name(leg)))?;
        }
        // No base damping (MuJoCo has none), no joint damping (in the servo law), no speed cap.
        client.call_kw(
            py,
            "changeDynamics",
            (robot, -1),
            &kwargs!(py; "linearDamping" => 0.0, "angularDamping" => 0.0)?,
        )?;
        for (b, class) in body_class.iter().enumerate() {
            let link = if b == 0 {
                -1
            } else {
                joint_ids[model.bodies[b].joint.unwrap_or(0)]
            };
            if let Some(k) = class {
                set_friction(robot, link, &plan.robot[*k])?;
            }
        }
        for (leg, k) in foot_class.iter().enumerate() {
            set_friction(robot, foot_links[leg], &plan.robot[*k])?;
        }
        for &j in &joint_ids {
            client.call_kw(
                py,
                "changeDynamics",
                (robot, j),
                &kwargs!(py; "jointDamping" => 0.0, "maxJointVelocity" => 1000.0)?,
            )?;
        }
        if let Some(cc) = options.contact_compliance {
            for link in -1..n {
                client.call_kw(
                    py,
                    "changeDynamics",
                    (robot, link),
                    &kwargs!(py; "contactStiffness" => cc.stiffness_n_per_m, "contactDamping" => cc.damping_ns_per_m)?,
                )?;
            }
        }
        let servos: Vec<JointServo> = (0..NUM_JOINTS)
            .map(|j| {
                JointServo::of(model, j)
                    .ok_or_else(|| build_err(format!("the model has no servo joint {j}")))
            })
            .collect::<Result<_, _>>()?;
        let servos: [JointServo; NUM_JOINTS] = std::array::from_fn(|j| servos[j]);
        let joints = PyTuple::new(py, &joint_ids).map_err(engine_err("joint tuple"))?;
        if options.servo == ServoMode::ExplicitTorque {
            for (j, &link) in joint_ids.iter().enumerate() {
                let info = client.call_kw(py, "getDynamicsInfo", (robot, link), &kwargs!(py;)?)?;
                let diag: [f64; 3] = info
                    .get_item(2)
                    .and_then(|v| v.extract())
                    .map_err(engine_err("getDynamicsInfo"))?;
                let orn: [f64; 4] = info
                    .get_item(4)
                    .and_then(|v| v.extract())
                    .map_err(engine_err("getDynamicsInfo"))?;
                let axis = quat_from_pb(orn) * Vector3::y();
                if (axis - Vector3::y()).norm() > 1e-9 {
                    return Err(build_err(format!(
                        "joint {}: the link's principal frame does not keep +y",
                        model.joints[j].name
                    )));
                }
                let boosted = [diag[0], diag[1] + servos[j].armature, diag[2]];
                client.call_kw(
                    py,
                    "changeDynamics",
                    (robot, link),
                    &kwargs!(py; "localInertiaDiagonal" => boosted)?,
                )?;
            }
            let zeros = [0.0; NUM_JOINTS];
            client.call_kw(
                py,
                "setJointMotorControlArray",
                (robot, &joints, c.velocity_control),
                &kwargs!(py; "targetVelocities" => zeros, "forces" => zeros)?,
            )?;
        }
        // pybullet's base frame is the base link's inertial frame: keep it to convert poses.
        let info = client.call_kw(py, "getDynamicsInfo", (robot, -1), &kwargs!(py;)?)?;
        let com_position: [f64; 3] = info
            .get_item(3)
            .and_then(|v| v.extract())
            .map_err(engine_err("getDynamicsInfo"))?;
        let com_orn: [f64; 4] = info
            .get_item(4)
            .and_then(|v| v.extract())
            .map_err(engine_err("getDynamicsInfo"))?;
        let mass: f64 = info
            .get_item(0)
            .and_then(|v| v.extract())
            .map_err(engine_err("getDynamicsInfo"))?;
        if (mass - model.bodies[0].mass_kg).abs() > 1e-9 {
            return Err(build_err(format!(
                "pybullet loaded a trunk of {mass} kg, the model has {} kg",
                model.bodies[0].mass_kg
            )));
        }
        let rest_state: i32 = client
            .fns
            .save_state
            .bind(py)
            .call1((client.cid,))
            .and_then(|v| v.extract())
            .map_err(engine_err("saveState"))?;
        let gains: (Vec<f64>, Vec<f64>) = servos.iter().map(|s| s.implicit_gains(dt)).unzip();
        let implicit_gains = PyTuple::new(
            py,
            [PyTuple::new(py, gains.0), PyTuple::new(py, gains.1)]
                .into_iter()
                .collect::<PyResult<Vec<_>>>()
                .map_err(engine_err("gains"))?,
        )
        .map_err(engine_err("gains"))?;
        let forces = PyTuple::new(py, servos.iter().map(|s| s.torque_limit))
            .map_err(engine_err("forces"))?;
        let zeros = PyTuple::new(py, [0.0f64; NUM_JOINTS]).map_err(engine_err("zeros"))?;
        Ok(PyBulletBackend {
            uid: NEXT_UID.fetch_add(1, Ordering::Relaxed),
            client,
            robot,
            num_links: n,
            joint_ids: std::array::from_fn(|j| joint_ids[j]),
            joints: joints.unbind(),
            foot_links,
            options,
            servos,
            implicit_gains: implicit_gains.unbind(),
            forces: forces.unbind(),
            zeros: zeros.unbind(),
            dt,
            imu: model.imu_position,
            com_position: Vector3::from(com_position),
            com_rotation: quat_from_pb(com_orn),
            rest_state,
            graveyard: Arc::default(),
            st: Dynamic {
                steps: 0,
                targets: [0.0; NUM_JOINTS],
                joints: [[0.0; 3]; NUM_JOINTS],
                previous_qdot: [0.0; NUM_JOINTS],
                actuator: [0.0; NUM_JOINTS],
                frame: SensorFrame::default(),
                fresh: false,
                holding: false,
            },
        })
    }

    /// The options this backend was built with.
    pub fn options(&self) -> PyBulletOptions {
        self.options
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
        &self.servos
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

    /// Sends the servo command of `mode` for the coming step.
    fn command(&mut self, py: Python<'_>, mode: ServoMode) -> PyResult<()> {
        let c = &self.client;
        let joints = self.joints.bind(py);
        let st = &mut self.st;
        st.previous_qdot = std::array::from_fn(|j| st.joints[j][1]);
        st.holding = mode == ServoMode::ImplicitPd;
        match mode {
            ServoMode::Emulated => {
                let mut v = [0.0; NUM_JOINTS];
                let mut q = [0.0; NUM_JOINTS];
                for j in 0..NUM_JOINTS {
                    let [qj, vj, _] = st.joints[j];
                    let cmd = self.servos[j].emulate(st.targets[j], qj, vj, self.dt);
                    v[j] = cmd.velocity;
                    q[j] = qj;
                    st.actuator[j] = cmd.torque;
                }
                let zeros = self.zeros.bind(py);
                let ones = PyTuple::new(py, [1.0f64; NUM_JOINTS])?;
                c.fns.set_joint_motor_control_array.bind(py).call1((
                    self.robot,
                    joints,
                    c.c.position_control,
                    PyTuple::new(py, q)?,
                    PyTuple::new(py, v)?,
                    self.forces.bind(py),
                    zeros,
                    ones,
                    c.cid,
                ))?;
            }
            ServoMode::ImplicitPd => {
                let gains = self.implicit_gains.bind(py);
                c.fns.set_joint_motor_control_array.bind(py).call1((
                    self.robot,
                    joints,
                    c.c.position_control,
                    PyTuple::new(py, st.targets)?,
                    self.zeros.bind(py),
                    self.forces.bind(py),
                    gains.get_borrowed_item(0)?,
                    gains.get_borrowed_item(1)?,
                    c.cid,
                ))?;
            }
            ServoMode::ExplicitTorque => {
                let mut tau = [0.0; NUM_JOINTS];
                for (j, t) in tau.iter_mut().enumerate() {
                    let [qj, vj, _] = st.joints[j];
                    let (applied, actuator) = self.servos[j].explicit_torque(st.targets[j], qj, vj);
                    *t = applied;
                    st.actuator[j] = actuator;
                }
                let t = PyTuple::new(py, tau)?;
                c.fns.set_joint_motor_control_array.bind(py).call1((
                    self.robot,
                    joints,
                    c.c.torque_control,
                    &t,
                    &t,
                    &t,
                    &t,
                    &t,
                    c.cid,
                ))?;
            }
        }
        Ok(())
    }

    /// Reads joints, base and contacts into the cached frame.
    fn read_state(&mut self, py: Python<'_>, after_step: bool) -> PyResult<()> {
        let c = &self.client;
        c.joint_states(py, self.robot, self.joints.bind(py), &mut self.st.joints)?;
        let pose = c.fns.get_base_pose.bind(py).call1((self.robot, c.cid))?;
        let pose = pose.cast::<PyTuple>()?;
        let com_world = Vector3::from(vec3(&*pose.get_borrowed_item(0)?)?);
        let com_orn = quat_from_pb(vec4(&*pose.get_borrowed_item(1)?)?);
        let vel = c
            .fns
            .get_base_velocity
            .bind(py)
            .call1((self.robot, c.cid))?;
        let vel = vel.cast::<PyTuple>()?;
        let v_com = Vector3::from(vec3(&*vel.get_borrowed_item(0)?)?);
        let omega = Vector3::from(vec3(&*vel.get_borrowed_item(1)?)?);
        let contacts = c
            .fns
            .get_contact_points
            .bind(py)
            .call1((self.robot, -1, -2, -2, c.cid))?;
        let mut feet = [false; 4];
        if let Ok(list) = contacts.cast::<PyTuple>() {
            for p in list.iter() {
                let p = p.cast_into::<PyTuple>()?;
                let link_a: i32 = p.get_borrowed_item(3)?.extract()?;
                if let Some(leg) = self.foot_links.iter().position(|l| *l == link_a) {
                    let distance: f64 = p.get_borrowed_item(8)?.extract()?;
                    let normal: f64 = p.get_borrowed_item(9)?.extract()?;
                    feet[leg] |= distance <= CONTACT_DISTANCE_M || normal > 0.0;
                }
            }
        }
        let orientation = com_orn * self.com_rotation.inverse();
        let trunk = com_world - orientation * self.com_position;
        let imu_world = trunk + orientation * self.imu;
        let v_imu = v_com + omega.cross(&(imu_world - com_world));
        let st = &mut self.st;
        if after_step {
            match self.options.servo {
                ServoMode::ExplicitTorque => {}
                ServoMode::Emulated | ServoMode::ImplicitPd => {
                    for j in 0..NUM_JOINTS {
                        let armature = self.servos[j].armature
                            * (st.joints[j][1] - st.previous_qdot[j])
                            / self.dt;
                        st.actuator[j] = st.joints[j][2] + armature;
                    }
                }
            }
        }
        st.frame = SensorFrame {
            sim_time_s: st.steps as f64 * self.dt,
            imu_velocity_body: orientation.inverse() * v_imu,
            imu_gyro_body: orientation.inverse() * omega,
            orientation,
            imu_position_world: imu_world,
            joint_positions: std::array::from_fn(|j| st.joints[j][0]),
            joint_velocities: std::array::from_fn(|j| st.joints[j][1]),
            joint_torques: st.actuator,
            foot_contacts: Some(feet),
        };
        st.fresh = true;
        Ok(())
    }

    fn check_divergence(&self) -> Result<(), BackendError> {
        let f = &self.st.frame;
        let diverged = |reason| {
            Err(BackendError::Diverged {
                backend: BACKEND.into(),
                sim_time_s: f.sim_time_s,
                reason,
            })
        };
        if let Some(reason) = f.non_finite() {
            return diverged(reason);
        }
        let speed = f.imu_velocity_body.norm();
        if speed > MAX_BODY_SPEED_MPS {
            return diverged(DivergenceReason::OutOfBounds {
                quantity: "body speed (m/s)".into(),
                value: speed,
                limit: MAX_BODY_SPEED_MPS,
            });
        }
        let joint = f
            .joint_velocities
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        if joint > MAX_JOINT_SPEED_RADPS {
            return diverged(DivergenceReason::OutOfBounds {
                quantity: "joint speed (rad/s)".into(),
                value: joint,
                limit: MAX_JOINT_SPEED_RADPS,
            });
        }
        Ok(())
    }

    fn ensure_fresh(&mut self, py: Python<'_>) -> Result<(), BackendError> {
        if !self.st.fresh {
            self.read_state(py, false)
                .map_err(engine_err("reading the state"))?;
        }
        Ok(())
    }
}

/// `restoreState(stateId=id, physicsClientId=cid)` (its second positional argument is a file name).
fn restore_state(py: Python<'_>, c: &Client, id: i32) -> PyResult<()> {
    let kw = pyo3::types::PyDict::new(py);
    kw.set_item("stateId", id)?;
    kw.set_item("physicsClientId", c.cid)?;
    with_c_stdout_on_stderr(|| c.fns.restore_state.bind(py).call((), Some(&kw))).map(|_| ())
}

fn check_finite(what: &str, values: &[f64]) -> Result<(), BackendError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(BackendError::Engine {
            backend: BACKEND.into(),
            message: format!("{what}[{i}] = {} is not finite", values[i]),
        }),
    }
}

impl PhysicsBackend for PyBulletBackend {
    type Snapshot = PyBulletSnapshot;

    fn name(&self) -> &'static str {
        BACKEND
    }

    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError> {
        check_finite("initial body position", initial.body_position_m.as_slice())?;
        check_finite(
            "initial body orientation",
            initial.body_orientation.coords.as_slice(),
        )?;
        check_finite("initial joint angles", &initial.joint_angles)?;
        check_finite("initial joint targets", &initial.joint_targets)?;
        let com_orn = initial.body_orientation * self.com_rotation;
        let com_pos = initial.body_position_m + initial.body_orientation * self.com_position;
        Python::attach(|py| -> Result<(), BackendError> {
            self.drain_graveyard(py)?;
            let c = &self.client;
            // Back to the state right after building: no contact manifolds or warm-start data
            // from an earlier episode, so every episode starts like a fresh backend's.
            restore_state(py, c, self.rest_state).map_err(engine_err("restoreState"))?;
            let err = engine_err("resetting the robot");
            c.fns
                .reset_base_pose
                .bind(py)
                .call1((
                    self.robot,
                    com_pos.as_slice().to_vec(),
                    quat_to_pb(&com_orn).to_vec(),
                    c.cid,
                ))
                .map_err(&err)?;
            c.fns
                .reset_base_velocity
                .bind(py)
                .call1((self.robot, [0.0; 3], [0.0; 3], c.cid))
                .map_err(&err)?;
            // restoreState does not remove contact manifolds created after the saved state: a
            // robot reset to where it stood would warm-start from the old contact impulses.
            // Re-adding every robot collider (same filter group and mask as the URDF loader's
            // defaults for dynamic links) drops its broadphase pairs and their manifolds.
            for link in -1..self.num_links {
                c.fns
                    .set_collision_filter
                    .bind(py)
                    .call1((self.robot, link, 1, -1, c.cid))
                    .map_err(&err)?;
            }
            let joints = self.joints.bind(py);
            for (j, q) in initial.joint_angles.iter().enumerate() {
                let link = joints.get_borrowed_item(j).map_err(&err)?;
                c.fns
                    .reset_joint_state
                    .bind(py)
                    .call1((self.robot, link, *q, 0.0, c.cid))
                    .map_err(&err)?;
            }
            self.st.steps = 0;
            self.st.holding = false;
            self.st.targets = initial.joint_targets;
            self.st.actuator = [0.0; NUM_JOINTS];
            self.read_state(py, false)
                .map_err(engine_err("reading the state"))?;
            self.st.previous_qdot = self.st.frame.joint_velocities;
            Ok(())
        })
    }

    fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]) {
        if *targets != self.st.targets {
            self.st.holding = false;
        }
        self.st.targets = *targets;
    }

    fn step(&mut self) -> Result<(), BackendError> {
        check_finite("joint targets", &self.st.targets)?;
        Python::attach(|py| -> Result<(), BackendError> {
            self.ensure_fresh(py)?;
            self.command(py, self.options.servo)
                .map_err(engine_err("setJointMotorControlArray"))?;
            self.client
                .fns
                .step
                .bind(py)
                .call1((self.client.cid,))
                .map_err(engine_err("stepSimulation"))?;
            self.st.steps += 1;
            self.read_state(py, true)
                .map_err(engine_err("reading the state"))
        })?;
        self.check_divergence()
    }

    /// Bare `stepSimulation` through pyo3, nothing read back. The servos cannot run their Rust
    /// law between bare steps, so the first raw step after new targets (or any other call) sends
    /// one [`ServoMode::ImplicitPd`] command, which Bullet's motors then keep applying.
    fn raw_step(&mut self) -> Result<(), BackendError> {
        check_finite("joint targets", &self.st.targets)?;
        Python::attach(|py| -> PyResult<()> {
            if !self.st.holding {
                self.command(py, ServoMode::ImplicitPd)?;
            }
            self.client
                .fns
                .step
                .bind(py)
                .call1((self.client.cid,))
                .map(|_| ())
        })
        .map_err(engine_err("stepSimulation"))?;
        self.st.steps += 1;
        self.st.fresh = false;
        Ok(())
    }

    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        if !self.st.fresh {
            Python::attach(|py| self.ensure_fresh(py))?;
        }
        Ok(self.st.frame)
    }

    fn snapshot(&mut self) -> Result<PyBulletSnapshot, BackendError> {
        Python::attach(|py| -> Result<PyBulletSnapshot, BackendError> {
            self.drain_graveyard(py)?;
            self.ensure_fresh(py)?;
            let id: i32 = self
                .client
                .fns
                .save_state
                .bind(py)
                .call1((self.client.cid,))
                .and_then(|v| v.extract())
                .map_err(|e| BackendError::Snapshot {
                    backend: BACKEND.into(),
                    message: format!("saveState: {e}"),
                })?;
            Ok(PyBulletSnapshot {
                owner: self.uid,
                state: Arc::new(StateHandle {
                    id,
                    graveyard: self.graveyard.clone(),
                }),
                dynamic: self.st,
            })
        })
    }

    fn restore(&mut self, snapshot: &PyBulletSnapshot) -> Result<(), BackendError> {
        if snapshot.owner != self.uid {
            return Err(BackendError::Snapshot {
                backend: BACKEND.into(),
                message: "the snapshot was taken from another PyBulletBackend (pybullet states belong to one client)".into(),
            });
        }
        Python::attach(|py| -> Result<(), BackendError> {
            self.drain_graveyard(py)?;
            let c = &self.client;
            restore_state(py, c, snapshot.state.id).map_err(|e| BackendError::Snapshot {
                backend: BACKEND.into(),
                message: format!("restoreState: {e}"),
            })?;
            Ok(())
        })?;
        self.st = snapshot.dynamic;
        self.st.holding = false;
        Ok(())
    }
}

/// Sets the timestep and the constraint solver of `options` on a fresh client (shared by the robot
/// backend and the canonical scenes, so both run the same solver).
pub(crate) fn configure_engine(
    py: Python<'_>,
    client: &Client,
    dt: f64,
    options: &PyBulletOptions,
) -> Result<(), BackendError> {
    client.call_kw(
        py,
        "setPhysicsEngineParameter",
        (),
        &kwargs!(py;
            "fixedTimeStep" => dt,
            "numSubSteps" => 0,
            "numSolverIterations" => options.solver_iterations,
            "deterministicOverlappingPairs" => 1,
        )?,
    )?;
    if options.constraint_solver == ConstraintSolver::Dantzig {
        let dantzig: i32 = client
            .module
            .bind(py)
            .getattr("CONSTRAINT_SOLVER_LCP_DANTZIG")
            .and_then(|v| v.extract())
            .map_err(engine_err("constants"))?;
        client.call_kw(
            py,
            "setPhysicsEngineParameter",
            (),
            &kwargs!(py; "constraintSolverType" => dantzig)?,
        )?;
    }
    Ok(())
}
