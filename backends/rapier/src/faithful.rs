//! The faithful twin's parts that the rigid twin lacks: passive sprung knees and ankles, the leg
//! tendons as an explicit unilateral penalty, and the contact softness of
//! [`FaithfulDynamics`].
//!
//! - **Passive joint** (`tau = -k (q - rest) - c qdot`, plus armature): a multibody revolute joint
//!   about `+y` with the model's limits and a force-based motor toward the rest angle with
//!   stiffness `k` and motor damping `c - k h` (`h` the substep). Rapier's motor row then applies
//!   `k (rest - q_n) - c qdot_{n+1}` (see [`crate::servo`]): the spring explicit, the damping
//!   implicit, which is MuJoCo's `Euler` integrator's law (the faithful twin's). The armature is
//!   Rapier's multibody armature (added to the mass matrix's diagonal), as in MuJoCo.
//! - **Tendon**: once per physics step, before Rapier steps, the tension of
//!   [`LimitPenalty`] at the closed-form stretch `L(m2, theta) - L_max` and its rate, applied as
//!   equal and opposite torques about the joints' axes: `tau_m2` on the reel and `-tau_m2` on the
//!   trunk, `tau_knee` on the shank and `-tau_knee` on the thigh, which is the generalized force
//!   `(tau_m2, tau_knee)` on exactly those two coordinates. The effective mass is
//!   [`LimitPenalty::effective_mass_kg`] with the reel's and knee's inertias about their axes
//!   (armature plus the link's own inertia about the axis).
//! - **Contacts**: see [`contact_softness`].

use crate::convert::{f, real, vector};
use crate::rapier::prelude::*;
use crate::settings::FaithfulContact;
use rat_core::model::{FaithfulDynamics, RobotModel};
use rat_core::tendon::{LimitPenalty, TendonClosedForm};

/// One passive joint in the Rapier world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PassiveSlot {
    /// Link id of the joint's child body in the multibody.
    pub link: usize,
    /// Index of the joint's coordinate in the multibody's generalized vectors.
    pub dof: usize,
    /// Spring stiffness (N m/rad).
    pub stiffness: f64,
    /// Spring rest angle (rad).
    pub rest: f64,
    /// Joint damping (N m s/rad).
    pub damping: f64,
    /// Armature (kg m^2).
    pub armature: f64,
    /// Angle at reset (rad).
    pub start: f64,
}

impl PassiveSlot {
    /// The motor damping `c - k h` (N m s/rad) that makes Rapier's motor row MuJoCo's Euler law,
    /// with `c` at least [`MIN_KD`](crate::MIN_KD) (the row degenerates at `c = 0`).
    pub(crate) fn motor_damping(&self, h: f64) -> f64 {
        self.damping.max(crate::MIN_KD) - self.stiffness * h
    }
}

/// One leg tendon in the Rapier world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TendonSlot {
    /// The reel servo's joint (crate-wide index into `RobotHandles::joints`).
    pub reel_joint: usize,
    /// The knee (index into `RobotHandles::passive`).
    pub knee: usize,
    /// Body indices (model order): the reel's parent (trunk), the reel, the thigh, the shank.
    pub bodies: [usize; 4],
    /// The closed form.
    pub closed_form: TendonClosedForm,
    /// Maximum length (m).
    pub length_max_m: f64,
    /// The penalty of the length limit.
    pub penalty: LimitPenalty,
    /// The reel's inertia about its axis: armature plus the reel link's (kg m^2).
    pub i_reel: f64,
    /// The knee's inertia about its axis: armature plus the shank's about the knee (kg m^2).
    pub i_knee: f64,
}

/// The tendon's state at joint angles and rates (rad, rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TendonState {
    /// Stretch `L - L_max` (m).
    pub stretch_m: f64,
    /// Tension (N), 0 when slack.
    pub tension_n: f64,
    /// Generalized forces on `(m2, knee)` (N m).
    pub torques_nm: (f64, f64),
}

impl TendonSlot {
    /// Tension and generalized forces at reel angle `m2`, knee angle `theta` and their rates.
    pub(crate) fn state(&self, m2: f64, theta: f64, m2_dot: f64, theta_dot: f64) -> TendonState {
        let arms = self.closed_form.moment_arms_m(theta);
        let x = self.closed_form.length_m(m2, theta) - self.length_max_m;
        let v = arms.0 * m2_dot + arms.1 * theta_dot;
        let m_eff = LimitPenalty::effective_mass_kg(arms, self.i_reel, self.i_knee);
        let tension = self.penalty.tension_n(x, v, m_eff);
        TendonState {
            stretch_m: x,
            tension_n: tension,
            torques_nm: LimitPenalty::torques_nm(tension, arms),
        }
    }
}

/// Inertia (kg m^2) of body `b` about the `+y` axis through its frame origin (its joint axis).
fn inertia_about_axis(model: &RobotModel, b: usize) -> f64 {
    let body = &model.bodies[b];
    let c = body.com;
    body.inertia[(1, 1)] + body.mass_kg * (c.x * c.x + c.z * c.z)
}

