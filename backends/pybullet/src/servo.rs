//! The spec's position servo in Bullet.
//!
//! The spec's servo has MuJoCo's `position` actuator semantics:
//! `tau = clamp(kp (target - q) - kd qdot, -limit, limit)`, passive damping `-c qdot`, and the
//! rotor's reflected inertia (armature) `I_a` on the joint. MuJoCo integrates it with
//! `implicitfast`: the velocity terms (`kd`, `c`) implicitly, `kp` explicitly, and drops the `kd`
//! derivative while the force is clamped.
//!
//! Bullet has no armature, and an explicit PD with `kp = 300 N m/rad` on a link of ~1e-6 kg m^2 is
//! unstable at 2 ms (`kp dt^2 / I = 1200 > 4`). Three ways to run the spec's servo, selectable with
//! [`ServoMode`]:
//!
//! - [`ServoMode::Emulated`] (default): Rust integrates the servo of an isolated joint of inertia
//!   `I = I_a + I_link` one step exactly as MuJoCo's `implicitfast` would, from the measured `q`,
//!   `qdot`, and commands the resulting next-step velocity to Bullet's implicit joint motor
//!   (`POSITION_CONTROL` with position gain 0, velocity gain 1, force = torque limit). The light
//!   link follows it; external loads are carried by the motor up to the torque limit.
//! - [`ServoMode::ImplicitPd`]: Bullet's own `POSITION_CONTROL` with gains mapped so that the motor
//!   is the fully implicit Euler PD of a joint of inertia `I`:
//!   `D = I + kp dt^2 + (kd + c) dt`, `positionGain = kp dt^2 / D`,
//!   `velocityGain = (kp dt^2 + (kd + c) dt) / D`, force = torque limit. It never saturates
//!   through the armature (only the light link's inertia reaches the force limit).
//! - [`ServoMode::ExplicitTorque`]: `TORQUE_CONTROL` with the PD law computed in Rust before each
//!   step, the armature added to the link's inertia about the joint axis (Bullet's only way to
//!   carry it) and the damping in the law. That inertia also couples to the trunk, unlike an
//!   armature.
//!
//! `examples/servo-compare.rs` measures the three against MuJoCo 3.17 itself; the numbers are in
//! the [crate docs](crate#servo-mode-measured).

use rat_core::model::{JointModel, RobotModel};
use rat_core::nalgebra::{Rotation3, Vector3};

/// How the spec's servos are run in Bullet (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ServoMode {
    /// MuJoCo's `implicitfast` servo step integrated in Rust, commanded as a joint velocity.
    #[default]
    Emulated,
    /// Bullet's `POSITION_CONTROL` with gains mapped to the implicit PD of the armature-loaded joint.
    ImplicitPd,
    /// `TORQUE_CONTROL` with the PD law in Rust and the armature added to the link inertia.
    ExplicitTorque,
}

impl ServoMode {
    /// Lower-case name (`"emulated"`, `"implicit_pd"`, `"explicit_torque"`).
    pub fn name(self) -> &'static str {
        match self {
            ServoMode::Emulated => "emulated",
            ServoMode::ImplicitPd => "implicit_pd",
            ServoMode::ExplicitTorque => "explicit_torque",
        }
    }

    /// Every mode.
    pub const ALL: [ServoMode; 3] = [
        ServoMode::Emulated,
        ServoMode::ImplicitPd,
        ServoMode::ExplicitTorque,
    ];
}

impl std::str::FromStr for ServoMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        ServoMode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                format!("unknown servo mode `{s}`; use emulated, implicit_pd or explicit_torque")
            })
    }
}

/// One joint's servo parameters, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointServo {
    /// Position gain (N m/rad).
    pub kp: f64,
    /// Derivative gain (N m s/rad).
    pub kd: f64,
    /// Passive damping (N m s/rad).
    pub damping: f64,
    /// Torque limit (N m).
    pub torque_limit: f64,
    /// Armature (kg m^2).
    pub armature: f64,
    /// Inertia of the joint's subtree about its axis at zero joint angles, trunk fixed (kg m^2).
    pub link_inertia: f64,
}

