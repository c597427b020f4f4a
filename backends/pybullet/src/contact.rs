//! The spec's contact model ([`ContactModel`]) compiled into Bullet: the robot links'
//! `contactStiffness`/`contactDamping` and the friction plan's pair rule.
//!
//! Mapping (the calibration of this engine, [`compliance`]):
//! - a compliant contact `(f, zeta)`, `omega = 2 pi f`, becomes Bullet's spring-damper contact
//!   `K = m_eff omega^2` (N/m), `B = 2 zeta m_eff omega` (N s/m) and a restitution coefficient
//!   ([`compliance_with`]: Bullet's Dantzig solver keeps only the error reduction of `K` and `B`)
//!   on every robot link, with the
//!   effective mass `m_eff` a quarter of the robot's mass (one foot of the standing robot, as the
//!   faithful twin's mapping, [`crate::faithful::contact_compliance`]); Bullet's stiffness is per
//!   link, not per contact and configuration, so a body carried by fewer contacts sinks deeper;
//! - a rigid contact is Bullet's own (no compliance) when its error reduction is Bullet's default
//!   (0.2); another error reduction has no equivalent here (this backend keeps Bullet's ERP) and
//!   is [`BackendError::Unsupported`];
//! - the pair rule: planned onto Bullet's product rule ([`crate::friction::plan_with`]);
//! - what has no equivalent: the friction cone (Bullet solves two friction directions, a pyramid)
//!   and MuJoCo's no-slip iterations.
//!
//! [`Preset::Bullet`] is exactly Bullet's contact (no compliance), also on the faithful twin
//! (whose mapped softness it then replaces); no model keeps the behaviour from before the model.

use crate::backend::ContactCompliance;
use crate::python::BACKEND;
use rat_core::error::BackendError;
use rat_core::spec::{BULLET_DEFAULT_ERP, ContactModel, NormalContact, Preset};

/// The fitted constants of Bullet's contact mapping (see [`compliance`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Bullet stiffness per unit of the spec's `m_eff omega^2`.
    pub stiffness_scale: f64,
    /// The rebound Bullet's error reduction alone gives, per unit of its `erp`.
    pub push_out_per_erp: f64,
    /// Rebound per unit of Bullet's restitution coefficient.
    pub restitution_gain: f64,
}

/// No calibration: the spring-damper as Bullet's stiffness and damping, no restitution.
pub const UNCALIBRATED: Calibration = Calibration {
    stiffness_scale: 1.0,
    push_out_per_erp: 0.0,
    restitution_gain: 0.0,
};

/// This engine's calibration, fitted on the bounce scene under the backend's Dantzig solver
/// (`cargo run -p rat-pybullet --example contact_calibration`): a drop at 0.77 m/s rebounds at
/// `0.387 erp` of its speed with restitution 0, and `1.026` more per unit of restitution.
pub const CALIBRATION: Calibration = Calibration {
    stiffness_scale: 1.0,
    push_out_per_erp: 0.387,
    restitution_gain: 1.026,
};

/// Bullet's compliance for the spec's normal contact with the effective mass `m_eff` (kg):
/// `None` for Bullet's rigid contact.
///
/// # Errors
/// [`BackendError::Unsupported`] for a rigid contact with another error reduction than Bullet's.
pub fn compliance(
    normal: &NormalContact,
    m_eff: f64,
    h: f64,
) -> Result<Option<ContactCompliance>, BackendError> {
    compliance_with(normal, m_eff, h, &CALIBRATION)
}

