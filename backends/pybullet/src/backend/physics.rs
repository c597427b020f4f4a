//! `PhysicsBackend` for [`PyBulletBackend`].

use super::step::{check_finite, restore_state};
use super::{PyBulletBackend, PyBulletSnapshot, StateHandle, quat_to_pb};
use crate::client::engine_err;
use crate::python::BACKEND;
use crate::servo::ServoMode;
use pyo3::prelude::*;
use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::error::BackendError;
use rat_core::leg::NUM_JOINTS;
use rat_core::model::RobotModel;
use rat_core::nalgebra::{Isometry3, Vector3};
use std::sync::Arc;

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
            self.reset_passive(py).map_err(&err)?;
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
            self.command(py, self.model.options.servo)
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
        self.check_divergence()?;
        self.check_passive()
    }

    /// Bare `stepSimulation` through pyo3, nothing read back. The servos cannot run their Rust
    /// law between bare steps, so the first raw step after new targets (or any other call) sends
    /// one [`ServoMode::ImplicitPd`] command, which Bullet's motors then keep applying. The
    /// faithful twin's springs and tendons need their torques every step: there a raw step reads
    /// the joint states (not the base or the contacts) and sends the full command.
    fn raw_step(&mut self) -> Result<(), BackendError> {
        check_finite("joint targets", &self.st.targets)?;
        if self.faithful.is_some() {
            Python::attach(|py| -> PyResult<()> {
                self.read_joints(py)?;
                self.command(py, self.model.options.servo)?;
                self.client.fns.step.bind(py).call1((self.client.cid,))?;
                Ok(())
            })
            .map_err(engine_err("stepSimulation"))?;
            self.st.steps += 1;
            self.st.fresh = false;
            return Ok(());
        }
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
    /// The trunk from the base pose, the leg bodies from pybullet's link frames (forward
    /// kinematics of the current joint angles, which leaves the simulation as it is).
    ///
    /// # Errors
    /// [`BackendError::Engine`] for pybullet failures.
    fn body_poses(
        &mut self,
        model: &RobotModel,
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), BackendError> {
        self.read_body_poses(model, out)
    }

    /// `getContactPoints` of the robot: the points on the robot of its touching contacts.
    ///
    /// # Errors
    /// [`BackendError::Engine`] for pybullet failures.
    fn contact_points(&mut self, out: &mut Vec<Vector3<f64>>) -> Result<bool, BackendError> {
        self.read_contact_points(out)?;
        Ok(true)
    }
}
