//! Options of a PyBullet simulation: servo mode, contact compliance, constraint solver.

use crate::python::BACKEND;
use crate::servo::ServoMode;
use rat_core::error::BackendError;

/// A compliant (spring-damper) contact for the robot's links, Bullet's `contactStiffness` and
/// `contactDamping` (and its `restitution`), instead of its default rigid contact. The spec's
/// contact model compiles into one ([`crate::contact`]); set here in the options, it overrides the
/// spec's (measurements of how much of the difference to MuJoCo's soft contacts comes from
/// compliance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactCompliance {
    /// Contact stiffness (N/m).
    pub stiffness_n_per_m: f64,
    /// Contact damping (N s/m).
    pub damping_ns_per_m: f64,
    /// Bullet's restitution coefficient of the robot's links (0: Bullet's default, not set).
    pub restitution: f64,
}

/// Bullet's constraint solver (`setPhysicsEngineParameter(constraintSolverType=...)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ConstraintSolver {
    /// Sequential impulse (projected Gauss-Seidel), Bullet's default.
    #[default]
    SequentialImpulse,
    /// Dantzig's pivoting LCP solver (exact for the constraint set, slower).
    Dantzig,
}

impl ConstraintSolver {
    /// `"si"` or `"dantzig"`.
    pub fn name(self) -> &'static str {
        match self {
            ConstraintSolver::SequentialImpulse => "si",
            ConstraintSolver::Dantzig => "dantzig",
        }
    }
}

impl std::str::FromStr for ConstraintSolver {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "si" => Ok(ConstraintSolver::SequentialImpulse),
            "dantzig" => Ok(ConstraintSolver::Dantzig),
            _ => Err(format!(
                "unknown constraint solver `{s}`; use si or dantzig"
            )),
        }
    }
}

/// Options of a [`PyBulletBackend`](crate::PyBulletBackend).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PyBulletOptions {
    /// How the spec's servos run in Bullet (default [`ServoMode::Emulated`]).
    pub servo: ServoMode,
    /// Compliant robot contacts (default `None`: the spec's contact model, or Bullet's rigid contacts).
    pub contact_compliance: Option<ContactCompliance>,
    /// Bullet's constraint solver (default [`ConstraintSolver::Dantzig`]: sequential impulse does
    /// not converge on gram-scale links against the 0.3 kg trunk; see the crate docs).
    pub constraint_solver: ConstraintSolver,
    /// Bullet's constraint-solver iterations per step (default 200; pybullet's own default, 50, leaves the gram-scale legs' motors unconverged in stance: see the crate docs).
    pub solver_iterations: u32,
}

impl Default for PyBulletOptions {
    fn default() -> Self {
        PyBulletOptions {
            servo: ServoMode::default(),
            contact_compliance: None,
            constraint_solver: ConstraintSolver::Dantzig,
            solver_iterations: 200,
        }
    }
}

impl PyBulletOptions {
    /// Checks every option.
    ///
    /// # Errors
    /// [`BackendError::Invalid`] naming the first option out of its range.
    pub fn validate(&self) -> Result<(), BackendError> {
        if self.solver_iterations == 0 {
            return Err(BackendError::invalid(
                BACKEND,
                "solver_iterations",
                0,
                "must be at least 1",
            ));
        }
        if let Some(c) = self.contact_compliance {
            if !(c.stiffness_n_per_m.is_finite() && c.stiffness_n_per_m > 0.0) {
                return Err(BackendError::invalid(
                    BACKEND,
                    "contact_compliance.stiffness_n_per_m",
                    c.stiffness_n_per_m,
                    "must be positive and finite (N/m)",
                ));
            }
            if !(0.0..=1.0).contains(&c.restitution) {
                return Err(BackendError::invalid(
                    BACKEND,
                    "contact_compliance.restitution",
                    c.restitution,
                    "must lie in [0, 1]",
                ));
            }
            if !(c.damping_ns_per_m.is_finite() && c.damping_ns_per_m >= 0.0) {
                return Err(BackendError::invalid(
                    BACKEND,
                    "contact_compliance.damping_ns_per_m",
                    c.damping_ns_per_m,
                    "must be non-negative and finite (N s/m)",
                ));
            }
        }
        Ok(())
    }
}
