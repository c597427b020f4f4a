//! [`MujocoBackend`]: one `mjData` over a shared [`MujocoModel`].

use crate::NAME;
use crate::guard::{self, MjFatal, ffi, guarded};
use crate::model::MujocoModel;
use mujoco_rs::mujoco_c::{mjData, mjModel, mjtState, mjtWarning};
use mujoco_rs::prelude::{MjData, MjModel};
use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::leg::NUM_JOINTS;
use rat_core::model::RobotModel;
use rat_core::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use std::sync::Arc;

/// The state MuJoCo integrates: time, `qpos`, `qvel`, actuator activations, warm start, controls,
/// applied forces, mocap and plugin state.
const STATE: u32 = mjtState::mjSTATE_INTEGRATION as u32;

/// MuJoCo warnings that mean the simulation can no longer be trusted, with what they mean.
const DIVERGENCE_WARNINGS: [(mjtWarning, &str); 6] = [
    (
        mjtWarning::mjWARN_BADQPOS,
        "bad qpos: NaN, Inf or huge position, MuJoCo reset the data",
    ),
    (
        mjtWarning::mjWARN_BADQVEL,
        "bad qvel: NaN, Inf or huge velocity, MuJoCo reset the data",
    ),
    (
        mjtWarning::mjWARN_BADQACC,
        "bad qacc: NaN, Inf or huge acceleration, MuJoCo reset the data",
    ),
    (
        mjtWarning::mjWARN_CONTACTFULL,
        "contact buffer full: contacts were dropped",
    ),
    (
        mjtWarning::mjWARN_CNSTRFULL,
        "constraint buffer full: constraints were dropped",
    ),
    (
        mjtWarning::mjWARN_BADCTRL,
        "bad ctrl: a NaN, Inf or huge servo target, MuJoCo zeroed the controls",
    ),
];

/// A captured simulation state (`mjSTATE_INTEGRATION`), restorable into any backend built from the
/// same model text.
#[derive(Debug, Clone, PartialEq)]
pub struct MujocoSnapshot {
    state: Box<[f64]>,
    fingerprint: u64,
}

impl MujocoSnapshot {
    /// The raw MuJoCo state vector (its first element is the simulated time in s).
    pub fn state(&self) -> &[f64] {
        &self.state
    }
}

/// MuJoCo running one robot on one terrain: one `mjData` over a shared, read-only model.
///
/// `Send`: each backend can live on its own thread while all share one [`MujocoModel`].
///
/// Sensor readings are derived from the free joint's `qpos`/`qvel` after each step, so they
/// describe the post-step state without another `mj_forward` (MuJoCo's `sensordata` after
/// `mj_step` still describes the state before integration): the IMU velocity and gyro are what
/// MuJoCo's `velocimeter` and `gyro` at the IMU site measure, the orientation and position what
/// `framequat` and `framepos` report. Joint torques are the actuator forces of the last step (N m)
/// and foot contacts the terrain contacts of the last step (found at its start).
pub struct MujocoBackend {
    model: Arc<MujocoModel>,
    data: MjData<Arc<MjModel>>,
    /// Simulated time after the last successful step or reset (s), to detect MuJoCo's auto-reset.
    time: f64,
}

impl std::fmt::Debug for MujocoBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MujocoBackend")
            .field("time", &self.time)
            .field("fingerprint", &self.model.fingerprint())
            .finish()
    }
}

fn engine_err(e: MjFatal) -> BackendError {
    BackendError::Engine {
        backend: NAME.to_string(),
        message: e.0,
    }
}

fn diverged(sim_time_s: f64, reason: DivergenceReason) -> BackendError {
    BackendError::Diverged {
        backend: NAME.to_string(),
        sim_time_s,
        reason,
    }
}

impl MujocoBackend {
    /// Compiles `scene` into its own model and makes one simulation of it. To run many
    /// simulations of one scene, build a [`MujocoModel`] once and use [`from_model`](Self::from_model).
    ///
    /// # Errors
    /// As [`MujocoModel::new`] and [`from_model`](Self::from_model).
    pub fn new(scene: &CompiledScene) -> Result<MujocoBackend, BackendError> {
        MujocoBackend::from_model(Arc::new(MujocoModel::new(scene)?))
    }

