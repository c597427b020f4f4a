//! The physics conformance report: canonical scenes with analytic answers on every engine
//! (free fall, pendulum period, a box sliding to rest on a slope, a frictionless pendulum's energy
//! drift at several timesteps, the contact scenes of [`ContactSceneKind`]), and the rat twin's
//! servo step response and standing settling.
//!
//! The canonical scenes come from [`Engine::simulate_canonical`](rat_core::engine::Engine::simulate_canonical);
//! an engine that does not build them gets the twin's figures alone. The engines run in parallel
//! ([`jobs`]); [`render::conformance`](crate::render::conformance) writes the report.

use crate::error::EvalError;
use crate::jobs::{self, Engines};
use rat_core::canonical::{
    self, BodySample, CONTACT_TIMESTEP_S, CanonicalScene, ContactSceneKind, ContactSceneSpec,
    FreeFallSpec, PendulumSpec, SceneComparison, SlidingBoxSpec, StandingSettle, StepResponse,
};
use rat_core::engine::{EngineId, Registry};
use rat_core::scene::CompiledScene;
use rat_core::timing::Stopwatch;
use serde::Serialize;

/// Timesteps of the energy-drift sweep (s).
pub const DRIFT_TIMESTEPS: [f64; 4] = [0.0005, 0.001, 0.002, 0.004];

/// Builds and simulates a canonical scene with the engine `id` of `registry`, gravity `g` (m/s^2)
/// along `-z`, timestep `dt` (s), for `duration` (s): the body's state after every step, or `None`
/// when the engine does not build canonical scenes.
///
/// # Errors
/// [`EvalError::Registry`] for an engine the registry lacks, [`EvalError::Backend`] for engine
/// failures.
pub fn simulate(
    registry: &Registry,
    id: EngineId,
    scene: &CanonicalScene,
    g: f64,
    dt: f64,
    duration: f64,
) -> Result<Option<Vec<BodySample>>, EvalError> {
    Ok(registry
        .get(id)?
        .simulate_canonical(scene, g, dt, duration)
        .transpose()?)
}

/// One timestep of the energy-drift sweep.
#[derive(Debug, Clone, Serialize)]
pub struct DriftPoint {
    /// Timestep (s).
    pub timestep_s: f64,
    /// Largest `|E - E0| / (m g L)` over 10 s of swinging.
    pub energy_drift: f64,
    /// Pendulum period error against the exact period.
    pub period_relative_error: Option<f64>,
    /// Simulated steps per second of the simulating thread's CPU time.
    pub steps_per_second: f64,
}

/// Everything measured on one engine.
#[derive(Debug, Clone, Serialize)]
pub struct EngineConformance {
    /// Engine.
    pub backend: EngineId,
    /// Scene comparisons with their analytic answers (empty for an engine without canonical
    /// scenes).
    pub comparisons: Vec<SceneComparison>,
    /// Energy drift against timestep (empty for an engine without canonical scenes).
    pub drift: Vec<DriftPoint>,
    /// The contact scenes ([`ContactSceneSpec::default_of`]) with their analytic answers, under
    /// the engine's calibrated contact mapping (empty for an engine without canonical scenes).
    pub contact: Vec<SceneComparison>,
    /// The twin's LF knee (faithful twin: LF reel) step response (0.3 rad, in free flight).
    pub servo_step: StepResponse,
    /// The twin standing on flat ground.
    pub standing: StandingSettle,
    /// CPU seconds of the whole engine run.
    pub cpu_seconds: f64,
}

/// The conformance report.
#[derive(Debug, Clone, Serialize)]
pub struct ConformanceReport {
    /// Gravity used (m/s^2).
    pub gravity_mps2: f64,
    /// Per engine.
    pub engines: Vec<EngineConformance>,
}

/// The figures of the canonical scenes on one engine: comparisons, the drift sweep and the
/// contact scenes.
type CanonicalFigures = (Vec<SceneComparison>, Vec<DriftPoint>, Vec<SceneComparison>);

