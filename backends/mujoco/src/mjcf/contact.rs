//! The spec's contact model ([`ContactModel`]) compiled into MuJoCo: `solref`/`solimp` of every
//! geom (a `<default>`), the friction cone and the no-slip iterations (`<option>`), and the pair
//! friction rule.
//!
//! Mapping (the calibration of this engine, [`solref_solimp`]):
//! - a compliant contact `(f, zeta)`, `omega = 2 pi f`, becomes MuJoCo's direct form
//!   `solref = (-(1 - d) omega^2, -2 zeta sqrt(1 - d) omega)` with the constant impedance
//!   `solimp = (d, d, 0.001, 0.5, 2)`, `d` = [`IMPEDANCE`] (fitted): MuJoCo accelerates a penetration `r` by
//!   `(1 - d) a0 + d a_ref`, `a_ref = -b r' - k d r` with `k = -solref[0] / d^2`,
//!   `b = -solref[1] / d`, so at rest (`a0 = -g`) it sinks `g / omega^2` (the spec's static
//!   spring) and it moves with the damping ratio `zeta` (the spec's restitution) at the
//!   frequency `sqrt(1 - d) omega`: the one thing MuJoCo's soft contact cannot match at once (a
//!   spring-damper's static sink and its frequency) is the contact's duration. As MuJoCo's
//!   `refsafe` does for `solref`'s time constant, the damping `d b` is clamped to `1 / dt` and the
//!   stiffness `d^2 k` to `1 / (2 dt)^2` (the reference acceleration is explicit in the velocity:
//!   Rapier's preset, damping ratio 10 at 60 Hz, runs at a damping ratio of 3 here);
//! - a rigid contact becomes MuJoCo's stiffest contact its `refsafe` accepts, `solref = (2 dt, 1)`,
//!   `solimp = (0.99, 0.99, 0.001, 0.5, 2)` (a static sink of `0.01 g (2 dt)^2`, 1.6 um at 2 ms);
//!   the error reduction has no equivalent (MuJoCo has no position correction besides `solref`);
//! - the cone is MuJoCo's `cone` (`pyramidal`, `elliptic`); the no-slip iterations its own;
//! - the pair rule: MuJoCo takes the element-wise maximum of the two geoms' frictions; another
//!   rule is planned when every terrain geom has the same friction `t`: each robot geom gets
//!   `rule(own, t)` and the terrain 0, so the maximum is the rule's value (terrains whose frictions
//!   differ are [`BackendError::Unsupported`] under another rule than `max`).
//!
//! [`Preset::Mujoco`] is exactly MuJoCo's default contact (no `solref`/`solimp` written, the
//! elliptic cone and the 5 no-slip iterations the backend has always set), also on the faithful
//! twin (whose own softness it then replaces); no model keeps the behaviour from before the model.

use super::num;
use rat_core::error::BackendError;
use rat_core::model::RobotModel;
use rat_core::spec::{
    ContactModel, Friction, FrictionCombine, FrictionCone, NormalContact, Preset, TerrainSpec,
};

/// The constant impedance `d` of a compliant contact: this engine's calibration, fitted on the
/// contact scenes (`cargo run -p rat-mujoco --example contact_calibration`: of 0.5, 0.8, 0.9 and
/// MuJoCo's default `d_max` 0.95, the one whose worst scene error is smallest). The static sink
/// and the damping ratio hold for any `d`; `d` sets the contact's duration (its frequency
/// `sqrt(1 - d) omega`), which the step edge and the sliding capsule feel.
pub const IMPEDANCE: f64 = 0.9;

/// The uncalibrated impedance, MuJoCo's default `d_max`.
pub const UNCALIBRATED_IMPEDANCE: f64 = 0.95;

/// The impedance of a rigid contact.
pub const RIGID_IMPEDANCE: f64 = 0.99;

/// What a contact model writes into the MJCF.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MjContact {
    /// `cone` of `<option>`.
    pub cone: &'static str,
    /// `noslip_iterations` of `<option>`.
    pub noslip_iterations: u32,
    /// `(solref, solimp)` of the geom default; `None`: the faithful twin's or MuJoCo's defaults.
    pub softness: Option<(String, String)>,
    /// Whether to drop the faithful twin's own softness (a model is set).
    pub replaces_faithful: bool,
}

/// `(solref, solimp)` for the spec's normal contact at the timestep `dt` (s), under the
/// calibrated [`IMPEDANCE`].
pub fn solref_solimp(normal: &NormalContact, dt: f64) -> ([f64; 2], [f64; 5]) {
    solref_solimp_with(normal, dt, IMPEDANCE)
}

