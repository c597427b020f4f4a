//! The faithful twin's parts of a [`PyBulletBackend`] ([`crate::faithful`]): its passive joints
//! configured at build (no joint damping, default motor off, armature in the link inertia), and
//! per step the spring, damping and tendon torques from the joint states read back.

use super::PyBulletBackend;
use crate::client::{Client, engine_err, kwargs};
use crate::faithful::MAX_PASSIVE;
use crate::model::PyBulletModel;
use crate::python::BACKEND;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::Vector3;

/// pybullet's handles of the faithful twin's joints.
pub(crate) struct Handles {
    /// Joint indices of the passive joints, the model's order.
    pub(crate) ids: Vec<i32>,
    /// The same as a tuple, for `setJointMotorControlArray`.
    pub(crate) passive: Py<PyTuple>,
    /// The servo joints then the passive ones, for one `getJointStates`.
    pub(crate) all: Py<PyTuple>,
}

/// Configures the passive joints of `m` in a freshly loaded robot; `None` for the rigid twin.
pub(super) fn configure(
    py: Python<'_>,
    client: &Client,
    robot: i32,
    m: &PyBulletModel,
    passive_ids: &[i32],
    servo_ids: &[i32; NUM_JOINTS],
) -> Result<Option<Handles>, BackendError> {
    let Some(f) = &m.faithful else {
        return Ok(None);
    };
    for (p, &link) in f.passive.iter().zip(passive_ids) {
        client.call_kw(
            py,
            "changeDynamics",
            (robot, link),
            &kwargs!(py; "jointDamping" => 0.0, "maxJointVelocity" => 1000.0)?,
        )?;
        // Bullet has no armature: add it to the child link's inertia about the joint axis.
        let info = client.call_kw(py, "getDynamicsInfo", (robot, link), &kwargs!(py;)?)?;
        let diag: [f64; 3] = info
            .get_item(2)
            .and_then(|v| v.extract())
            .map_err(engine_err("getDynamicsInfo"))?;
        let orn: [f64; 4] = info
            .get_item(4)
            .and_then(|v| v.extract())
            .map_err(engine_err("getDynamicsInfo"))?;
        let axis = super::quat_from_pb(orn) * Vector3::y();
        if (axis - Vector3::y()).norm() > 1e-9 {
            return Err(BackendError::Build {
                backend: BACKEND.into(),
                message: format!(
                    "passive joint {}: the link's principal frame does not keep +y",
                    p.name
                ),
            });
        }
        client.call_kw(
            py,
            "changeDynamics",
            (robot, link),
            &kwargs!(py; "localInertiaDiagonal" => [diag[0], diag[1] + p.armature, diag[2]])?,
        )?;
    }
    let passive = PyTuple::new(py, passive_ids).map_err(engine_err("joint tuple"))?;
    // The default velocity motor would hold every passive joint: switch it off.
    let zeros = vec![0.0; passive_ids.len()];
    client.call_kw(
        py,
        "setJointMotorControlArray",
        (robot, &passive, client.c.velocity_control),
        &kwargs!(py; "targetVelocities" => zeros.clone(), "forces" => zeros)?,
    )?;
    let all: Vec<i32> = servo_ids.iter().chain(passive_ids).copied().collect();
    let all = PyTuple::new(py, all).map_err(engine_err("joint tuple"))?;
    Ok(Some(Handles {
        ids: passive_ids.to_vec(),
        passive: passive.unbind(),
        all: all.unbind(),
    }))
}

impl PyBulletBackend {
    /// The tendon and passive-joint torques of the coming step from the joint states read after
    /// the last one (nothing for the rigid twin).
    pub(super) fn faithful_forces(&mut self) {
        let Some(f) = &self.model.faithful else {
            return;
        };
        let st = &mut self.st;
        let mut knee = [0.0; MAX_PASSIVE];
        st.tendon_reel_nm = [0.0; NUM_JOINTS];
        for t in &f.tendons {
            let [m2, m2dot, _] = st.joints[t.reel_joint];
            let [theta, thetadot, _] = st.passive[t.knee];
            let force = t.force(m2, m2dot, theta, thetadot);
            st.tendon_reel_nm[t.reel_joint] += force.reel_nm;
            knee[t.knee] += force.knee_nm;
        }
        st.reaction_nm = [0.0; NUM_JOINTS];
        for (k, p) in f.passive.iter().enumerate() {
            let [q, qdot, _] = st.passive[k];
            st.passive_torque[k] = p.torque_nm(q, qdot, knee[k], self.dt);
            if let Some(j) = p.parent_servo {
                st.reaction_nm[j] -= st.passive_torque[k];
            }
        }
    }