/// The canonical scenes on one engine (`None` when the engine does not build canonical scenes).
fn canonical_figures(
    registry: &Registry,
    id: EngineId,
    g: f64,
) -> Result<Option<CanonicalFigures>, EvalError> {
    let sim = |scene: &CanonicalScene, dt: f64, duration: f64| {
        simulate(registry, id, scene, g, dt, duration)
    };
    let mut comparisons = vec![];
    let ff = FreeFallSpec::default();
    let Some(traj) = sim(&CanonicalScene::FreeFall(ff), 0.002, 1.0)? else {
        return Ok(None);
    };
    comparisons.extend(canonical::compare_free_fall(&ff, g, &traj));
    let missing = || EvalError::Config {
        field: "engine",
        value: id.name().to_string(),
        reason: "builds the free fall but not every canonical scene",
    };
    let pend = PendulumSpec::default();
    let traj = sim(&CanonicalScene::Pendulum(pend), 0.002, 10.0)?.ok_or_else(missing)?;
    comparisons.extend(canonical::compare_pendulum_period(&pend, g, &traj));
    let slide = SlidingBoxSpec::default();
    let traj = sim(&CanonicalScene::SlidingBox(slide), 0.002, 2.0)?.ok_or_else(missing)?;
    match canonical::compare_sliding_box(&slide, g, &traj) {
        Some(c) => comparisons.push(c),
        None => {
            let analytic = slide.stopping_distance_m(g).unwrap_or(f64::NAN);
            let last = traj
                .last()
                .map(|s| (s.position - slide.initial_position()).dot(&slide.downhill()))
                .unwrap_or(f64::NAN);
            comparisons.push(SceneComparison {
                scene: "sliding_box",
                quantity: "distance after 2 s, never stopped (m)".into(),
                analytic,
                measured: last,
                relative_error: (last - analytic) / analytic,
            });
        }
    }
    let mut drift = vec![];
    for dt in DRIFT_TIMESTEPS {
        let w = Stopwatch::start();
        let traj = sim(&CanonicalScene::Pendulum(pend), dt, 10.0)?.ok_or_else(missing)?;
        let cpu = w.cpu_seconds();
        drift.push(DriftPoint {
            timestep_s: dt,
            energy_drift: canonical::pendulum_energy_drift(&pend, g, &traj).unwrap_or(f64::NAN),
            period_relative_error: canonical::compare_pendulum_period(&pend, g, &traj)
                .map(|c| c.relative_error),
            steps_per_second: (traj.len().saturating_sub(1)) as f64 / cpu.max(1e-9),
        });
    }
    let mut contact = vec![];
    for kind in ContactSceneKind::ALL {
        let spec = ContactSceneSpec::default_of(kind);
        let traj = sim(
            &CanonicalScene::Contact(spec),
            CONTACT_TIMESTEP_S,
            spec.duration_s,
        )?
        .ok_or_else(missing)?;
        contact.push(
            canonical::compare_contact(&spec, g, &traj).unwrap_or_else(|| {
                let (quantity, analytic) = spec.analytic(g);
                SceneComparison {
                    scene: kind.name(),
                    quantity: format!("{quantity}: no measurement"),
                    analytic,
                    measured: f64::NAN,
                    relative_error: f64::NAN,
                }
            }),
        );
    }
    Ok(Some((comparisons, drift, contact)))
}

/// Everything measured on one engine, the twin on `flat` (the robot of the report on flat ground).
fn run_engine(
    engines: &Engines<'_>,
    id: EngineId,
    flat: &CompiledScene,
) -> Result<EngineConformance, EvalError> {
    let watch = Stopwatch::start();
    let g = flat.robot().simulation.gravity_mps2;
    let (comparisons, drift, contact) =
        canonical_figures(engines.registry(), id, g)?.unwrap_or_default();
    let compiled = engines.compiled(id, flat)?;
    let servo_step = canonical::servo_step_response(compiled.backend()?, flat, 0.3, 0.3)?;
    let standing = canonical::standing_settle(compiled.backend()?, flat)?;
    Ok(EngineConformance {
        backend: id,
        comparisons,
        drift,
        contact,
        servo_step,
        standing,
        cpu_seconds: watch.cpu_seconds(),
    })
}

/// Runs the conformance scenes on every engine in `ids` (in parallel on up to `threads` workers),
/// with the twin of `flat`, a scene of the report's robot on flat ground (the shipped one:
/// `CompiledScene::shipped("flat")`).
///
/// # Errors
/// [`EvalError`] from an engine.
pub fn run(
    registry: &Registry,
    ids: &[EngineId],
    flat: &CompiledScene,
    threads: usize,
) -> Result<ConformanceReport, EvalError> {
    let engines = Engines::new(registry);
    let reports = jobs::run(&engines, threads, ids, |w, _, &id| {
        run_engine(w.engines(), id, flat)
    })?;
    Ok(ConformanceReport {
        gravity_mps2: flat.robot().simulation.gravity_mps2,
        engines: reports,
    })
}