/// One servo update: what to command and the servo torque it stands for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoCommand {
    /// Joint velocity for the end of the step (rad/s) ([`ServoMode::Emulated`]).
    pub velocity: f64,
    /// The servo's actuator torque for the step (N m), before damping.
    pub torque: f64,
}

impl JointServo {
    /// The servo of joint `j` (crate-wide order) in `model`; `None` when `model` has no such
    /// joint or its tree is malformed (see [`subtree_inertia_about_axis`]).
    pub fn of(model: &RobotModel, j: usize) -> Option<JointServo> {
        let joint: &JointModel = model.joints.get(j)?;
        Some(JointServo {
            kp: joint.kp,
            kd: joint.kd,
            damping: joint.damping,
            torque_limit: joint.torque_limit,
            armature: joint.armature,
            link_inertia: subtree_inertia_about_axis(model, joint.child)?,
        })
    }

    /// The effective inertia the servo moves: armature plus link (kg m^2).
    pub fn inertia(&self) -> f64 {
        self.armature + self.link_inertia
    }

    /// MuJoCo's `implicitfast` step of the isolated joint from `(q, qdot)` towards `target`
    /// over `dt`: the actuator torque `tau = clamp(kp e - kd qdot)` and the next velocity
    /// `qdot' = (I qdot + dt tau_c) / (I + dt c_eff)`, where unclamped `tau_c = kp e` and
    /// `c_eff = kd + c`, and clamped `tau_c = tau` and `c_eff = c`.
    pub fn emulate(&self, target: f64, q: f64, qdot: f64, dt: f64) -> ServoCommand {
        let i = self.inertia();
        let e = target - q;
        let raw = self.kp * e - self.kd * qdot;
        let clamped = raw.clamp(-self.torque_limit, self.torque_limit);
        let velocity = if clamped == raw {
            (i * qdot + dt * self.kp * e) / (i + dt * (self.kd + self.damping))
        } else {
            (i * qdot + dt * clamped) / (i + dt * self.damping)
        };
        ServoCommand {
            velocity,
            torque: clamped,
        }
    }

    /// [`emulate`](Self::emulate) with an `external` joint torque (N m) acting on the isolated
    /// joint besides the servo (the faithful twin's tendon on its reel servo): it enters the
    /// step explicitly, `qdot' = (I qdot + dt (tau_c + external)) / (I + dt c_eff)`; the torque
    /// limit bounds the actuator alone.
    pub fn emulate_with(
        &self,
        target: f64,
        q: f64,
        qdot: f64,
        dt: f64,
        external: f64,
    ) -> ServoCommand {
        let i = self.inertia();
        let e = target - q;
        let raw = self.kp * e - self.kd * qdot;
        let clamped = raw.clamp(-self.torque_limit, self.torque_limit);
        let velocity = if clamped == raw {
            (i * qdot + dt * (self.kp * e + external)) / (i + dt * (self.kd + self.damping))
        } else {
            (i * qdot + dt * (clamped + external)) / (i + dt * self.damping)
        };
        ServoCommand {
            velocity,
            torque: clamped,
        }
    }

    /// Bullet `POSITION_CONTROL` gains `(positionGain, velocityGain)` of the implicit PD with
    /// inertia `I` over `dt` (see [`ServoMode::ImplicitPd`]).
    pub fn implicit_gains(&self, dt: f64) -> (f64, f64) {
        let kp_term = self.kp * dt * dt;
        let kd_term = (self.kd + self.damping) * dt;
        let d = self.inertia() + kp_term + kd_term;
        (kp_term / d, (kp_term + kd_term) / d)
    }

    /// The explicit law `clamp(kp e - kd qdot) - c qdot` (N m) for [`ServoMode::ExplicitTorque`];
    /// returns `(applied torque, actuator torque)`.
    pub fn explicit_torque(&self, target: f64, q: f64, qdot: f64) -> (f64, f64) {
        let tau =
            (self.kp * (target - q) - self.kd * qdot).clamp(-self.torque_limit, self.torque_limit);
        (tau - self.damping * qdot, tau)
    }
}

