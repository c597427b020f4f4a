//! The canonical-scene checks: an engine's free fall, pendulum and sliding box against their
//! analytic answers ([`canonical`]), with the tolerances of [`CanonicalTolerances`].

use super::{ConformanceFailure, Outcome, backend_err, fail};
use crate::canonical::{
    self, BodySample, CanonicalBackend, CanonicalScene, FreeFallSpec, PendulumSpec, SlidingBoxSpec,
};
use crate::error::BackendError;

/// How far a backend may depart from the analytic answers of the canonical scenes (see
/// [`canonical`]); each figure is a relative error (dimensionless) unless named.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanonicalTolerances {
    /// Free fall for 1 s at dt = 2 ms: `|drop / (g t^2 / 2) - 1|`.
    pub free_fall: f64,
    /// Pendulum period over 6 s at dt = 1 ms: `|period / exact period - 1|`.
    pub pendulum_period: f64,
    /// Pendulum energy drift over the same run: `max |E(t) - E(0)| / (m g L)`.
    pub pendulum_energy_drift: f64,
    /// Sliding box at dt = 2 ms: `|stopping distance / (v0^2 / 2a) - 1|`.
    pub sliding_box: f64,
}

impl Default for CanonicalTolerances {
    /// 1 % on free fall and the period, 5 % of `m g L` of energy drift, 15 % on the stopping
    /// distance (soft-contact engines creep a little before they stick).
    fn default() -> Self {
        CanonicalTolerances {
            free_fall: 0.01,
            pendulum_period: 0.01,
            pendulum_energy_drift: 0.05,
            sliding_box: 0.15,
        }
    }
}

/// Gravity of the canonical checks (m/s^2, along `-z`).
const G: f64 = 9.81;

pub(super) fn simulate<B: CanonicalBackend>(
    check: &'static str,
    scene: &CanonicalScene,
    timestep_s: f64,
    duration_s: f64,
) -> Result<Vec<BodySample>, ConformanceFailure> {
    let traj = B::simulate(scene, G, timestep_s, duration_s).map_err(backend_err(check))?;
    let expected = ((duration_s / timestep_s).round() as usize).saturating_add(1);
    if traj.len() != expected {
        return Err(fail(
            check,
            format!(
                "{} samples for {duration_s} s at {timestep_s} s, expected {expected} (the initial \
                 state and one per step)",
                traj.len()
            ),
        ));
    }
    if let Some(s) = traj
        .iter()
        .find(|s| !(s.position.iter().chain(s.velocity.iter())).all(|v| v.is_finite()))
    {
        return Err(fail(
            check,
            format!("non-finite state at t = {} s: {s:?}", s.t),
        ));
    }
    Ok(traj)
}

fn within(check: &'static str, c: Option<canonical::SceneComparison>, tol: f64) -> Outcome {
    let c = c.ok_or_else(|| fail(check, "the trajectory gives no measurement"))?;
    if c.relative_error.abs() > tol {
        return Err(fail(
            check,
            format!(
                "{}: {:.6} against the analytic {:.6} (relative error {:+.4}, tolerance {tol})",
                c.quantity, c.measured, c.analytic, c.relative_error
            ),
        ));
    }
    Ok(())
}

/// The canonical free fall matches `g t^2 / 2` after 1 s.
///
/// # Errors
/// [`ConformanceFailure`] with the measured and analytic drops (m).
pub fn canonical_free_fall<B: CanonicalBackend>(tol: &CanonicalTolerances) -> Outcome {
    const C: &str = "canonical_free_fall";
    let s = FreeFallSpec::default();
    let traj = simulate::<B>(C, &CanonicalScene::FreeFall(s), 0.002, 1.0)?;
    within(C, canonical::compare_free_fall(&s, G, &traj), tol.free_fall)
}

/// The canonical pendulum starts at its initial angle, swings with the exact (elliptic) period and
/// keeps its energy.
///
/// # Errors
/// [`ConformanceFailure`] with the angle (rad), period (s) or drift (fraction of `m g L`).
pub fn canonical_pendulum<B: CanonicalBackend>(tol: &CanonicalTolerances) -> Outcome {
    const C: &str = "canonical_pendulum";
    let p = PendulumSpec::default();
    let traj = simulate::<B>(C, &CanonicalScene::Pendulum(p), 0.001, 6.0)?;
    let a0 = p.angle_of(&traj[0].position);
    if (a0 - p.initial_angle_rad).abs() > 1e-6 {
        return Err(fail(
            C,
            format!("starts at {a0:.6} rad, not {:.6} rad", p.initial_angle_rad),
        ));
    }
    within(
        C,
        canonical::compare_pendulum_period(&p, G, &traj),
        tol.pendulum_period,
    )?;
    let drift = canonical::pendulum_energy_drift(&p, G, &traj)
        .ok_or_else(|| fail(C, "no energy drift from an empty trajectory"))?;
    if drift > tol.pendulum_energy_drift {
        return Err(fail(
            C,
            format!(
                "energy drift {drift:.4} m g L over 6 s (tolerance {})",
                tol.pendulum_energy_drift
            ),
        ));
    }
    Ok(())
}

/// The canonical box sliding down a slope stops where Coulomb friction says, within 2 s.
///
/// # Errors
/// [`ConformanceFailure`] with the measured and analytic stopping distances (m), or when the box
/// never stops.
pub fn canonical_sliding_box<B: CanonicalBackend>(tol: &CanonicalTolerances) -> Outcome {
    const C: &str = "canonical_sliding_box";
    let b = SlidingBoxSpec::default();
    let traj = simulate::<B>(C, &CanonicalScene::SlidingBox(b), 0.002, 2.0)?;
    within(
        C,
        canonical::compare_sliding_box(&b, G, &traj),
        tol.sliding_box,
    )
}

/// Every argument [`check_simulate_arguments`](crate::canonical::check_simulate_arguments)
/// rejects (zero, negative or non-finite timestep or duration, non-finite gravity) is a
/// [`BackendError::Build`] from the backend, not a panic or a trajectory.
///
/// # Errors
/// [`ConformanceFailure`] naming the argument that was accepted or gave another error.
pub fn canonical_bad_arguments<B: CanonicalBackend>() -> Outcome {
    const C: &str = "canonical_bad_arguments";
    let scene = CanonicalScene::FreeFall(FreeFallSpec::default());
    let cases = [
        ("timestep 0 s", G, 0.0, 1.0),
        ("timestep -0.002 s", G, -0.002, 1.0),
        ("timestep NaN", G, f64::NAN, 1.0),
        ("duration 0 s", G, 0.002, 0.0),
        ("duration -1 s", G, 0.002, -1.0),
        ("duration infinite", G, 0.002, f64::INFINITY),
        ("gravity NaN", f64::NAN, 0.002, 1.0),
    ];
    for (what, g, dt, t) in cases {
        match B::simulate(&scene, g, dt, t) {
            Err(BackendError::Build { .. }) => {}
            Err(e) => return Err(fail(C, format!("{what}: {e}, not a build error"))),
            Ok(traj) => {
                return Err(fail(
                    C,
                    format!("{what} was accepted ({} samples)", traj.len()),
                ));
            }
        }
    }
    Ok(())
}
