//! The faithful twin's parts Bullet lacks, emulated in Rust between physics steps: the passive
//! sprung knees and ankles, the leg tendons' length limit, the armature of the passive joints and
//! the contact softness (`docs/authors-model.md`, section 16).
//!
//! - **Passive joints** (knees, ankles): URDF revolute joints about `+y` with the model's range.
//!   Bullet has no joint springs, and its default velocity motor is disabled (force 0); before each
//!   step the backend applies `TORQUE_CONTROL` with the spring `-k (q - rest)`, the tendon's torque
//!   on the knee and the damping `-c qdot'` taken implicitly for the isolated joint, as MuJoCo's
//!   Euler integrator does: `qdot' = (I qdot + dt tau) / (I + dt c)`, so the applied damping is
//!   `-c (I qdot + dt tau) / (I + dt c)` ([`PassiveJoint::torque_nm`]). Bullet has no armature
//!   either: it is added to the child link's inertia about the joint axis (`localInertiaDiagonal`),
//!   which also couples to the parent, unlike MuJoCo's joint-space armature.
//! - **Tendons**: the closed form `L(m2, theta)` ([`rat_core::tendon`]) from the reel servo's and
//!   the knee's measured angles, and [`LimitPenalty`] beyond `L_max` (its stiffness from MuJoCo's
//!   `solreflimit`/`solimplimit` and the tendon's effective mass
//!   `1 / (a_m2^2 / I_reel + a_knee^2 / I_knee)` at the current moment arms), applied as joint
//!   torques `-f dL/dm2` on the reel servo (inside its servo law, see [`crate::servo`]) and
//!   `-f dL/dtheta` on the knee.
//! - **Reactions on the emulated servos**: a passive joint's torque reacts on its parent body; when
//!   that body is driven by an emulated servo (the knee on the hip servo m1), the servo's Rust step
//!   carries the reaction with its armature, and Bullet's motor may exert the torque limit plus
//!   that reaction (otherwise the gram-scale thigh, held only up to the torque limit, would be spun
//!   by the knee's torque: measured as a divergence at 0.4 s of the conformance trot).
//! - **Contact softness**: MuJoCo's `solref`/`solimp` become Bullet's `contactStiffness` and
//!   `contactDamping` on every robot link ([`contact_compliance`]).

use crate::backend::ContactCompliance;
use crate::python::BACKEND;
use crate::servo::subtree_inertia_about_axis;
use rat_core::error::BackendError;
use rat_core::model::RobotModel;
use rat_core::tendon::{LimitPenalty, TendonClosedForm};

/// Most passive joints a robot may have in this backend (the faithful twin has 8).
pub const MAX_PASSIVE: usize = 8;

/// A sprung passive hinge as the backend runs it.
#[derive(Debug, Clone, PartialEq)]
pub struct PassiveJoint {
    /// URDF joint name.
    pub name: String,
    /// Spring stiffness (N m/rad).
    pub stiffness: f64,
    /// Spring rest angle (rad).
    pub rest_rad: f64,
    /// Damping (N m s/rad).
    pub damping: f64,
    /// Armature (kg m^2), added to the child link's inertia about the axis.
    pub armature: f64,
    /// Inertia of the child's subtree about the axis at the start pose, trunk fixed (kg m^2).
    pub link_inertia: f64,
    /// Angle at the start of an episode (rad).
    pub start_rad: f64,
    /// Limits (rad).
    pub range_rad: (f64, f64),
    /// The servo joint of the parent body (crate-wide index), if it has one: its emulated servo
    /// carries this joint's torque as a reaction ([`crate::servo`]).
    pub parent_servo: Option<usize>,
}

impl PassiveJoint {
    /// The inertia the joint moves: armature plus link (kg m^2).
    pub fn inertia(&self) -> f64 {
        self.armature + self.link_inertia
    }

    /// The torque (N m) to apply over a step of `dt` (s) at angle `q` (rad) and rate `qdot`
    /// (rad/s) with `external` (N m, the tendon's): spring and external explicitly, damping
    /// implicitly for the isolated joint (MuJoCo's Euler step).
    #[inline]
    pub fn torque_nm(&self, q: f64, qdot: f64, external: f64, dt: f64) -> f64 {
        let i = self.inertia();
        let tau = -self.stiffness * (q - self.rest_rad) + external;
        tau - self.damping * (i * qdot + dt * tau) / (i + dt * self.damping)
    }
}

