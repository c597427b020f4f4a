//! The step of a [`RapierBackend`] with its divergence checks, and the checks of an initial state.

use super::{RapierBackend, engine};
use crate::NAME;
use crate::convert::f;
use rat_core::backend::InitialState;
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::leg::NUM_JOINTS;
use std::panic::{AssertUnwindSafe, catch_unwind};

impl RapierBackend {
    pub(super) fn diverged(&self, reason: DivergenceReason) -> BackendError {
        BackendError::Diverged {
            backend: NAME.into(),
            sim_time_s: self.state.steps as f64 * self.model.dt,
            reason,
        }
    }

    pub(super) fn out_of_bounds(&self, quantity: String, value: f64, limit: f64) -> BackendError {
        self.diverged(DivergenceReason::OutOfBounds {
            quantity,
            value,
            limit,
        })
    }

    /// Refuses to step a poisoned world or with a non-finite target.
    pub(super) fn check_ready(&self) -> Result<(), BackendError> {
        if let Some(e) = &self.poisoned {
            return Err(e.clone());
        }
        if let Some((j, v)) = self.state.bad_target {
            return Err(engine(format!(
                "joint target of {} is {v}; targets must be finite (rad)",
                self.model.joint_names[j]
            )));
        }
        Ok(())
    }

    /// One Rapier step, with the bookkeeping the sensors need.
    pub(super) fn advance(&mut self) -> Result<(), BackendError> {
        self.check_ready()?;
        let mb = self.multibody();
        let mut q = [0.0; NUM_JOINTS];
        for (qj, slot) in q.iter_mut().zip(&self.model.robot.joints) {
            *qj = Self::joint_angle(mb, slot);
        }
        self.state.q_start = q;
        self.state.step_targets = self.state.targets;
        {
            let mb = self
                .world
                .multibody_joints
                .get_multibody(self.model.robot.multibody)
                .expect("the robot's multibody exists for the lifetime of the world");
            crate::faithful::apply_tendons(&mut self.world.bodies, mb, &self.model.robot);
        }
        let world = &mut self.world;
        let outcome = catch_unwind(AssertUnwindSafe(|| world.step()));
        self.state.steps += 1;
        self.state.stepped = true;
        if let Err(payload) = outcome {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            return self.poison(self.diverged(DivergenceReason::EngineWarning {
                message: format!("Rapier panicked: {msg}"),
            }));
        }
        if !self.world.quarantine().bodies().is_empty() {
            let n = self.world.quarantine().bodies().len();
            return self.poison(self.diverged(DivergenceReason::NonFinite {
                quantity: format!("body pose or velocity ({n} bodies quarantined by Rapier)"),
            }));
        }
        Ok(())
    }

    /// Records a divergence so that further steps repeat it until `reset` or `restore`.
    pub(super) fn poison(&mut self, e: BackendError) -> Result<(), BackendError> {
        self.poisoned = Some(e.clone());
        Err(e)
    }

    /// Checks the state after a step against the divergence limits.
    pub(super) fn check_divergence(&self) -> Result<(), BackendError> {
        let lim = self.model.settings.divergence;
        let mb = self.multibody();
        let v = mb.generalized_velocity();
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(self.diverged(DivergenceReason::NonFinite {
                quantity: format!("generalized velocity {i}"),
            }));
        }
        let trunk = self.world.bodies[self.model.robot.trunk].position();
        if !(trunk.translation.is_finite() && trunk.rotation.is_finite()) {
            return Err(self.diverged(DivergenceReason::NonFinite {
                quantity: "trunk pose".into(),
            }));
        }
        let (v_com, w) = self.trunk_velocity();
        let lin = v_com.norm();
        if lin > lim.max_linear_speed_mps {
            return Err(self.out_of_bounds(
                "trunk speed (m/s)".into(),
                lin,
                lim.max_linear_speed_mps,
            ));
        }
        let ang = w.norm();
        if ang > lim.max_angular_speed_radps {
            return Err(self.out_of_bounds(
                "trunk angular speed (rad/s)".into(),
                ang,
                lim.max_angular_speed_radps,
            ));
        }
        for (j, slot) in self.model.robot.joints.iter().enumerate() {
            let w = f(v[slot.dof]).abs();
            if w > lim.max_angular_speed_radps {
                return Err(self.out_of_bounds(
                    format!("joint speed of {} (rad/s)", self.model.joint_names[j]),
                    w,
                    lim.max_angular_speed_radps,
                ));
            }
        }
        let pen = self.max_penetration_m();
        if pen > lim.max_penetration_m {
            return Err(self.out_of_bounds(
                "penetration depth into the terrain (m)".into(),
                pen,
                lim.max_penetration_m,
            ));
        }
        Ok(())
    }

    pub(super) fn check_initial(&self, init: &InitialState) -> Result<(), BackendError> {
        let finite = init.body_position_m.iter().all(|v| v.is_finite())
            && init.body_orientation.coords.iter().all(|v| v.is_finite())
            && init
                .joint_angles
                .iter()
                .chain(&init.joint_targets)
                .all(|v| v.is_finite());
        if !finite {
            return Err(engine(format!(
                "initial state has a non-finite value: {init:?}"
            )));
        }
        for (j, slot) in self.model.robot.joints.iter().enumerate() {
            let (lo, hi) = slot.servo.range;
            let q = init.joint_angles[j];
            if q < lo - 1e-9 || q > hi + 1e-9 {
                return Err(engine(format!(
                    "initial angle {q} rad of {} lies outside its range [{lo}, {hi}] rad",
                    self.model.joint_names[j]
                )));
            }
        }
        Ok(())
    }
}