    /// A simulation (a fresh `mjData`) of a shared model. Costs one `mjData` allocation, no
    /// compilation.
    ///
    /// # Errors
    /// [`BackendError::Engine`] if MuJoCo cannot allocate the data.
    pub fn from_model(model: Arc<MujocoModel>) -> Result<MujocoBackend, BackendError> {
        guard::install();
        let data = MjData::try_new(model.mj().clone()).map_err(|e| BackendError::Engine {
            backend: NAME.to_string(),
            message: format!("cannot allocate mjData: {e}"),
        })?;
        let mut b = MujocoBackend {
            model,
            data,
            time: 0.0,
        };
        b.forward()?;
        Ok(b)
    }

    /// The shared model.
    pub fn model(&self) -> &Arc<MujocoModel> {
        &self.model
    }

    /// The MuJoCo data, read-only (e.g. `sensordata`, contacts).
    pub fn data(&self) -> &MjData<Arc<MjModel>> {
        &self.data
    }

    /// The MuJoCo data, writable, for diagnostics and experiments (perturbing the state, applying
    /// forces). Writing invalid values is caught by the next [`step`](PhysicsBackend::step) as a
    /// divergence. mujoco-rs's own methods on it (`step`, `forward`, ...) bypass this crate's
    /// error guard: a fatal MuJoCo error inside them ends the process, as MuJoCo's default does;
    /// use this backend's methods for anything that can fail.
    pub fn data_mut(&mut self) -> &mut MjData<Arc<MjModel>> {
        &mut self.data
    }

    fn ptrs(&mut self) -> (*const mjModel, *mut mjData) {
        let m: *const mjModel = self.model.mj().ffi();
        // SAFETY: the pointer is only handed to MuJoCo, which owns the data's layout.
        let d: *mut mjData = unsafe { self.data.ffi_mut() };
        (m, d)
    }

    /// Resets the data after a fatal error (its arena markers are stale) and returns the error.
    fn recover(&mut self, e: MjFatal) -> BackendError {
        let (m, d) = self.ptrs();
        // SAFETY: valid model and data pointers; a second failure leaves the data as it is.
        let _ = guarded(|| unsafe { ffi::mj_resetData(m, d) });
        self.time = 0.0;
        engine_err(e)
    }

    /// Recomputes everything that depends on the state (kinematics, contacts, actuator forces,
    /// `sensordata`) with `mj_forward`, without advancing time.
    ///
    /// # Errors
    /// [`BackendError::Engine`] if MuJoCo raises an error (the data is then reset).
    pub fn forward(&mut self) -> Result<(), BackendError> {
        let (m, d) = self.ptrs();
        // SAFETY: valid model and data pointers; errors unwind into the guard.
        guarded(|| unsafe { ffi::mj_forward(m, d) }).map_err(|e| self.recover(e))
    }

    /// The post-step checks: MuJoCo's instability warnings, its auto-reset, non-finite state.
    #[inline]
    fn check(&mut self) -> Result<(), BackendError> {
        let warnings = &self.data.ffi().warning;
        if DIVERGENCE_WARNINGS
            .iter()
            .any(|(w, _)| warnings[*w as usize].number != 0)
        {
            return Err(self.warning_divergence());
        }
        let t = self.data.time();
        let dt = self.model.dt();
        if t < self.time + 0.5 * dt {
            let err = diverged(
                t,
                DivergenceReason::EngineWarning {
                    message: format!(
                        "MuJoCo reset the simulation: time went from {} s to {t} s",
                        self.time
                    ),
                },
            );
            self.time = t;
            return Err(err);
        }
        self.time = t;
        let q = self.data.qpos();
        let v = self.data.qvel();
        // NaN and Inf propagate through a sum, so one pass per vector finds them.
        if !q.iter().sum::<f64>().is_finite() {
            return Err(diverged(
                t,
                DivergenceReason::NonFinite {
                    quantity: "qpos".into(),
                },
            ));
        }
        if !v.iter().sum::<f64>().is_finite() {
            return Err(diverged(
                t,
                DivergenceReason::NonFinite {
                    quantity: "qvel".into(),
                },
            ));
        }
        Ok(())
    }