/// A leg tendon as the backend runs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tendon {
    /// The reel servo (crate-wide joint index).
    pub reel_joint: usize,
    /// The knee (index into [`FaithfulParts::passive`]).
    pub knee: usize,
    /// The exact closed form.
    pub closed_form: TendonClosedForm,
    /// Maximum length (m).
    pub length_max_m: f64,
    /// The penalty emulating the soft length limit.
    pub penalty: LimitPenalty,
    /// The reel's inertia about its axis, armature included (kg m^2).
    pub reel_inertia: f64,
    /// The knee's inertia about its axis, armature included (kg m^2).
    pub knee_inertia: f64,
}

/// A tendon's state and action for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TendonForce {
    /// Stretch beyond the maximum length (m; negative when slack).
    pub stretch_m: f64,
    /// Tension (N).
    pub tension_n: f64,
    /// Torque on the reel servo (N m).
    pub reel_nm: f64,
    /// Torque on the knee (N m).
    pub knee_nm: f64,
}

impl Tendon {
    /// The penalty's force at reel angle `m2`, knee angle `theta` (rad) and their rates (rad/s).
    #[inline]
    pub fn force(&self, m2: f64, m2dot: f64, theta: f64, thetadot: f64) -> TendonForce {
        let c = &self.closed_form;
        let stretch_m = c.length_m(m2, theta) - self.length_max_m;
        if stretch_m <= 0.0 {
            return TendonForce {
                stretch_m,
                tension_n: 0.0,
                reel_nm: 0.0,
                knee_nm: 0.0,
            };
        }
        let arms = c.moment_arms_m(theta);
        let rate = arms.0 * m2dot + arms.1 * thetadot;
        let m_eff = LimitPenalty::effective_mass_kg(arms, self.reel_inertia, self.knee_inertia);
        let tension_n = self.penalty.tension_n(stretch_m, rate, m_eff);
        let (reel_nm, knee_nm) = LimitPenalty::torques_nm(tension_n, arms);
        TendonForce {
            stretch_m,
            tension_n,
            reel_nm,
            knee_nm,
        }
    }
}

/// What the backend emulates of the faithful twin (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct FaithfulParts {
    /// The passive joints, the model's order.
    pub passive: Vec<PassiveJoint>,
    /// The leg tendons.
    pub tendons: Vec<Tendon>,
    /// The mapped contact softness, applied unless the options set their own compliance.
    pub contact: Option<ContactCompliance>,
}

/// MuJoCo's soft contact as Bullet's spring-damper contact, equal in statics for a contact
/// carrying `m_eff` (kg): `K = m_eff k d / (1 - d)` with `k = 1 / (d^2 tc^2 zeta^2)` and
/// `d = impedance_max`, critical damping `B = 2 sqrt(K m_eff)` (the same mapping as the tendon's
/// [`LimitPenalty`]). `m_eff` is a quarter of the robot's mass (one foot of the standing robot):
/// MuJoCo's effective mass is per contact and configuration, Bullet's stiffness is per link.
/// `solimp`'s width, midpoint and power (the depth-dependent impedance), `impratio` and the
/// elliptic cone have no Bullet equivalent.
pub fn contact_compliance(model: &RobotModel) -> Option<ContactCompliance> {
    let d = model.dynamics?;
    let p = LimitPenalty::new(&d.contact_softness);
    let m_eff = model.total_mass_kg() / 4.0;
    let k = p.stiffness_n_per_m(m_eff);
    Some(ContactCompliance {
        stiffness_n_per_m: k,
        damping_ns_per_m: 2.0 * (k * m_eff).sqrt(),
        restitution: 0.0,
    })
}

fn build_err(message: String) -> BackendError {
    BackendError::Build {
        backend: BACKEND.into(),
        message,
    }
}

