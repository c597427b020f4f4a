//! The position servo of the spec and its emulation with Rapier's joint motor.
//!
//! The spec's servo is MuJoCo's `position` actuator: `torque = clamp(kp (target - q) - kd qdot,
//! +-torque_limit)`, plus passive joint damping `-damping qdot` and the rotor's reflected inertia
//! `armature`, both outside the clamp. Under MuJoCo's `implicitfast` integrator the position term
//! is evaluated at the start of the step and the velocity terms (`kd`, `damping`) implicitly at the
//! end of it:
//!
//! ```text
//! (M + armature) (qdot_{n+1} - qdot_n) / h = clamp(kp (target - q_n) - kd qdot_{n+1}) - damping qdot_{n+1} + ...
//! ```
//!
//! Rapier's force-based motor on a multibody joint is a soft velocity constraint row with
//! `erp_inv_dt = kp / (h kp + c)`, `cfm = 1 / (h^2 kp + h c)` and impulse bounds
//! `+-torque_limit h`; at convergence its impulse `lambda` satisfies
//! `qdot_{n+1} + (q_n - target) erp_inv_dt + cfm lambda = 0`, i.e.
//!
//! ```text
//! lambda / h = clamp(kp (target - q_n) - (c + kp h) qdot_{n+1}, +-torque_limit)
//! ```
//!
//! With `c = kd - kp h` this is exactly the MuJoCo law above ([`ServoLaw::MujocoImplicitFast`]);
//! with `c = kd` it is Rapier's native backward-Euler PD ([`ServoLaw::BackwardEuler`]), which
//! damps an extra `kp h`. Joint damping is Rapier's implicit multibody damping (`h damping` on the
//! diagonal of the mass matrix) and armature its multibody armature (added to the diagonal), both
//! as in MuJoCo. Rapier 0.36.1 does not write the impulses of multibody-internal rows back, so the
//! torque a sensor reports is the motor's law evaluated at the solved state
//! ([`Servo::torque`]).

use crate::settings::ServoLaw;
use rat_core::model::JointModel;

/// Smallest servo `kd` (N m s/rad) the MuJoCo law is run with: Rapier's motor row degenerates
/// (`h kp + c = 0`) at `kd = 0`, and at `1e-9` it is within `1e-9 qdot` N m of the explicit law.
pub const MIN_KD: f64 = 1e-9;

/// One joint's servo, from the compiled robot model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Servo {
    /// Position gain (N m/rad).
    pub kp: f64,
    /// Derivative gain (N m s/rad).
    pub kd: f64,
    /// Torque limit (N m).
    pub torque_limit: f64,
    /// Passive joint damping (N m s/rad), outside the clamp.
    pub damping: f64,
    /// Reflected rotor inertia (kg m^2).
    pub armature: f64,
    /// Joint range (rad).
    pub range: (f64, f64),
}

impl Servo {
    /// The servo of a model joint.
    pub fn of(joint: &JointModel) -> Servo {
        Servo {
            kp: joint.kp,
            kd: joint.kd,
            torque_limit: joint.torque_limit,
            damping: joint.damping,
            armature: joint.armature,
            range: joint.range_rad,
        }
    }

    /// The `kd` the MuJoCo law runs with: the spec's, at least [`MIN_KD`] (N m s/rad).
    pub fn effective_kd(&self) -> f64 {
        self.kd.max(MIN_KD)
    }

    /// The damping coefficient `c` of Rapier's motor (N m s/rad) that realises `law` at substep
    /// length `h` (s).
    pub fn motor_damping(&self, law: ServoLaw, h: f64) -> f64 {
        match law {
            ServoLaw::MujocoImplicitFast => self.effective_kd() - self.kp * h,
            ServoLaw::BackwardEuler => self.kd,
        }
    }

    /// The velocity gain acting on `qdot_{n+1}` under `law` (N m s/rad): `kd`, or `kd + kp h`.
    pub fn velocity_gain(&self, law: ServoLaw, h: f64) -> f64 {
        match law {
            ServoLaw::MujocoImplicitFast => self.effective_kd(),
            ServoLaw::BackwardEuler => self.kd + self.kp * h,
        }
    }

    /// The servo torque of a step (N m): `clamp(kp (target - q_start) - g qdot_end, +-limit)`
    /// with `g` the [`velocity_gain`](Self::velocity_gain), `q_start` the joint angle at the start
    /// of the (sub)step (rad), `qdot_end` the velocity at its end (rad/s).
    pub fn torque(&self, law: ServoLaw, h: f64, target: f64, q_start: f64, qdot_end: f64) -> f64 {
        let t = self.kp * (target - q_start) - self.velocity_gain(law, h) * qdot_end;
        t.clamp(-self.torque_limit, self.torque_limit)
    }

    /// `target` clamped into the joint range (rad), as MuJoCo clamps a control to its `ctrlrange`.
    pub fn clamp_target(&self, target: f64) -> f64 {
        target.clamp(self.range.0, self.range.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn servo() -> Servo {
        Servo {
            kp: 300.0,
            kd: 0.3,
            torque_limit: 0.4,
            damping: 0.01,
            armature: 3e-4,
            range: (-1.0, 1.0),
        }
    }

    #[test]
    fn mujoco_law_cancels_the_motor_stiffness_damping() {
        let s = servo();
        let h = 0.002;
        let c = s.motor_damping(ServoLaw::MujocoImplicitFast, h);
        assert!((c - (0.3 - 0.6)).abs() < 1e-15);
        // The motor's own velocity gain c + kp h is then kd.
        assert!((c + s.kp * h - s.kd).abs() < 1e-15);
        assert_eq!(s.motor_damping(ServoLaw::BackwardEuler, h), 0.3);
        assert!((s.velocity_gain(ServoLaw::BackwardEuler, h) - 0.9).abs() < 1e-15);
    }

    #[test]
    fn torque_is_clamped_and_signed() {
        let s = servo();
        let law = ServoLaw::MujocoImplicitFast;
        assert!((s.torque(law, 0.002, 0.001, 0.0, 0.0) - 0.3).abs() < 1e-12);
        assert_eq!(s.torque(law, 0.002, 0.5, 0.0, 0.0), 0.4);
        assert_eq!(s.torque(law, 0.002, -0.5, 0.0, 0.0), -0.4);
        // Damping opposes the velocity.
        assert!((s.torque(law, 0.002, 0.0, 0.0, 1.0) + 0.3).abs() < 1e-12);
        let zero_kd = Servo { kd: 0.0, ..s };
        assert_eq!(zero_kd.effective_kd(), MIN_KD);
        assert_eq!(s.clamp_target(3.0), 1.0);
    }
}
