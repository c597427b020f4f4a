//! Servo commands, state read-back and divergence checks of a [`PyBulletBackend`].

use super::{
    CONTACT_DISTANCE_M, MAX_BODY_SPEED_MPS, MAX_JOINT_SPEED_RADPS, PyBulletBackend, quat_from_pb,
};
use crate::client::{Client, engine_err, vec3, vec4};
use crate::python::BACKEND;
use crate::servo::ServoMode;
use crate::stdio::with_c_stdout_on_stderr;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use rat_core::backend::SensorFrame;
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::leg::NUM_JOINTS;
use rat_core::model::RobotModel;
use rat_core::nalgebra::{Isometry3, Translation3, Vector3};

impl PyBulletBackend {
    /// Sends the servo command of `mode` for the coming step.
    pub(super) fn command(&mut self, py: Python<'_>, mode: ServoMode) -> PyResult<()> {
        self.faithful_forces();
        let faithful = self.model.faithful.is_some();
        let c = &self.client;
        let joints = self.joints.bind(py);
        let st = &mut self.st;
        st.previous_qdot = std::array::from_fn(|j| st.joints[j][1]);
        st.holding = mode == ServoMode::ImplicitPd;
        match mode {
            ServoMode::Emulated => {
                let mut v = [0.0; NUM_JOINTS];
                let mut q = [0.0; NUM_JOINTS];
                let mut force = [0.0; NUM_JOINTS];
                for j in 0..NUM_JOINTS {
                    let [qj, vj, _] = st.joints[j];
                    let servo = &self.model.servos[j];
                    let cmd = if faithful {
                        let external = st.tendon_reel_nm[j] + st.reaction_nm[j];
                        force[j] = servo.torque_limit + st.reaction_nm[j].abs();
                        servo.emulate_with(st.targets[j], qj, vj, self.dt, external)
                    } else {
                        servo.emulate(st.targets[j], qj, vj, self.dt)
                    };
                    v[j] = cmd.velocity;
                    q[j] = qj;
                    st.actuator[j] = cmd.torque;
                }
                let forces = if faithful {
                    PyTuple::new(py, force)?
                } else {
                    self.forces.bind(py).clone()
                };
                let zeros = self.zeros.bind(py);
                let ones = PyTuple::new(py, [1.0f64; NUM_JOINTS])?;
                c.fns.set_joint_motor_control_array.bind(py).call1((
                    self.robot,
                    joints,
                    c.c.position_control,
                    PyTuple::new(py, q)?,
                    PyTuple::new(py, v)?,
                    forces,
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
                    let (applied, actuator) =
                        self.model.servos[j].explicit_torque(st.targets[j], qj, vj);
                    *t = applied + st.tendon_reel_nm[j];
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
        self.command_passive(py)
    }

    /// Reads joints, base and contacts into the cached frame.
    pub(super) fn read_state(&mut self, py: Python<'_>, after_step: bool) -> PyResult<()> {
        self.read_joints(py)?;
        let c = &self.client;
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
            match self.model.options.servo {
                ServoMode::ExplicitTorque => {}
                ServoMode::Emulated | ServoMode::ImplicitPd => {
                    for j in 0..NUM_JOINTS {
                        let armature = self.model.servos[j].armature
                            * (st.joints[j][1] - st.previous_qdot[j])
                            / self.dt;
                        // The reel's tendon torque is in the emulation, not in Bullet's motor.
                        st.actuator[j] = st.joints[j][2] + armature - st.tendon_reel_nm[j];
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

    pub(super) fn check_divergence(&self) -> Result<(), BackendError> {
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

    pub(super) fn ensure_fresh(&mut self, py: Python<'_>) -> Result<(), BackendError> {
        if !self.st.fresh {
            self.read_state(py, false)
                .map_err(engine_err("reading the state"))?;
        }
        Ok(())
    }
}

impl PyBulletBackend {
    /// Every body frame's world pose, the trunk first, in the order of `model.bodies`: the trunk's
    /// from the base's inertial frame (as the sensors), each leg body's from
    /// `getLinkState(..., computeForwardKinematics=1)`'s URDF link frame (items 4 and 5), which sits
    /// on the body's joint like the model's frame.
    pub(super) fn read_body_poses(
        &mut self,
        model: &RobotModel,
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), BackendError> {
        let links = body_links(model)?;
        self.read_link_poses(&links, out)
    }

    /// The trunk's pose, then the world pose of the child link of each of `links` (one
    /// `getLinkStates` call).
    pub(crate) fn read_link_poses(
        &mut self,
        links: &[BodyLink],
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), BackendError> {
        let err = engine_err("getLinkStates");
        Python::attach(|py| -> Result<(), BackendError> {
            self.ensure_fresh(py)?;
            out.clear();
            let frame = self.st.frame;
            let trunk = frame.imu_position_world - frame.orientation * self.imu;
            out.push(Isometry3::from_parts(
                Translation3::from(trunk),
                frame.orientation,
            ));
            let passive = self.passive_indices().to_vec();
            let ids = links
                .iter()
                .map(|l| match *l {
                    BodyLink::Servo(j) => self.joint_ids.get(j).copied(),
                    BodyLink::Passive(p) => passive.get(p).copied(),
                })
                .collect::<Option<Vec<i32>>>()
                .ok_or_else(|| BackendError::Engine {
                    backend: BACKEND.into(),
                    message: "a body's joint is not in this simulation".into(),
                })?;
            if ids.is_empty() {
                return Ok(());
            }
            // One call for every link (pybullet's getLinkStates).
            let kw = crate::client::kwargs!(py; "computeForwardKinematics" => 1)?;
            let states = self
                .client
                .call_kw(py, "getLinkStates", (self.robot, ids), &kw)?;
            for state in states.try_iter().map_err(&err)? {
                let state = state
                    .map_err(&err)?
                    .cast_into::<PyTuple>()
                    .map_err(|e| err(e.into()))?;
                let pos = state
                    .get_borrowed_item(4)
                    .and_then(|v| vec3(&v))
                    .map_err(&err)?;
                let orn = state
                    .get_borrowed_item(5)
                    .and_then(|v| vec4(&v))
                    .map_err(&err)?;
                out.push(Isometry3::from_parts(
                    Translation3::from(Vector3::from(pos)),
                    quat_from_pb(orn),
                ));
            }
            Ok(())
        })
    }

    /// The robot's points (`positionOnA`) of its touching contacts (distance at most
    /// [`CONTACT_DISTANCE_M`]) with the terrain.
    pub(crate) fn read_contact_points(
        &mut self,
        out: &mut Vec<Vector3<f64>>,
    ) -> Result<(), BackendError> {
        let err = engine_err("getContactPoints");
        out.clear();
        Python::attach(|py| -> Result<(), BackendError> {
            let c = &self.client;
            let contacts = c
                .fns
                .get_contact_points
                .bind(py)
                .call1((self.robot, -1, -2, -2, c.cid))
                .map_err(&err)?;
            if let Ok(list) = contacts.cast::<PyTuple>() {
                for p in list.iter() {
                    let p = p.cast_into::<PyTuple>().map_err(|e| err(e.into()))?;
                    let distance: f64 = p
                        .get_borrowed_item(8)
                        .and_then(|v| v.extract())
                        .map_err(&err)?;
                    if distance <= CONTACT_DISTANCE_M {
                        let on_robot = p
                            .get_borrowed_item(5)
                            .and_then(|v| vec3(&v))
                            .map_err(&err)?;
                        out.push(Vector3::from(on_robot));
                    }
                }
            }
            Ok(())
        })
    }
}

/// `restoreState(stateId=id, physicsClientId=cid)` (its second positional argument is a file name).
pub(super) fn restore_state(py: Python<'_>, c: &Client, id: i32) -> PyResult<()> {
    let kw = pyo3::types::PyDict::new(py);
    kw.set_item("stateId", id)?;
    kw.set_item("physicsClientId", c.cid)?;
    with_c_stdout_on_stderr(|| c.fns.restore_state.bind(py).call((), Some(&kw))).map(|_| ())
}

pub(super) fn check_finite(what: &str, values: &[f64]) -> Result<(), BackendError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(BackendError::Engine {
            backend: BACKEND.into(),
            message: format!("{what}[{i}] = {} is not finite", values[i]),
        }),
    }
}

/// The joint a body (other than the trunk) hangs from: a servo joint (crate-wide index) or a
/// passive joint (index into `RobotModel::passive_joints`). What a worker process needs to report
/// poses without the robot model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BodyLink {
    /// Servo joint `j`.
    Servo(usize),
    /// Passive joint `p`.
    Passive(usize),
}

/// The [`BodyLink`] of every body of `model` after the trunk, in body order.
///
/// # Errors
/// [`BackendError::Engine`] for a body without a joint to its parent.
pub(crate) fn body_links(model: &RobotModel) -> Result<Vec<BodyLink>, BackendError> {
    (1..model.bodies.len())
        .map(|b| {
            let servo = model.joints.iter().position(|jm| jm.child == b);
            let passive = model.passive_joints.iter().position(|p| p.child == b);
            match (servo, passive) {
                (Some(j), _) => Ok(BodyLink::Servo(j)),
                (None, Some(p)) => Ok(BodyLink::Passive(p)),
                (None, None) => Err(BackendError::Engine {
                    backend: BACKEND.into(),
                    message: format!(
                        "body {} has no joint to its parent in this simulation",
                        model.bodies[b].name
                    ),
                }),
            }
        })
        .collect()
}