/// [`compliance`] under the calibration `c` at the timestep `h` (s). Bullet's Dantzig solver
/// (this backend's default) keeps only the error reduction `erp = h K / (h K + B)` of a contact's
/// stiffness and damping, not its constraint force mixing: the contact does not sink (measured
/// 0.01 mm, Bullet's margin, for any stiffness; the sequential-impulse solver sinks
/// `g / omega^2` + 0.01 mm) and rebounds by its push-out, not by its damping. The spec's
/// restitution `e` is therefore given as Bullet's restitution coefficient
/// `(e - push_out_per_erp erp) / restitution_gain`, clamped to `[0, 1]`.
///
/// # Errors
/// As [`compliance`].
pub fn compliance_with(
    normal: &NormalContact,
    m_eff: f64,
    h: f64,
    c: &Calibration,
) -> Result<Option<ContactCompliance>, BackendError> {
    match *normal {
        NormalContact::Compliant {
            natural_frequency_hz,
            damping_ratio,
        } => {
            let omega = 2.0 * std::f64::consts::PI * natural_frequency_hz;
            let k = c.stiffness_scale * m_eff * omega * omega;
            let b = 2.0 * damping_ratio * m_eff * omega;
            let erp = h * k / (h * k + b);
            let e = normal.restitution();
            let restitution = if c.restitution_gain > 0.0 && e > 0.0 {
                ((e - c.push_out_per_erp * erp) / c.restitution_gain).clamp(0.0, 1.0)
            } else {
                0.0
            };
            Ok(Some(ContactCompliance {
                stiffness_n_per_m: k,
                damping_ns_per_m: b,
                restitution,
            }))
        }
        NormalContact::Rigid { error_reduction } if error_reduction == BULLET_DEFAULT_ERP => {
            Ok(None)
        }
        NormalContact::Rigid { error_reduction } => Err(BackendError::Unsupported {
            backend: BACKEND.into(),
            part: format!(
                "a rigid contact with error reduction {error_reduction} (this backend keeps Bullet's contact ERP, {BULLET_DEFAULT_ERP})"
            ),
        }),
    }
}

/// What a contact model does to the robot's contact: `None` keeps the behaviour without a model,
/// `Some(c)` sets the compliance `c` (`None` inside: Bullet's rigid contact).
///
/// # Errors
/// As [`compliance`].
pub fn model_compliance(
    model: Option<ContactModel>,
    m_eff: f64,
    h: f64,
) -> Result<Option<Option<ContactCompliance>>, BackendError> {
    match model {
        None => Ok(None),
        Some(ContactModel::Preset(Preset::Bullet)) => Ok(Some(None)),
        Some(m) => compliance(&m.parameters().normal, m_eff, h).map(Some),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compliant_contact_sinks_g_over_omega_squared_under_m_eff() {
        let n = NormalContact::Compliant {
            natural_frequency_hz: 40.0,
            damping_ratio: 0.3,
        };
        let c = compliance(&n, 0.08, 0.002).unwrap().unwrap();
        let omega = 2.0 * std::f64::consts::PI * 40.0;
        let sink = 0.08 * 9.81 / c.stiffness_n_per_m;
        assert!((sink - 9.81 / omega.powi(2)).abs() < 1e-15);
        let zeta = c.damping_ns_per_m / (2.0 * (c.stiffness_n_per_m * 0.08).sqrt());
        assert!((zeta - 0.3).abs() < 1e-12);
        // Critically damped: no rebound to give.
        let n = NormalContact::Compliant {
            natural_frequency_hz: 40.0,
            damping_ratio: 1.0,
        };
        assert_eq!(
            compliance(&n, 0.08, 0.002).unwrap().unwrap().restitution,
            0.0
        );
    }

    #[test]
    fn bullet_preset_is_rigid_and_other_erp_is_unsupported() {
        assert_eq!(
            model_compliance(Some(ContactModel::Preset(Preset::Bullet)), 0.08, 0.002).unwrap(),
            Some(None)
        );
        assert_eq!(model_compliance(None, 0.08, 0.002).unwrap(), None);
        let e = compliance(
            &NormalContact::Rigid {
                error_reduction: 0.5,
            },
            0.08,
            0.002,
        )
        .unwrap_err();
        assert!(matches!(e, BackendError::Unsupported { .. }), "{e}");
    }
}