/// The faithful parts of `model` (`None` for the rigid twin).
///
/// # Errors
/// [`BackendError::Build`] when the model has more than [`MAX_PASSIVE`] passive joints, a passive
/// joint or tendon refers to a body or joint it lacks, or an inertia is not positive;
/// [`BackendError::Unsupported`] for a passive joint whose axis is not `+y`.
pub fn compile(model: &RobotModel) -> Result<Option<FaithfulParts>, BackendError> {
    if model.passive_joints.is_empty() && model.tendons.is_empty() {
        return Ok(None);
    }
    if model.passive_joints.len() > MAX_PASSIVE {
        return Err(build_err(format!(
            "the robot has {} passive joints; this backend supports at most {MAX_PASSIVE}",
            model.passive_joints.len()
        )));
    }
    let mut passive = Vec::with_capacity(model.passive_joints.len());
    for p in &model.passive_joints {
        if (p.axis - rat_core::nalgebra::Vector3::y()).norm() > 1e-12 {
            return Err(BackendError::Unsupported {
                backend: BACKEND.into(),
                part: format!("passive joint {} about an axis other than +y", p.name),
            });
        }
        let link_inertia = subtree_inertia_about_axis(model, p.child)
            .ok_or_else(|| build_err(format!("passive joint {}: no child body", p.name)))?;
        passive.push(PassiveJoint {
            name: p.name.clone(),
            stiffness: p.stiffness,
            rest_rad: p.rest_rad,
            damping: p.damping,
            armature: p.armature,
            link_inertia,
            start_rad: p.start_rad,
            range_rad: p.range_rad,
            parent_servo: model.bodies.get(p.parent).and_then(|b| b.joint),
        });
    }
    let mut tendons = Vec::with_capacity(model.tendons.len());
    for t in &model.tendons {
        let reel = crate::servo::JointServo::of(model, t.reel_joint).ok_or_else(|| {
            build_err(format!("tendon {}: no reel joint {}", t.name, t.reel_joint))
        })?;
        let knee = passive
            .get(t.knee_joint)
            .ok_or_else(|| build_err(format!("tendon {}: no knee {}", t.name, t.knee_joint)))?;
        let (ir, ik) = (reel.inertia(), knee.inertia());
        if !(ir > 0.0 && ik > 0.0) {
            return Err(build_err(format!(
                "tendon {}: reel inertia {ir} and knee inertia {ik} kg m^2 must be positive",
                t.name
            )));
        }
        tendons.push(Tendon {
            reel_joint: t.reel_joint,
            knee: t.knee_joint,
            closed_form: t.closed_form,
            length_max_m: t.length_max_m,
            penalty: LimitPenalty::new(&t.limit_softness),
            reel_inertia: ir,
            knee_inertia: ik,
        });
    }
    Ok(Some(FaithfulParts {
        passive,
        tendons,
        contact: contact_compliance(model),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::spec::RobotSpec;

    fn parts() -> FaithfulParts {
        compile(&RobotModel::compile(&RobotSpec::faithful()).unwrap())
            .unwrap()
            .unwrap()
    }

    #[test]
    fn the_rigid_twin_has_no_faithful_parts() {
        let m = RobotModel::compile(&RobotSpec::shipped()).unwrap();
        assert!(compile(&m).unwrap().is_none());
    }

    #[test]
    fn implicit_damping_is_the_isolated_euler_step() {
        let p = &parts().passive[0];
        let (q, v, ext, dt) = (0.3, 2.0, 0.01, 0.002);
        let tau = p.torque_nm(q, v, ext, dt);
        let v1 = v + dt * tau / p.inertia();
        // I (v' - v) / dt = -k (q - rest) + ext - c v'.
        let rhs = -p.stiffness * (q - p.rest_rad) + ext - p.damping * v1;
        assert!((p.inertia() * (v1 - v) / dt - rhs).abs() < 1e-12);
    }

    #[test]
    fn slack_tendons_pull_nothing_and_taut_ones_pull_the_reel_back() {
        let f = parts();
        for t in &f.tendons {
            let slack = t.force(0.0, 0.0, 0.0, 0.0);
            if slack.stretch_m <= 0.0 {
                assert_eq!(slack.tension_n, 0.0);
            }
            // Stretch by 0.5 mm through the reel alone: the torque shortens the tendon.
            let a = t.closed_form.reel_moment_arm_m;
            let theta = 0.0;
            let m2 = (t.length_max_m + 0.0005 - t.closed_form.length_m(0.0, theta)) / a;
            let f = t.force(m2, 0.0, theta, 0.0);
            assert!((f.stretch_m - 0.0005).abs() < 1e-12, "{}", f.stretch_m);
            assert!(f.tension_n > 0.0 && f.reel_nm * a < 0.0, "{f:?}");
        }
    }

    #[test]
    fn contact_softness_maps_to_a_stiff_critically_damped_spring() {
        let m = RobotModel::compile(&RobotSpec::faithful()).unwrap();
        let c = contact_compliance(&m).unwrap();
        let m_eff = m.total_mass_kg() / 4.0;
        // MuJoCo's static penetration under the contact's own weight: g (1 - d) / (k d).
        let x = m_eff * 9.81 / c.stiffness_n_per_m;
        assert!(x > 5e-5 && x < 5e-4, "{x}");
        assert!((c.damping_ns_per_m - 2.0 * (c.stiffness_n_per_m * m_eff).sqrt()).abs() < 1e-9);
    }
}
