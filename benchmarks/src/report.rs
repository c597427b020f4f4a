//! The main job's summary: the open-loop trot on every terrain and compiled backend.

use crate::backends::BackendKind;
use crate::error::BenchError;
use crate::run::{RolloutReport, rollout_report};
use crate::with_backend;
use rat_core::spec::{EnvSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;

/// Runs the open-loop trot (a = 1, 200 RL steps, seed 0) on every shipped terrain for each backend.
///
/// # Errors
/// [`BenchError`] when a backend cannot be built or a rollout fails.
pub fn trot_table(
    backends: &[BackendKind],
    rl_steps: u64,
) -> Result<Vec<RolloutReport>, BenchError> {
    let env_spec = EnvSpec::shipped();
    let mut out = vec![];
    for &kind in backends {
        for name in TerrainSpec::NAMES {
            let scene = Scene::shipped(name)?;
            let mut policy = OpenLoopTrot::default();
            let r: RolloutReport = with_backend!(kind, &scene, |b| rollout_report(
                b,
                &scene,
                &env_spec,
                &mut policy,
                "trot",
                0,
                rl_steps
            ))?;
            out.push(r);
        }
    }
    Ok(out)
}

/// Formats reports as a Markdown table.
pub fn markdown_table(rows: &[RolloutReport]) -> String {
    let mut s = String::from(
        "| backend | terrain | policy | distance (m) | mean speed (m/s) | passed | ended | wall (s) |\n|---|---|---|---:|---:|---|---|---:|\n",
    );
    for r in rows {
        let m = &r.summary;
        let ended = m.termination.clone().unwrap_or_else(|| {
            if m.truncated {
                "time limit".into()
            } else {
                "-".into()
            }
        });
        s.push_str(&format!(
            "| {} | {} | {} | {:.3} | {:.3} | {} | {} | {:.2} |\n",
            r.backend,
            r.terrain,
            r.policy,
            m.distance_m,
            m.mean_speed_mps,
            m.passed,
            ended,
            r.wall_seconds
        ));
    }
    s
}

/// The trot's outcome over several seeded episodes on one backend and terrain.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrotStats {
    /// Backend.
    pub backend: String,
    /// Terrain.
    pub terrain: String,
    /// Episodes run (seeds 0..episodes).
    pub episodes: usize,
    /// Fraction of episodes that crossed the finish line.
    pub pass_rate: f64,
    /// Fraction of episodes that ended in a fall.
    pub fall_rate: f64,
    /// Mean forward distance (m).
    pub mean_distance_m: f64,
    /// Standard deviation of the forward distance (m).
    pub std_distance_m: f64,
    /// Mean of the episodes' mean speeds (m/s).
    pub mean_speed_mps: f64,
    /// Every episode's distance (m).
    pub distances_m: Vec<f64>,
}

/// Runs the open-loop trot for `episodes` seeds with the evaluation noise
/// ([`InitNoiseSpec::evaluation`](rat_core::spec::InitNoiseSpec::evaluation)) on every terrain of
/// every backend.
///
/// # Errors
/// [`BenchError`] when a backend cannot be built or a rollout fails.
pub fn trot_stats(
    backends: &[BackendKind],
    episodes: usize,
    rl_steps: u64,
) -> Result<Vec<TrotStats>, BenchError> {
    let mut env_spec = EnvSpec::shipped();
    env_spec.episode.init_noise = rat_core::spec::InitNoiseSpec::evaluation();
    let mut out = vec![];
    for &kind in backends {
        for name in TerrainSpec::NAMES {
            let scene = Scene::shipped(name)?;
            let mut runs = vec![];
            for seed in 0..episodes as u64 {
                let mut policy = OpenLoopTrot::default();
                let r: RolloutReport = with_backend!(kind, &scene, |b| rollout_report(
                    b,
                    &scene,
                    &env_spec,
                    &mut policy,
                    "trot",
                    seed,
                    rl_steps
                ))?;
                runs.push(r);
            }
            let n = runs.len().max(1) as f64;
            let d: Vec<f64> = runs.iter().map(|r| r.summary.distance_m).collect();
            let mean = d.iter().sum::<f64>() / n;
            let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
            out.push(TrotStats {
                backend: kind.name().to_string(),
                terrain: name.to_string(),
                episodes: runs.len(),
                pass_rate: runs.iter().filter(|r| r.summary.passed).count() as f64 / n,
                fall_rate: runs
                    .iter()
                    .filter(|r| r.summary.termination.as_deref() == Some("fell"))
                    .count() as f64
                    / n,
                mean_distance_m: mean,
                std_distance_m: var.sqrt(),
                mean_speed_mps: runs.iter().map(|r| r.summary.mean_speed_mps).sum::<f64>() / n,
                distances_m: d,
            });
        }
    }
    Ok(out)
}

/// Formats [`TrotStats`] as a Markdown table.
pub fn stats_table(rows: &[TrotStats]) -> String {
    let mut s = String::from(
        "| backend | terrain | episodes | pass rate | fall rate | distance (m) | speed (m/s) |\n|---|---|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {:.2} | {:.2} | {:.2} +- {:.2} | {:.3} |\n",
            r.backend,
            r.terrain,
            r.episodes,
            r.pass_rate,
            r.fall_rate,
            r.mean_distance_m,
            r.std_distance_m,
            r.mean_speed_mps
        ));
    }
    s
}