/// [`solref_solimp`] with the impedance `d` of a compliant contact, in `(0, 1)`.
pub fn solref_solimp_with(normal: &NormalContact, dt: f64, d: f64) -> ([f64; 2], [f64; 5]) {
    match *normal {
        NormalContact::Compliant {
            natural_frequency_hz,
            damping_ratio,
        } => {
            let omega = 2.0 * std::f64::consts::PI * natural_frequency_hz;
            // MuJoCo's reference acceleration is explicit in the velocity: clamp as its
            // `refsafe` does for the time constant (`tc >= 2 dt`, so `d b <= 1 / dt` and
            // `d^2 k <= 1 / (2 dt)^2`).
            let stiffness = ((1.0 - d) * omega * omega).min(1.0 / (4.0 * dt * dt));
            let damping = (2.0 * damping_ratio * (1.0 - d).sqrt() * omega).min(1.0 / dt);
            ([-stiffness, -damping], [d, d, 0.001, 0.5, 2.0])
        }
        NormalContact::Rigid { .. } => (
            [2.0 * dt, 1.0],
            [RIGID_IMPEDANCE, RIGID_IMPEDANCE, 0.001, 0.5, 2.0],
        ),
    }
}

/// What `model` (the spec's contact model) writes for a robot at the timestep `dt` (s).
pub(crate) fn compile(model: Option<ContactModel>, dt: f64) -> MjContact {
    let default = MjContact {
        cone: "elliptic",
        noslip_iterations: 5,
        softness: None,
        replaces_faithful: model.is_some(),
    };
    match model {
        None | Some(ContactModel::Preset(Preset::Mujoco)) => default,
        Some(m) => {
            let p = m.parameters();
            let (sr, si) = solref_solimp(&p.normal, dt);
            let join = |v: &[f64]| v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(" ");
            MjContact {
                cone: match p.cone {
                    FrictionCone::Pyramidal => "pyramidal",
                    FrictionCone::Elliptic => "elliptic",
                },
                noslip_iterations: p.noslip_iterations,
                softness: Some((join(&sr), join(&si))),
                replaces_faithful: true,
            }
        }
    }
}

/// The robot and terrain with frictions that MuJoCo's maximum combines into `rule`'s values
/// (`None`: `rule` is `max`, nothing to change).
///
/// # Errors
/// [`BackendError::Unsupported`] when `rule` is not `max` and the terrain's frictions differ.
pub(crate) fn plan_friction(
    robot: &RobotModel,
    terrain: &TerrainSpec,
    rule: FrictionCombine,
) -> Result<Option<(RobotModel, TerrainSpec)>, BackendError> {
    if rule == FrictionCombine::Max {
        return Ok(None);
    }
    let t = terrain.friction;
    if terrain.obstacles.iter().any(|o| o.friction_or(t) != t) {
        return Err(BackendError::Unsupported {
            backend: crate::NAME.into(),
            part: format!(
                "the friction rule `{}` on a terrain whose geoms have different frictions (MuJoCo combines by the maximum; only a uniform terrain can be planned)",
                rule.name()
            ),
        });
    }
    let zero = Friction {
        sliding: 0.0,
        torsional: 0.0,
        rolling: 0.0,
    };
    let mut r = robot.clone();
    for b in &mut r.bodies {
        for g in &mut b.geoms {
            g.friction = g.friction.combine_with(t, rule);
        }
    }
    let mut ter = terrain.clone();
    ter.friction = zero;
    for o in &mut ter.obstacles {
        o.friction = Some(zero);
    }
    Ok(Some((r, ter)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compliant_contact_sinks_g_over_omega_squared() {
        let n = NormalContact::Compliant {
            natural_frequency_hz: 30.0,
            damping_ratio: 0.5,
        };
        let ([s0, s1], [d, ..]) = solref_solimp(&n, 0.002);
        // Rest: (1 - d) g = d^2 k r with k = -s0 / d^2.
        let r = (1.0 - d) * 9.81 / -s0;
        let omega = 2.0 * std::f64::consts::PI * 30.0;
        assert!((r - 9.81 / omega.powi(2)).abs() < 1e-15, "{r}");
        // Damping ratio of r'' = -d b r' - d^2 k r with b = -s1 / d.
        let zeta = -s1 / (2.0 * (-s0).sqrt());
        assert!((zeta - 0.5).abs() < 1e-12, "{zeta}");
    }

    #[test]
    fn mujoco_preset_writes_nothing_and_other_presets_write_softness() {
        let m = compile(Some(ContactModel::Preset(Preset::Mujoco)), 0.002);
        assert_eq!(
            (m.cone, m.noslip_iterations, m.softness),
            ("elliptic", 5, None)
        );
        let b = compile(Some(ContactModel::Preset(Preset::Bullet)), 0.002);
        assert_eq!(b.cone, "pyramidal");
        assert_eq!(b.softness.unwrap().0, "0.004 1");
    }
}