/// The tendons of `model` with the passive joints' slots already resolved.
pub(crate) fn tendon_slots(model: &RobotModel) -> Vec<TendonSlot> {
    model
        .tendons
        .iter()
        .map(|t| {
            let reel = &model.joints[t.reel_joint];
            let knee = &model.passive_joints[t.knee_joint];
            TendonSlot {
                reel_joint: t.reel_joint,
                knee: t.knee_joint,
                bodies: [reel.parent, reel.child, knee.parent, knee.child],
                closed_form: t.closed_form,
                length_max_m: t.length_max_m,
                penalty: LimitPenalty::new(&t.limit_softness),
                i_reel: reel.armature + inertia_about_axis(model, reel.child),
                i_knee: knee.armature + inertia_about_axis(model, knee.child),
            }
        })
        .collect()
}

/// The multibody joint of passive joint `p`, anchored in its parent's frame.
pub(crate) fn passive_joint(model: &RobotModel, p: usize, h: f64) -> (PassiveSlot, GenericJoint) {
    let pj = &model.passive_joints[p];
    let slot = PassiveSlot {
        link: usize::MAX,
        dof: usize::MAX,
        stiffness: pj.stiffness,
        rest: pj.rest_rad,
        damping: pj.damping,
        armature: pj.armature,
        start: pj.start_rad,
    };
    let anchor =
        model.bodies[pj.child].position_in_parent - crate::scene::frame_offset(model, pj.parent);
    let joint = RevoluteJointBuilder::new(vector(&pj.axis))
        .local_anchor1(vector(&anchor))
        .local_anchor2(Vector::ZERO)
        .limits([real(pj.range_rad.0), real(pj.range_rad.1)])
        .motor_model(MotorModel::ForceBased)
        .motor_position(
            real(pj.rest_rad),
            real(pj.stiffness),
            real(slot.motor_damping(h)),
        )
        .contacts_enabled(false)
        .build();
    (slot, joint.into())
}

/// Rapier's contact softness `(natural frequency in Hz, damping ratio)` for the faithful twin's
/// MuJoCo contact softness under `mapping` (`None`: keep the settings'), from its `solref`
/// time constant `tc` and damping ratio `zeta` and its `solimp` impedance `d`.
///
/// MuJoCo's soft contact accelerates a penetration `r` by `(1 - d) a0 + d a_ref` with
/// `a_ref = -b r' - k r`, `k = 1 / (d^2 tc^2 zeta^2)`, `b = 2 / (d tc)`: at rest it sinks
/// `(1 - d) g / (d k)`, a spring of stiffness `m k d / (1 - d)` per effective mass `m` in
/// statics, the stiffness [`LimitPenalty`] uses for the tendons; its dynamics has the frequency
/// `sqrt(d k)` and damping ratio `sqrt(d) zeta`. Rapier's soft contact is a pure spring-damper per
/// effective mass, `omega^2` and `2 zeta omega`, so one of the two can match:
/// [`FaithfulContact::StaticStiffness`] (the default) maps as [`LimitPenalty`] does,
/// `omega = sqrt(k d / (1 - d))` (MuJoCo's sink at rest at `d = impedance_max`) and critical
/// damping; [`FaithfulContact::DynamicFrequency`] matches the dynamics instead. What has no equivalent: the impedance's
/// rise over `width` (`impedance_min`, `midpoint`, `power`: Rapier's stiffness is one number),
/// the `(1 - d)` share of the unconstrained acceleration that MuJoCo leaves in the contact (so
/// the contact's dynamic frequency, `sqrt(d k)`, is not matched), `impratio` (Rapier's friction
/// rows are not softened separately) and MuJoCo's elliptic cone and `noslip` passes (Rapier has
/// a pyramid of two friction rows).
pub fn contact_softness(d: &FaithfulDynamics, mapping: FaithfulContact) -> Option<(f64, f64)> {
    let s = &d.contact_softness;
    let dm = s.impedance_max;
    let k = 1.0 / (dm * dm * s.time_constant_s.powi(2) * s.damping_ratio.powi(2));
    let hz = |omega: f64| omega / (2.0 * std::f64::consts::PI);
    match mapping {
        FaithfulContact::StaticStiffness => Some((hz((k * dm / (1.0 - dm)).sqrt()), 1.0)),
        FaithfulContact::DynamicFrequency => {
            Some((hz((k * dm).sqrt()), dm.sqrt() * s.damping_ratio))
        }
        FaithfulContact::Settings => None,
    }
}

