//! The contact-scene checks: an engine's contact scenes ([`ContactSceneSpec`]) against their
//! analytic answers, with the tolerances of [`ContactTolerances`] (stated per engine: the
//! uncalibrated engines differ).

use super::canonical_checks::simulate;
use super::{Outcome, fail};
use crate::canonical::{
    self, CanonicalBackend, CanonicalScene, ContactSceneKind, ContactSceneSpec, SceneComparison,
};
use crate::error::BackendError;

pub use crate::canonical::CONTACT_TIMESTEP_S;

/// Gravity of the contact checks (m/s^2).
const G: f64 = 9.81;

/// How far a backend may depart from the contact scenes' analytic answers: the largest
/// `|relative error|` per scene (for the sticking incline, the slip per frictionless slide).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactTolerances {
    /// Static sink.
    pub static_load: f64,
    /// Restitution.
    pub bounce: f64,
    /// Acceleration above the sticking angle.
    pub incline_slide: f64,
    /// Slip below it.
    pub incline_stick: f64,
    /// Friction force per weight.
    pub drag: f64,
    /// Lift angle at the step edge.
    pub step_edge: f64,
}

impl ContactTolerances {
    /// The tolerance of `kind`.
    pub fn of(&self, kind: ContactSceneKind) -> f64 {
        match kind {
            ContactSceneKind::StaticLoad => self.static_load,
            ContactSceneKind::Bounce => self.bounce,
            ContactSceneKind::InclineSlide => self.incline_slide,
            ContactSceneKind::InclineStick => self.incline_stick,
            ContactSceneKind::Drag => self.drag,
            ContactSceneKind::StepEdge => self.step_edge,
        }
    }
}

/// The default scene of `kind` simulated by `B` and compared with its analytic answer.
///
/// # Errors
/// [`BackendError`] from the engine; [`BackendError::Engine`] when the trajectory holds no
/// measurement.
pub fn contact_comparison<B: CanonicalBackend>(
    kind: ContactSceneKind,
    g: f64,
) -> Result<SceneComparison, BackendError> {
    let spec = ContactSceneSpec::default_of(kind);
    let traj = B::simulate(
        &CanonicalScene::Contact(spec),
        g,
        CONTACT_TIMESTEP_S,
        spec.duration_s,
    )?;
    canonical::compare_contact(&spec, g, &traj).ok_or_else(|| BackendError::Engine {
        backend: B::engine_name().into(),
        message: format!("the {} scene gave no measurement", kind.name()),
    })
}

/// The default contact scene of `kind` meets its analytic answer within `tol`.
///
/// # Errors
/// [`ConformanceFailure`](super::ConformanceFailure) with the measured and analytic values.
pub fn canonical_contact<B: CanonicalBackend>(
    kind: ContactSceneKind,
    tol: &ContactTolerances,
) -> Outcome {
    const C: &str = "canonical_contact";
    let spec = ContactSceneSpec::default_of(kind);
    let traj = simulate::<B>(
        C,
        &CanonicalScene::Contact(spec),
        CONTACT_TIMESTEP_S,
        spec.duration_s,
    )?;
    let c = canonical::compare_contact(&spec, G, &traj)
        .ok_or_else(|| fail(C, format!("{}: no measurement", kind.name())))?;
    let t = tol.of(kind);
    if c.relative_error.is_nan() || c.relative_error.abs() > t {
        return Err(fail(
            C,
            format!(
                "{} {}: {:.6} against the analytic {:.6} (relative error {:+.4}, tolerance {t})",
                kind.name(),
                c.quantity,
                c.measured,
                c.analytic,
                c.relative_error
            ),
        ));
    }
    Ok(())
}
