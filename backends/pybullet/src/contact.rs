//! The spec's contact model ([`ContactModel`]) compiled into Bullet: the robot links'
//! `contactStiffness`/`contactDamping` and the friction plan's pair rule.
//!
//! Mapping (the calibration of this engine, [`compliance`]):
//! - a compliant contact `(f, zeta)`, `omega = 2 pi f`, becomes Bullet's spring-damper contact
//!   `K = m_eff omega^2` (N/m), `B = 2 zeta m_eff omega` (N s/m) on every robot link, with the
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
}

/// This engine's calibration (identity until fitted on the contact scenes).
pub const CALIBRATION: Calibration = Calibration {
    stiffness_scale: 1.0,
};

/// Bullet's compliance for the spec's normal contact with the effective mass `m_eff` (kg):
/// `None` for Bullet's rigid contact.
///
/// # Errors
/// [`BackendError::Unsupported`] for a rigid contact with another error reduction than Bullet's.
pub fn compliance(
    normal: &NormalContact,
    m_eff: f64,
) -> Result<Option<ContactCompliance>, BackendError> {
    match *normal {
        NormalContact::Compliant {
            natural_frequency_hz,
            damping_ratio,
        } => {
            let omega = 2.0 * std::f64::consts::PI * natural_frequency_hz;
            Ok(Some(ContactCompliance {
                stiffness_n_per_m: CALIBRATION.stiffness_scale * m_eff * omega * omega,
                damping_ns_per_m: 2.0 * damping_ratio * m_eff * omega,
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
) -> Result<Option<Option<ContactCompliance>>, BackendError> {
    match model {
        None => Ok(None),
        Some(ContactModel::Preset(Preset::Bullet)) => Ok(Some(None)),
        Some(m) => compliance(&m.parameters().normal, m_eff).map(Some),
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
        let c = compliance(&n, 0.08).unwrap().unwrap();
        let omega = 2.0 * std::f64::consts::PI * 40.0;
        let sink = 0.08 * 9.81 / c.stiffness_n_per_m;
        assert!((sink - 9.81 / omega.powi(2)).abs() < 1e-15);
        let zeta = c.damping_ns_per_m / (2.0 * (c.stiffness_n_per_m * 0.08).sqrt());
        assert!((zeta - 0.3).abs() < 1e-12);
    }

    #[test]
    fn bullet_preset_is_rigid_and_other_erp_is_unsupported() {
        assert_eq!(
            model_compliance(Some(ContactModel::Preset(Preset::Bullet)), 0.08).unwrap(),
            Some(None)
        );
        assert_eq!(model_compliance(None, 0.08).unwrap(), None);
        let e = compliance(
            &NormalContact::Rigid {
                error_reduction: 0.5,
            },
            0.08,
        )
        .unwrap_err();
        assert!(matches!(e, BackendError::Unsupported { .. }), "{e}");
    }
}
