//! The spec's contact model ([`ContactModel`]) compiled into Rapier: the contact constraints'
//! natural frequency and damping ratio (`static_contact_softness`, the terrain being static), and
//! the colliders' friction combine rule.
//!
//! Mapping (the calibration of this engine, [`softness`]):
//! - a compliant contact `(f, zeta)` becomes Rapier's `(CALIBRATION.frequency_scale x f,
//!   zeta)`: Rapier's soft contact is an implicit spring-damper per unit effective mass
//!   (`erp = h omega / (h omega + 2 zeta)`, `cfm` such that the static sink beyond the allowed
//!   error is `g / omega^2`), the canonical form itself;
//! - a rigid contact with error reduction `beta` becomes a 1 kHz spring whose damping ratio gives
//!   Rapier's error reduction `beta` at the substep `h`: `zeta = h omega (1 - beta) / (2 beta)`
//!   (constraint force mixing about `1e-3`);
//! - the friction combine rules are all Rapier's own (`Max`, `Min`, `Multiply`, `Average`);
//! - what has no equivalent: the friction cone (the robot is a multibody, whose contacts Rapier
//!   0.36 always solves with its Coulomb model, whatever `IntegrationParameters::friction_model`
//!   says) and MuJoCo's no-slip iterations; Rapier's allowed linear error (`length_unit` x 1 mm,
//!   0.1 mm here) adds to every static sink.
//!
//! `Preset::Rapier` is exactly the settings' contact (`RapierSettings`), the behaviour without a
//! model, also on the faithful twin; other presets go through the mapping.

use crate::rapier::prelude::CoefficientCombineRule;
use rat_core::spec::{ContactModel, Friction, FrictionCombine, NormalContact};

/// The fitted constants of Rapier's contact mapping (see [`softness`] and [`restitution`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Rapier natural frequency per unit of the spec's natural frequency.
    pub frequency_scale: f64,
    /// Rapier restitution coefficient per unit of the spec's restitution.
    pub restitution_scale: f64,
}

/// No calibration: the spring-damper as Rapier's contact softness, no restitution.
pub const UNCALIBRATED: Calibration = Calibration {
    frequency_scale: 1.0,
    restitution_scale: 0.0,
};

/// This engine's calibration, fitted on the contact scenes
/// (`cargo run -p rat-rapier --example contact_calibration`).
pub const CALIBRATION: Calibration = Calibration {
    frequency_scale: 1.0,
    restitution_scale: 1.0,
};

/// Rapier's restitution coefficient for the spec's normal contact (combined by `Max` with the
/// terrain's 0): Rapier's soft contact removes the approach velocity and only corrects the
/// penetration (it does not rebound, whatever its damping ratio: measured restitution 0 at
/// damping ratio 0.2), so the spring-damper's rebound is given as Rapier's restitution,
/// `restitution_scale x` [`NormalContact::restitution`].
pub fn restitution(normal: &NormalContact, c: &Calibration) -> f64 {
    (c.restitution_scale * normal.restitution()).clamp(0.0, 1.0)
}

/// Natural frequency (Hz) Rapier runs a rigid contact at.
pub const RIGID_FREQUENCY_HZ: f64 = 1000.0;

/// Rapier's `(natural frequency in Hz, damping ratio)` for the spec's normal contact at the
/// substep `h` (s), under [`CALIBRATION`].
pub fn softness(normal: &NormalContact, h: f64) -> (f64, f64) {
    match *normal {
        NormalContact::Compliant {
            natural_frequency_hz,
            damping_ratio,
        } => (
            CALIBRATION.frequency_scale * natural_frequency_hz,
            damping_ratio,
        ),
        NormalContact::Rigid { error_reduction } => {
            let omega = 2.0 * std::f64::consts::PI * RIGID_FREQUENCY_HZ;
            (
                RIGID_FREQUENCY_HZ,
                h * omega * (1.0 - error_reduction) / (2.0 * error_reduction),
            )
        }
    }
}

/// Rapier's combine rule for the spec's.
pub fn combine_rule(rule: FrictionCombine) -> CoefficientCombineRule {
    match rule {
        FrictionCombine::Max => CoefficientCombineRule::Max,
        FrictionCombine::Min => CoefficientCombineRule::Min,
        FrictionCombine::Multiply => CoefficientCombineRule::Multiply,
        FrictionCombine::Average => CoefficientCombineRule::Average,
    }
}

/// The pair rule of a contact model (the spec's default without one).
pub fn model_combine(model: Option<ContactModel>) -> FrictionCombine {
    model.map_or(Friction::COMBINE, |m| m.parameters().combine)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_contact_has_the_requested_error_reduction() {
        let h = 0.002;
        let (hz, zeta) = softness(
            &NormalContact::Rigid {
                error_reduction: 0.2,
            },
            h,
        );
        let omega = 2.0 * std::f64::consts::PI * hz;
        let erp = h * omega / (h * omega + 2.0 * zeta);
        assert!((erp - 0.2).abs() < 1e-12, "{erp}");
    }
}
