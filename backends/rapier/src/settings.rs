//! Solver settings of the Rapier backend: the defaults are the measured choice (see the crate
//! docs); the alternatives exist so the measurements can be repeated.

use rat_core::error::BackendError;

/// How the spec's position servo (`torque = clamp(kp (target - q) - kd qdot, +-limit)`) is
/// emulated with Rapier's force-based joint motor.
///
/// Rapier's motor is a soft velocity constraint that converges, at one substep `h`, to the
/// impulse `h clamp(kp (target - q_n) - (c + kp h) qdot_{n+1}, +-limit)`, with `q_n` the joint
/// angle at the start of the step, `qdot_{n+1}` the velocity at its end and `c` the motor's
/// damping coefficient. The law is chosen by the value of `c`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ServoLaw {
    /// MuJoCo's `position` actuator under its `implicitfast` integrator (the default): the
    /// position term is explicit, evaluated at `q_n`, the velocity term `kd` is implicit, at
    /// `qdot_{n+1}`. Obtained with `c = kd - kp h`, which cancels the motor's built-in `kp h`.
    /// Needs `kd > 0`; a spec with `kd = 0` is run with `kd = 1e-9 N m s/rad` (see
    /// [`Servo::effective_kd`](crate::Servo::effective_kd)).
    #[default]
    MujocoImplicitFast,
    /// Rapier's native backward-Euler PD, `c = kd`: both terms implicit, which adds a numerical
    /// damping of `kp h` (0.6 N m s/rad for the front servos at 2 ms) on top of `kd`.
    BackwardEuler,
}

/// Thresholds beyond which a step is declared diverged ([`BackendError::Diverged`] with
/// [`DivergenceReason::OutOfBounds`](rat_core::error::DivergenceReason::OutOfBounds)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DivergenceLimits {
    /// Largest linear speed of the trunk's centre of mass (m/s). The trotting robot moves at
    /// 0.2 m/s, a 1 m drop ends at 4.4 m/s.
    pub max_linear_speed_mps: f64,
    /// Largest angular speed of the trunk and of any joint (rad/s). A servo at its torque limit
    /// against the joint damping turns at about 40 rad/s.
    pub max_angular_speed_radps: f64,
    /// Deepest penetration of any robot collider into the terrain (m); the feet rest about
    /// 0.1 mm deep.
    pub max_penetration_m: f64,
}

impl Default for DivergenceLimits {
    fn default() -> Self {
        DivergenceLimits {
            max_linear_speed_mps: 25.0,
            max_angular_speed_radps: 250.0,
            max_penetration_m: 0.01,
        }
    }
}

/// How the faithful twin's MuJoCo contact softness ([`FaithfulDynamics`]) becomes Rapier's contact
/// natural frequency and damping ratio (see [`contact_softness`](crate::contact_softness)).
///
/// [`FaithfulDynamics`]: rat_core::model::FaithfulDynamics
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FaithfulContact {
    /// MuJoCo's stiffness in statics, `omega = sqrt(k d / (1 - d))`, critically damped: the same
    /// sink at rest as MuJoCo, as the tendon penalty (the default).
    #[default]
    StaticStiffness,
    /// MuJoCo's contact dynamics, `omega = sqrt(d k)`, damping ratio `sqrt(d) zeta`: the same
    /// response time, a sink `1 / (1 - d)` times deeper at rest (measurements only).
    DynamicFrequency,
    /// Ignore the twin's softness and use [`RapierSettings::contact_natural_frequency_hz`] and
    /// [`RapierSettings::contact_damping_ratio`] (measurements only).
    Settings,
}