    /// Sends the passive joints' torques ([`faithful_forces`](Self::faithful_forces)).
    pub(super) fn command_passive(&self, py: Python<'_>) -> PyResult<()> {
        let Some(h) = &self.faithful else {
            return Ok(());
        };
        let c = &self.client;
        let t = PyTuple::new(py, &self.st.passive_torque[..h.ids.len()])?;
        c.fns.set_joint_motor_control_array.bind(py).call1((
            self.robot,
            h.passive.bind(py),
            c.c.torque_control,
            &t,
            &t,
            &t,
            &t,
            &t,
            c.cid,
        ))?;
        Ok(())
    }

    /// Reads the servo joints' states (and the passive joints', in one call).
    pub(super) fn read_joints(&mut self, py: Python<'_>) -> PyResult<()> {
        let c = &self.client;
        match &self.faithful {
            None => c.joint_states(py, self.robot, self.joints.bind(py), &mut self.st.joints),
            Some(h) => {
                let mut all = [[0.0; 3]; NUM_JOINTS + MAX_PASSIVE];
                let n = NUM_JOINTS + h.ids.len();
                c.joint_states(py, self.robot, h.all.bind(py), &mut all[..n])?;
                self.st.joints.copy_from_slice(&all[..NUM_JOINTS]);
                self.st.passive[..h.ids.len()].copy_from_slice(&all[NUM_JOINTS..n]);
                Ok(())
            }
        }
    }

    /// Puts every passive joint at its start angle, at rest.
    pub(super) fn reset_passive(&self, py: Python<'_>) -> PyResult<()> {
        let (Some(h), Some(f)) = (&self.faithful, &self.model.faithful) else {
            return Ok(());
        };
        let c = &self.client;
        for (p, &id) in f.passive.iter().zip(&h.ids) {
            c.fns
                .reset_joint_state
                .bind(py)
                .call1((self.robot, id, p.start_rad, 0.0, c.cid))?;
        }
        Ok(())
    }

    /// A passive joint faster than [`MAX_JOINT_SPEED_RADPS`](super::MAX_JOINT_SPEED_RADPS) or
    /// not finite is a divergence.
    pub(super) fn check_passive(&self) -> Result<(), BackendError> {
        let n = self.faithful.as_ref().map_or(0, |h| h.ids.len());
        let fastest = self.st.passive[..n]
            .iter()
            .map(|s| s[1])
            .fold(0.0f64, |m, v| {
                if v.is_finite() {
                    m.max(v.abs())
                } else {
                    f64::NAN
                }
            });
        if fastest.is_nan() || self.st.passive[..n].iter().any(|s| !s[0].is_finite()) {
            return Err(BackendError::Diverged {
                backend: BACKEND.into(),
                sim_time_s: self.st.frame.sim_time_s,
                reason: DivergenceReason::NonFinite {
                    quantity: "passive joint state".into(),
                },
            });
        }
        if fastest > super::MAX_JOINT_SPEED_RADPS {
            return Err(BackendError::Diverged {
                backend: BACKEND.into(),
                sim_time_s: self.st.frame.sim_time_s,
                reason: DivergenceReason::OutOfBounds {
                    quantity: "passive joint speed (rad/s)".into(),
                    value: fastest,
                    limit: super::MAX_JOINT_SPEED_RADPS,
                },
            });
        }
        Ok(())
    }

    /// The passive joints' states `(q, qdot, applied torque)` after the last step or reset, the
    /// model's order (empty for the rigid twin).
    pub fn passive_states(&self) -> &[[f64; 3]] {
        let n = self.faithful.as_ref().map_or(0, |h| h.ids.len());
        &self.st.passive[..n]
    }

    /// pybullet's joint indices of the passive joints, the model's order.
    pub fn passive_indices(&self) -> &[i32] {
        self.faithful.as_ref().map_or(&[], |h| &h.ids)
    }
}