/// Inertia about the joint axis (`+y` through the child frame's origin) of the body `child` and
/// everything below it, at zero joint angles (kg m^2); `None` when `child` is no body of `model`
/// or the tree is malformed (a parent listed after its child, a joint index out of range).
pub fn subtree_inertia_about_axis(model: &RobotModel, child: usize) -> Option<f64> {
    let well_formed = model.bodies.iter().enumerate().all(|(i, b)| {
        b.parent.is_none_or(|p| p < i) && b.joint.is_none_or(|j| j < rat_core::leg::NUM_JOINTS)
    });
    if child >= model.bodies.len() || !well_formed {
        return None;
    }
    let q0 = [0.0; rat_core::leg::NUM_JOINTS];
    let frames = model.body_frames(&q0);
    let origin = frames[child].0;
    let mut total = 0.0;
    let mut stack = vec![child];
    while let Some(b) = stack.pop() {
        let body = &model.bodies[b];
        let (p, a) = frames[b];
        let r = Rotation3::from_axis_angle(&Vector3::y_axis(), a);
        let com = p + r * body.com - origin;
        let iyy = (r.matrix() * body.inertia * r.matrix().transpose())[(1, 1)];
        total += iyy + body.mass_kg * (com.x * com.x + com.z * com.z);
        stack.extend(
            model
                .bodies
                .iter()
                .enumerate()
                .filter(|(_, c)| c.parent == Some(b))
                .map(|(k, _)| k),
        );
    }
    Some(total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::spec::RobotSpec;

    fn servo() -> JointServo {
        JointServo {
            kp: 300.0,
            kd: 0.3,
            damping: 0.01,
            torque_limit: 0.4,
            armature: 3e-4,
            link_inertia: 2e-6,
        }
    }

    #[test]
    fn subtree_inertia_is_gram_scale_and_hip_exceeds_knee() {
        let model = RobotModel::compile(&RobotSpec::shipped()).unwrap();
        assert!(JointServo::of(&model, 8).is_none());
        assert!(subtree_inertia_about_axis(&model, 99).is_none());
        for leg in 0..4 {
            let hip = JointServo::of(&model, 2 * leg).unwrap().link_inertia;
            let knee = JointServo::of(&model, 2 * leg + 1).unwrap().link_inertia;
            assert!(knee > 1e-7 && knee < 1e-5, "{knee}");
            assert!(hip > knee, "{hip} {knee}");
        }
    }

    #[test]
    fn emulation_is_the_linear_implicit_step_when_unclamped() {
        let s = servo();
        let dt = 0.002;
        // Tiny error: unclamped. Check the implicit equation I (v' - v) / dt = kp e - (kd + c) v'.
        let (q, v, t) = (0.1, 0.2, 0.1005);
        let c = s.emulate(t, q, v, dt);
        let lhs = s.inertia() * (c.velocity - v) / dt;
        let rhs = s.kp * (t - q) - (s.kd + s.damping) * c.velocity;
        assert!((lhs - rhs).abs() < 1e-12, "{lhs} {rhs}");
    }

    #[test]
    fn emulation_saturates_at_the_torque_limit() {
        let s = servo();
        let dt = 0.002;
        let c = s.emulate(0.3, 0.0, 0.0, dt);
        assert_eq!(c.torque, 0.4);
        // From rest: v' = dt * 0.4 / (I + dt c).
        assert!((c.velocity - dt * 0.4 / (s.inertia() + dt * 0.01)).abs() < 1e-12);
        let (tau, act) = s.explicit_torque(-0.3, 0.0, 1.0);
        assert_eq!(act, -0.4);
        assert!((tau - (-0.4 - 0.01)).abs() < 1e-15);
    }

    #[test]
    fn implicit_gains_are_a_stable_contraction() {
        let (pg, vg) = servo().implicit_gains(0.002);
        assert!(pg > 0.0 && pg < 1.0 && vg > pg && vg < 1.0, "{pg} {vg}");
    }

    #[test]
    fn modes_parse_by_name() {
        for m in ServoMode::ALL {
            assert_eq!(m.name().parse::<ServoMode>().unwrap(), m);
        }
        assert!("pd".parse::<ServoMode>().is_err());
    }
}