/// Applies every tendon's penalty torques for the coming step: resets the user torques of the
/// robot's bodies, then adds each tendon's pair of torques about its joints' world axes.
pub(crate) fn apply_tendons(
    bodies: &mut RigidBodySet,
    mb: &Multibody,
    robot: &crate::scene::RobotHandles,
) {
    if robot.tendons.is_empty() {
        return;
    }
    for h in &robot.bodies {
        bodies[*h].reset_torques(false);
    }
    let v = mb.generalized_velocity();
    for t in &robot.tendons {
        let reel = robot.joints[t.reel_joint];
        let knee = robot.passive[t.knee];
        let coord = |link: usize| mb.link(link).map_or(f64::NAN, |l| f(l.joint().coords()[3]));
        let s = t.state(
            coord(reel.link),
            coord(knee.link),
            f(v[reel.dof]),
            f(v[knee.dof]),
        );
        if s.tension_n == 0.0 {
            continue;
        }
        let handles = t.bodies.map(|b| robot.bodies[b]);
        for (parent, child, tau) in [
            (handles[0], handles[1], s.torques_nm.0),
            (handles[2], handles[3], s.torques_nm.1),
        ] {
            let axis = bodies[parent].position().rotation * Vector::Y;
            let torque = axis * real(tau);
            bodies[child].add_torque(torque, false);
            bodies[parent].add_torque(-torque, false);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::spec::RobotSpec;

    fn slots() -> (RobotModel, Vec<TendonSlot>) {
        let model = RobotModel::compile(&RobotSpec::faithful()).unwrap();
        let t = tendon_slots(&model);
        (model, t)
    }

    /// At rest (no stretch rate) the generalized forces are minus the gradient of the penalty's
    /// energy `K x^2 / 2` (with `K` frozen at the point: the effective mass varies with the knee),
    /// by central differences in `m2` and in the knee angle.
    #[test]
    fn tendon_torques_are_the_penalty_energy_gradient() {
        let (model, slots) = slots();
        for t in &slots {
            let knee = &model.passive_joints[t.knee];
            let (lo, hi) = knee.range_rad;
            let mut checked = 0;
            for k in 1..40 {
                let theta = lo + (hi - lo) * k as f64 / 40.0;
                // Reel angles that stretch the tendon by 0.1 to 2 mm at this knee angle.
                let base = (t.length_max_m - t.closed_form.length_m(0.0, theta))
                    / t.closed_form.reel_moment_arm_m;
                for stretch in [1e-4, 1e-3, 2e-3] {
                    let m2 = base + stretch / t.closed_form.reel_moment_arm_m;
                    let s = t.state(m2, theta, 0.0, 0.0);
                    assert!((s.stretch_m - stretch).abs() < 1e-12, "{}", s.stretch_m);
                    let arms = t.closed_form.moment_arms_m(theta);
                    let m_eff = LimitPenalty::effective_mass_kg(arms, t.i_reel, t.i_knee);
                    let kk = t.penalty.stiffness_n_per_m(m_eff);
                    let energy = |m2: f64, th: f64| {
                        let x = t.closed_form.length_m(m2, th) - t.length_max_m;
                        0.5 * kk * x.max(0.0).powi(2)
                    };
                    let h = 1e-7;
                    let d_m2 = -(energy(m2 + h, theta) - energy(m2 - h, theta)) / (2.0 * h);
                    let d_th = -(energy(m2, theta + h) - energy(m2, theta - h)) / (2.0 * h);
                    let scale = s.tension_n * 0.02;
                    assert!(
                        (s.torques_nm.0 - d_m2).abs() < 1e-6 * scale.max(1e-3),
                        "tau_m2 {} vs {d_m2}",
                        s.torques_nm.0
                    );
                    assert!(
                        (s.torques_nm.1 - d_th).abs() < 1e-6 * scale.max(1e-3),
                        "tau_knee {} vs {d_th}",
                        s.torques_nm.1
                    );
                    // The tension pulls the tendon shorter: it does negative work on a stretch.
                    assert!(s.torques_nm.0 * arms.0 + s.torques_nm.1 * arms.1 < 0.0);
                    checked += 1;
                }
            }
            assert!(checked > 100);
            // Slack: nothing.
            let s = t.state(0.0, knee.rest_rad, 0.0, 0.0);
            if s.stretch_m < 0.0 {
                assert_eq!(s.torques_nm, (0.0, 0.0));
            }
        }
    }

    /// The effective mass is within the documented 3 % of the armature-only formula, and the
    /// penalty's stiffness about the hind knee is below the explicit step's stability bound.
    #[test]
    fn effective_mass_and_stability() {
        let (model, slots) = slots();
        for t in &slots {
            let knee = &model.passive_joints[t.knee];
            let arms = t.closed_form.moment_arms_m(knee.start_rad);
            let m = LimitPenalty::effective_mass_kg(arms, t.i_reel, t.i_knee);
            let a = LimitPenalty::effective_mass_kg(arms, 6.5e-4, 6.5e-5);
            assert!((m / a - 1.0).abs() < 0.03, "{m} vs {a}");
            // omega h of the penalty spring on the knee alone: K arm^2 / I_knee.
            let k = t.penalty.stiffness_n_per_m(m) * arms.1 * arms.1;
            let omega_h = (k / t.i_knee).sqrt() * model.timestep_s;
            assert!(omega_h < 1.0, "{omega_h}");
        }
    }
}
