//! The physics conformance report: canonical scenes with analytic answers on every engine
//! (free fall, pendulum period, a box sliding to rest on a slope, a frictionless pendulum's energy
//! drift at several timesteps), and the rat twin's servo step response and standing settling.

use crate::backends::BackendKind;
use crate::error::BenchError;
use crate::plot::{self, Series};
use crate::with_backend;
use rat_core::canonical::{
    self, BodySample, CanonicalScene, FreeFallSpec, PendulumSpec, SceneComparison, SlidingBoxSpec,
    StandingSettle, StepResponse,
};
use rat_core::scene::CompiledScene;
use rat_core::timing::Stopwatch;
use rat_policies::checkpoint::atomic_write;
use serde::Serialize;
use std::path::Path;

/// Timesteps of the energy-drift sweep (s).
pub const DRIFT_TIMESTEPS: [f64; 4] = [0.0005, 0.001, 0.002, 0.004];

/// Builds and simulates a canonical scene on `kind`.
///
/// # Errors
/// [`BenchError::NotCompiled`] for a backend this build lacks, [`BenchError::Backend`] for engine
/// failures.
pub fn simulate(
    kind: BackendKind,
    scene: &CanonicalScene,
    g: f64,
    dt: f64,
    duration: f64,
) -> Result<Vec<BodySample>, BenchError> {
    use rat_core::canonical::CanonicalBackend;
    #[allow(unreachable_code, unused_variables)]
    let out: Result<Vec<BodySample>, BenchError> = match kind {
        #[cfg(feature = "rapier")]
        BackendKind::Rapier => Ok(rat_rapier::RapierBackend::simulate(scene, g, dt, duration)?),
        #[cfg(feature = "mujoco")]
        BackendKind::Mujoco => Ok(rat_mujoco::MujocoBackend::simulate(scene, g, dt, duration)?),
        #[cfg(feature = "pybullet")]
        BackendKind::Pybullet => Ok(rat_pybullet::PyBulletBackend::simulate(
            scene, g, dt, duration,
        )?),
        #[allow(unreachable_patterns)]
        other => Err(BenchError::NotCompiled {
            name: other.name().to_string(),
            compiled: BackendKind::compiled()
                .iter()
                .map(|k| k.name().to_string())
                .collect(),
        }),
    };
    out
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
    /// Simulated steps per second of wall time (thread CPU time).
    pub steps_per_second: f64,
}

/// Everything measured on one engine.
#[derive(Debug, Clone, Serialize)]
pub struct EngineConformance {
    /// Engine.
    pub backend: String,
    /// Scene comparisons with their analytic answers.
    pub comparisons: Vec<SceneComparison>,
    /// Energy drift against timestep.
    pub drift: Vec<DriftPoint>,
    /// The twin's LF knee step response (0.3 rad, in free flight).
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

fn run_engine(kind: BackendKind) -> Result<EngineConformance, BenchError> {
    let watch = Stopwatch::start();
    let g = rat_core::spec::RobotSpec::shipped().simulation.gravity_mps2;
    let mut comparisons = vec![];
    let ff = FreeFallSpec::default();
    let traj = simulate(kind, &CanonicalScene::FreeFall(ff), g, 0.002, 1.0)?;
    comparisons.extend(canonical::compare_free_fall(&ff, g, &traj));
    let pend = PendulumSpec::default();
    let traj = simulate(kind, &CanonicalScene::Pendulum(pend), g, 0.002, 10.0)?;
    comparisons.extend(canonical::compare_pendulum_period(&pend, g, &traj));
    let slide = SlidingBoxSpec::default();
    let traj = simulate(kind, &CanonicalScene::SlidingBox(slide), g, 0.002, 2.0)?;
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
        let traj = simulate(kind, &CanonicalScene::Pendulum(pend), g, dt, 10.0)?;
        let cpu = w.cpu_seconds();
        drift.push(DriftPoint {
            timestep_s: dt,
            energy_drift: canonical::pendulum_energy_drift(&pend, g, &traj).unwrap_or(f64::NAN),
            period_relative_error: canonical::compare_pendulum_period(&pend, g, &traj)
                .map(|c| c.relative_error),
            steps_per_second: (traj.len().saturating_sub(1)) as f64 / cpu.max(1e-9),
        });
    }
    let flat = CompiledScene::shipped("flat")?;
    let servo_step = with_backend!(kind, &flat, |b| Ok(canonical::servo_step_response(
        b, &flat, 0.3, 0.3
    )?))?;
    let standing = with_backend!(kind, &flat, |b| Ok(canonical::standing_settle(b, &flat)?))?;
    Ok(EngineConformance {
        backend: kind.name().to_string(),
        comparisons,
        drift,
        servo_step,
        standing,
        cpu_seconds: watch.cpu_seconds(),
    })
}