    #[cold]
    fn warning_divergence(&mut self) -> BackendError {
        let t = self.data.time();
        let mut parts = vec![];
        // SAFETY: plain integer statistics; cleared so that the next divergence is seen too
        // (MuJoCo's auto-reset zeroes the counters and then sets the one that fired to 1).
        let warnings = unsafe { &mut self.data.ffi_mut().warning };
        for (w, meaning) in DIVERGENCE_WARNINGS {
            let s = &mut warnings[w as usize];
            if s.number != 0 {
                parts.push(format!("{meaning} (MuJoCo {w:?}, info {})", s.lastinfo));
                s.number = 0;
            }
        }
        let logged = guard::take_warnings();
        if !logged.is_empty() {
            parts.push(format!("MuJoCo said: {}", logged.join(" | ")));
        }
        self.time = t;
        diverged(
            t,
            DivergenceReason::EngineWarning {
                message: parts.join("; "),
            },
        )
    }

    #[inline]
    fn raw(&mut self) -> Result<(), BackendError> {
        let (m, d) = self.ptrs();
        // SAFETY: valid model and data pointers; errors unwind into the guard.
        guarded(|| unsafe { ffi::mj_step(m, d) }).map_err(|e| self.recover(e))
    }

    /// What MuJoCo's own sensors at the IMU site read, from `sensordata`: `(framepos` (world, m),
    /// `framequat` (body to world), `velocimeter` (site frame, m/s), `gyro` (site frame, rad/s)`)`. After `mj_step` these describe the state *before* the step; call
    /// [`forward`](Self::forward) first to compare them with [`sensors`](PhysicsBackend::sensors).
    pub fn mjcf_imu(
        &self,
    ) -> (
        Vector3<f64>,
        UnitQuaternion<f64>,
        Vector3<f64>,
        Vector3<f64>,
    ) {
        let l = self.model.layout();
        let s = self.data.sensordata();
        let v3 = |a: usize| Vector3::new(s[a], s[a + 1], s[a + 2]);
        let q = &s[l.sensor_quat..l.sensor_quat + 4];
        (
            v3(l.sensor_pos),
            UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
            v3(l.sensor_vel),
            v3(l.sensor_gyro),
        )
    }

    /// The foot touch sensors' normal forces from `sensordata` (N), LF, RF, LH, RH (describing the
    /// state before the last step, as MuJoCo's sensors do).
    pub fn touch_forces(&self) -> [f64; 4] {
        let l = self.model.layout();
        let s = self.data.sensordata();
        l.sensor_touch.map(|a| s[a])
    }
}

fn check_initial(initial: &InitialState) -> Result<(), BackendError> {
    let bad = |what: &str| {
        Err(BackendError::Engine {
            backend: NAME.to_string(),
            message: format!("initial state: {what} is not finite"),
        })
    };
    if !initial.body_position_m.iter().all(|v| v.is_finite()) {
        return bad("body position");
    }
    if !initial
        .body_orientation
        .coords
        .iter()
        .all(|v| v.is_finite())
    {
        return bad("body orientation");
    }
    if !initial.joint_angles.iter().all(|v| v.is_finite()) {
        return bad("a joint angle");
    }
    if !initial.joint_targets.iter().all(|v| v.is_finite()) {
        return bad("a joint target");
    }
    Ok(())
}

impl PhysicsBackend for MujocoBackend {
    type Snapshot = MujocoSnapshot;