/// Rapier solver settings used by [`RapierBackend`](crate::RapierBackend).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RapierSettings {
    /// Substeps per physics step (`IntegrationParameters::num_solver_iterations`); each substep
    /// lasts `dt / substeps`.
    pub substeps: usize,
    /// Projected Gauss-Seidel sweeps per substep (`num_internal_pgs_iterations`).
    pub pgs_iterations: usize,
    /// Bias-free stabilisation sweeps per substep (`num_internal_stabilization_iterations`).
    pub stabilization_iterations: usize,
    /// Rapier's `length_unit` (m): scales its slop (5 mm x unit), contact prediction distance
    /// (2 cm x unit) and other tolerances, which default to human-sized objects.
    pub length_unit_m: f64,
    /// Rapier's contact recycling: reuse contact points while a pair moves less than
    /// `5 cm x length_unit`. Off, so that the contact sensors are exact at every step.
    pub contact_recycling: bool,
    /// Natural frequency of the contact constraints with the terrain (Hz), Rapier's
    /// `static_contact_softness`. The faithful twin's own softness replaces it and
    /// [`contact_damping_ratio`](Self::contact_damping_ratio) unless
    /// [`faithful_contact`](Self::faithful_contact) is [`FaithfulContact::Settings`].
    pub contact_natural_frequency_hz: f64,
    /// Damping ratio of the contact constraints with the terrain.
    pub contact_damping_ratio: f64,
    /// Solve friction in the biased (position-correcting) pass too, not only in the bias-free
    /// stabilisation pass: Rapier integrates positions after the biased pass, so without it a
    /// loaded foot slides during every step.
    pub friction_in_bias_pass: bool,
    /// Servo emulation.
    pub servo_law: ServoLaw,
    /// Mount the trunk on a fixed stand (a fixed multibody root) instead of a free joint: a test
    /// bench for the servos, where the legs move and the trunk stays where `reset` puts it.
    pub fixed_trunk: bool,
    /// Divergence thresholds.
    pub divergence: DivergenceLimits,
    /// The faithful twin's contact softness mapping (unused by the rigid twin).
    pub faithful_contact: FaithfulContact,
}

impl Default for RapierSettings {
    /// 1 substep x 4 PGS sweeps, `length_unit` 0.1 m, no contact recycling, Rapier's default
    /// static contact softness (60 Hz, damping ratio 10), friction in the biased pass, the MuJoCo
    /// servo law, a free trunk.
    fn default() -> Self {
        RapierSettings {
            substeps: 1,
            pgs_iterations: 4,
            stabilization_iterations: 1,
            length_unit_m: 0.1,
            contact_recycling: false,
            contact_natural_frequency_hz: 60.0,
            contact_damping_ratio: 10.0,
            friction_in_bias_pass: true,
            servo_law: ServoLaw::MujocoImplicitFast,
            fixed_trunk: false,
            divergence: DivergenceLimits::default(),
            faithful_contact: FaithfulContact::StaticStiffness,
        }
    }
}

impl RapierSettings {
    /// Checks that every setting is usable.
    ///
    /// # Errors
    /// [`BackendError::Invalid`] naming the first bad setting, its value and its range.
    pub fn validate(&self) -> Result<(), BackendError> {
        let bad = |field: &str, value: &dyn std::fmt::Display, reason: &str| {
            Err(BackendError::invalid(crate::NAME, field, value, reason))
        };
        if self.substeps == 0 {
            return bad("substeps", &0, "must be at least 1");
        }
        if self.pgs_iterations == 0 {
            return bad("pgs_iterations", &0, "must be at least 1");
        }
        for (field, v) in [
            ("length_unit_m", self.length_unit_m),
            (
                "contact_natural_frequency_hz",
                self.contact_natural_frequency_hz,
            ),
            (
                "divergence.max_linear_speed_mps",
                self.divergence.max_linear_speed_mps,
            ),
            (
                "divergence.max_angular_speed_radps",
                self.divergence.max_angular_speed_radps,
            ),
            (
                "divergence.max_penetration_m",
                self.divergence.max_penetration_m,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, &v, "must be positive and finite");
            }
        }
        if !(self.contact_damping_ratio.is_finite() && self.contact_damping_ratio >= 0.0) {
            return bad(
                "contact_damping_ratio",
                &self.contact_damping_ratio,
                "must be non-negative and finite",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        RapierSettings::default().validate().unwrap();
        let s = RapierSettings {
            pgs_iterations: 0,
            ..RapierSettings::default()
        };
        assert_eq!(
            s.validate().unwrap_err(),
            BackendError::invalid("rapier", "pgs_iterations", 0, "must be at least 1")
        );
        let s = RapierSettings {
            length_unit_m: f64::NAN,
            ..RapierSettings::default()
        };
        assert!(
            s.validate()
                .unwrap_err()
                .to_string()
                .contains("length_unit_m")
        );
        let mut s = RapierSettings::default();
        s.divergence.max_penetration_m = -1.0;
        assert!(
            s.validate()
                .unwrap_err()
                .to_string()
                .contains("max_penetration_m")
        );
    }
}