/// Runs the conformance scenes on every engine in `backends`.
///
/// # Errors
/// [`BenchError`] from an engine.
pub fn run(backends: &[BackendKind]) -> Result<ConformanceReport, BenchError> {
    let engines = backends
        .iter()
        .map(|&k| run_engine(k))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(ConformanceReport {
        gravity_mps2: rat_core::spec::RobotSpec::shipped().simulation.gravity_mps2,
        engines,
    })
}

fn opt(v: Option<f64>, d: usize) -> String {
    v.map(|x| format!("{x:.d$}")).unwrap_or_else(|| "-".into())
}

/// The Markdown report.
pub fn markdown(r: &ConformanceReport) -> String {
    let mut s = String::from(
        "# Physics conformance\n\nCanonical scenes built from the same specs on every engine and compared with their analytic answers; the rat twin's servo and standing behaviour.\n\n## Scenes against analytic answers\n\n| engine | scene | quantity | analytic | measured | relative error |\n|---|---|---|---:|---:|---:|\n",
    );
    for e in &r.engines {
        for c in &e.comparisons {
            s.push_str(&format!(
                "| {} | {} | {} | {:.5} | {:.5} | {:+.2} % |\n",
                e.backend,
                c.scene,
                c.quantity,
                c.analytic,
                c.measured,
                100.0 * c.relative_error
            ));
        }
    }
    s.push_str("\n## Energy drift of a frictionless pendulum (10 s, 1 rad release) against timestep\n\n| engine | timestep (s) | max drift (|dE| / m g L) | period error | steps/s (CPU) |\n|---|---:|---:|---:|---:|\n");
    for e in &r.engines {
        for d in &e.drift {
            s.push_str(&format!(
                "| {} | {} | {:.2e} | {} | {:.0} |\n",
                e.backend,
                d.timestep_s,
                d.energy_drift,
                d.period_relative_error
                    .map(|x| format!("{:+.3} %", 100.0 * x))
                    .unwrap_or_else(|| "-".into()),
                d.steps_per_second
            ));
        }
    }
    s.push_str("\n## The twin's servo (LF knee, 0.3 rad step, free flight) and standing\n\n| engine | rise time (ms) | overshoot | settling (ms) | steady error (mrad) | standing height (m) | settling (s) | final speed (mm/s) |\n|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for e in &r.engines {
        let st = &e.servo_step;
        s.push_str(&format!(
            "| {} | {} | {:.1} % | {} | {:.2} | {:.4} | {:.2} | {:.2} |\n",
            e.backend,
            opt(st.rise_time_s.map(|x| 1e3 * x), 1),
            100.0 * st.overshoot,
            opt(st.settling_time_s.map(|x| 1e3 * x), 0),
            1e3 * st.steady_error_rad,
            e.standing.height_m,
            e.standing.settling_time_s,
            1e3 * e.standing.final_speed_mps
        ));
    }
    s
}

/// Writes `report.md`, `report.json` and `energy_drift.svg` into `out`.
///
/// # Errors
/// [`BenchError`] for I/O or plotting failures.
pub fn write(out: &Path, r: &ConformanceReport) -> Result<(), BenchError> {
    std::fs::create_dir_all(out).map_err(|e| BenchError::Io {
        path: out.display().to_string(),
        source: e,
    })?;
    atomic_write(
        &out.join("report.json"),
        serde_json::to_string_pretty(r)
            .expect("serialises")
            .as_bytes(),
    )?;
    atomic_write(&out.join("report.md"), markdown(r).as_bytes())?;
    let drift: Vec<Series> = r
        .engines
        .iter()
        .map(|e| {
            Series::line(
                e.backend.clone(),
                e.drift
                    .iter()
                    .map(|d| (d.timestep_s.log10(), d.energy_drift.max(1e-16).log10()))
                    .collect(),
            )
        })
        .collect();
    plot::write_svg(
        &out.join("energy_drift.svg"),
        plot::lines_svg(
            "Frictionless pendulum: energy drift against timestep",
            "log10 timestep (s)",
            "log10 max |dE| / (m g L)",
            &drift,
        ),
    )?;
    let speed: Vec<Series> = r
        .engines
        .iter()
        .map(|e| {
            Series::line(
                e.backend.clone(),
                e.drift
                    .iter()
                    .map(|d| {
                        (
                            d.steps_per_second.log10(),
                            d.energy_drift.max(1e-16).log10(),
                        )
                    })
                    .collect(),
            )
        })
        .collect();
    plot::write_svg(
        &out.join("accuracy_vs_speed.svg"),
        plot::lines_svg(
            "Accuracy against speed (pendulum, 4 timesteps)",
            "log10 steps per CPU second",
            "log10 max |dE| / (m g L)",
            &speed,
        ),
    )?;
    Ok(())
}