    fn name(&self) -> &'static str {
        NAME
    }

    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError> {
        check_initial(initial)?;
        let (m, d) = self.ptrs();
        // SAFETY: valid model and data pointers; errors unwind into the guard.
        guarded(|| unsafe { ffi::mj_resetData(m, d) }).map_err(|e| self.recover(e))?;
        let l = *self.model.layout();
        let q = self.data.qpos_mut();
        let p = initial.body_position_m;
        let r = initial.body_orientation;
        q[l.free_qpos..l.free_qpos + 7].copy_from_slice(&[p.x, p.y, p.z, r.w, r.i, r.j, r.k]);
        for j in 0..NUM_JOINTS {
            q[l.joint_qpos[j]] = initial.joint_angles[j];
        }
        for &(a, start) in &l.passive[..l.n_passive] {
            q[a] = start;
        }
        self.data.qvel_mut().fill(0.0);
        let c = self.data.ctrl_mut();
        for j in 0..NUM_JOINTS {
            c[l.actuator[j]] = initial.joint_targets[j];
        }
        guard::clear_warnings();
        self.time = 0.0;
        self.forward()
    }

    #[inline]
    fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]) {
        let a = self.model.layout().actuator;
        let c = self.data.ctrl_mut();
        for j in 0..NUM_JOINTS {
            c[a[j]] = targets[j];
        }
    }

    #[inline]
    fn step(&mut self) -> Result<(), BackendError> {
        self.raw()?;
        self.check()
    }

    /// One `mj_step` (under the error guard, which costs nothing unless MuJoCo raises) with no
    /// divergence checks.
    #[inline]
    fn raw_step(&mut self) -> Result<(), BackendError> {
        self.raw()
    }

    #[inline]
    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        let l = self.model.layout();
        let q = self.data.qpos();
        let v = self.data.qvel();
        let (a, d) = (l.free_qpos, l.free_dof);
        let origin = Vector3::new(q[a], q[a + 1], q[a + 2]);
        let orientation = UnitQuaternion::from_quaternion(Quaternion::new(
            q[a + 3],
            q[a + 4],
            q[a + 5],
            q[a + 6],
        ));
        // Free joint: linear velocity of the body origin in the world, angular velocity in body axes.
        let v_origin = Vector3::new(v[d], v[d + 1], v[d + 2]);
        let gyro = Vector3::new(v[d + 3], v[d + 4], v[d + 5]);
        let r = l.imu_offset;
        let mut frame = SensorFrame {
            sim_time_s: self.data.time(),
            imu_velocity_body: orientation.inverse_transform_vector(&v_origin) + gyro.cross(&r),
            imu_gyro_body: gyro,
            orientation,
            imu_position_world: origin + orientation * r,
            ..SensorFrame::default()
        };
        let force = self.data.actuator_force();
        for j in 0..NUM_JOINTS {
            frame.joint_positions[j] = q[l.joint_qpos[j]];
            frame.joint_velocities[j] = v[l.joint_dof[j]];
            frame.joint_torques[j] = force[l.actuator[j]];
        }
        let mut contacts = [false; 4];
        for c in self.data.contact() {
            if c.exclude != 0 {
                continue;
            }
            let [g1, g2] = c.geom;
            for (k, f) in l.foot_geom.iter().enumerate() {
                if (g1 == *f && g2 < l.terrain_geoms) || (g2 == *f && g1 < l.terrain_geoms) {
                    contacts[k] = true;
                }
            }
        }
        frame.foot_contacts = Some(contacts);
        Ok(frame)
    }

    fn snapshot(&mut self) -> Result<MujocoSnapshot, BackendError> {
        let n = self.model.mj().state_size(STATE);
        let mut state = vec![0.0; n].into_boxed_slice();
        let (m, _) = self.ptrs();
        let d: *const mjData = self.data.ffi();
        // SAFETY: `state` holds exactly `state_size(STATE)` numbers; errors unwind into the guard.
        guarded(|| unsafe { ffi::mj_getState(m, d, state.as_mut_ptr(), STATE as i32) }).map_err(
            |e| BackendError::Snapshot {
                backend: NAME.to_string(),
                message: e.0,
            },
        )?;
        Ok(MujocoSnapshot {
            state,
            fingerprint: self.model.fingerprint(),
        })
    }

    fn restore(&mut self, snapshot: &MujocoSnapshot) -> Result<(), BackendError> {
        let snap_err = |message: String| BackendError::Snapshot {
            backend: NAME.to_string(),
            message,
        };
        if snapshot.fingerprint != self.model.fingerprint() {
            return Err(snap_err(format!(
                "the snapshot was taken from another model (fingerprint {:016x}, this model {:016x})",
                snapshot.fingerprint,
                self.model.fingerprint()
            )));
        }
        let n = self.model.mj().state_size(STATE);
        if snapshot.state.len() != n {
            return Err(snap_err(format!(
                "the snapshot holds {} numbers, this model's state {n}",
                snapshot.state.len()
            )));
        }
        let (m, d) = self.ptrs();
        let s = snapshot.state.as_ptr();
        // SAFETY: `s` points to `state_size(STATE)` numbers; errors unwind into the guard.
        guarded(|| unsafe { ffi::mj_setState(m, d, s, STATE as i32) })
            .map_err(|e| snap_err(self.recover(e).to_string()))?;
        self.time = self.data.time();
        self.forward()
    }

    /// `xpos` and `xquat` of the bodies named as `model`'s, after `mj_kinematics` (after
    /// `mj_step` they still describe the state before the step). `mj_kinematics` writes only
    /// quantities the next `mj_step` recomputes from `qpos`, so the simulation is unchanged.
    ///
    /// # Errors
    /// [`BackendError::Engine`] if MuJoCo raises an error or the compiled model lacks a body of
    /// `model`.
    fn body_poses(
        &mut self,
        model: &RobotModel,
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), BackendError> {
        let (m, d) = self.ptrs();
        // SAFETY: valid model and data pointers; errors unwind into the guard.
        guarded(|| unsafe { ffi::mj_kinematics(m, d) }).map_err(|e| self.recover(e))?;
        out.clear();
        let mj = self.model.mj();
        let (xpos, xquat) = (self.data.xpos(), self.data.xquat());
        for b in &model.bodies {
            let id = mj
                .name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY, &b.name)
                .ok_or_else(|| BackendError::Engine {
                    backend: NAME.to_string(),
                    message: format!("the compiled model has no body named `{}`", b.name),
                })?;
            let [x, y, z] = xpos[id];
            let [w, i, j, k] = xquat[id];
            out.push(Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k)),
            ));
        }
        Ok(())
    }

    /// `pos` of every active robot-terrain contact of the last step (found at its start, the
    /// midpoint between the two surfaces). Never fails.
    fn contact_points(&mut self, out: &mut Vec<Vector3<f64>>) -> Result<bool, BackendError> {
        out.clear();
        let terrain = self.model.layout().terrain_geoms;
        for c in self.data.contact() {
            let [g1, g2] = c.geom;
            if c.exclude == 0 && ((g1 < terrain) != (g2 < terrain)) {
                out.push(Vector3::from(c.pos));
            }
        }
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn backend() -> MujocoBackend {
        MujocoBackend::new(&CompiledScene::shipped("flat").unwrap()).unwrap()
    }

    #[test]
    fn a_synthetic_mju_error_is_caught() {
        let e = guard::raise("synthetic failure 100%").unwrap_err();
        assert!(e.0.contains("synthetic failure 100%"), "{}", e.0);
        // The process and MuJoCo still work.
        let mut b = backend();
        b.step().unwrap();
    }

    #[test]
    fn a_real_engine_error_is_caught_and_the_data_recovers() {
        let mut b = backend();
        let (m, d) = b.ptrs();
        let state = vec![0.0; 64];
        // An invalid state signature makes mj_setState raise mju_error.
        let e = guarded(|| unsafe { ffi::mj_setState(m, d, state.as_ptr(), 1 << 30) }).unwrap_err();
        assert!(e.0.contains("mj_setState"), "{}", e.0);
        let err = b.recover(e);
        assert!(matches!(err, BackendError::Engine { .. }), "{err}");
        for _ in 0..10 {
            b.step().unwrap();
        }
    }

    #[test]
    fn errors_on_two_threads_stay_on_their_thread() {
        let handles: Vec<_> = (0..2)
            .map(|k| {
                std::thread::spawn(move || {
                    for i in 0..20 {
                        let msg = format!("thread {k} error {i}");
                        assert_eq!(guard::raise(&msg).unwrap_err().0, msg);
                    }
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap();
        }
    }

    #[test]
    fn non_finite_initial_state_is_rejected() {
        let mut b = backend();
        let mut init = InitialState {
            body_position_m: Vector3::new(0.0, 0.0, 0.1),
            body_orientation: UnitQuaternion::identity(),
            joint_angles: [0.0; NUM_JOINTS],
            joint_targets: [0.0; NUM_JOINTS],
        };
        b.reset(&init).unwrap();
        init.joint_angles[3] = f64::NAN;
        assert!(
            matches!(b.reset(&init), Err(BackendError::Engine { message, .. }) if message.contains("joint angle"))
        );
    }
}
