//! The main job (`rat-bench report`): conformance scenes, the open-loop trot and the shipped
//! policies on every compiled engine and terrain, and the trot's own tables.

use crate::backends::BackendKind;
use crate::error::BenchError;
use crate::evaluate::{EvalConfig, EvalPolicy, evaluate};
use crate::run::{RolloutReport, rollout_report};
use crate::with_backend;
use rat_core::scene::CompiledScene;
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
    let mut env_spec = EnvSpec::shipped();
    env_spec.episode.max_rl_steps = u32::try_from(rl_steps).map_err(|_| BenchError::Argument {
        arg: "--rl-steps",
        message: format!("{rl_steps} does not fit in 32 bits"),
    })?;
    let mut out = vec![];
    for &kind in backends {
        for name in TerrainSpec::NAMES {
            let scene = CompiledScene::new(Scene::shipped(name)?, env_spec.clone())?;
            let mut policy = OpenLoopTrot::default();
            let r: RolloutReport = with_backend!(kind, &scene, |b| rollout_report(
                b,
                &scene,
                &mut policy,
                "trot",
                0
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
/// every backend: [`evaluate`] of [`EvalPolicy::trot`], one row per
/// backend and terrain.
///
/// # Errors
/// [`BenchError`] when a backend cannot be built or a rollout fails, or `rl_steps` does not fit
/// in 32 bits.
pub fn trot_stats(
    backends: &[BackendKind],
    episodes: usize,
    rl_steps: u64,
) -> Result<Vec<TrotStats>, BenchError> {
    let rl_steps = u32::try_from(rl_steps).map_err(|_| BenchError::Argument {
        arg: "--rl-steps",
        message: format!("{rl_steps} does not fit in 32 bits"),
    })?;
    let mut out = vec![];
    for &kind in backends {
        for name in TerrainSpec::NAMES {
            let cfg = EvalConfig {
                backend: kind,
                terrain: name.to_string(),
                episodes,
                first_seed: 0,
                rl_steps: Some(rl_steps),
                threads: 1,
            };
            let s = evaluate(&[EvalPolicy::trot()], &cfg)?.remove(0);
            let n = s.per_episode.len().max(1) as f64;
            out.push(TrotStats {
                backend: s.backend,
                terrain: s.terrain,
                episodes: s.episodes,
                pass_rate: s.pass_rate,
                fall_rate: s.fall_rate,
                mean_distance_m: s.mean_distance_m,
                std_distance_m: s.std_distance_m,
                mean_speed_mps: s.per_episode.iter().map(|e| e.mean_speed_mps).sum::<f64>() / n,
                distances_m: s.per_episode.iter().map(|e| e.distance_m).collect(),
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

/// What the main job (`rat-bench report`) runs.
#[derive(Debug, Clone)]
pub struct MainJobConfig {
    /// Engines (every compiled one by default).
    pub backends: Vec<BackendKind>,
    /// Directory of shipped policies (`*/policy.json`); a missing directory means the trot alone.
    pub policies: std::path::PathBuf,
    /// Episodes per policy, engine and terrain (seeds `0..episodes`, evaluation start noise).
    pub episodes: usize,
    /// RL steps per episode (`None`: each policy's env spec, 200).
    pub rl_steps: Option<u32>,
    /// Worker threads for the transfer evaluation.
    pub threads: usize,
    /// Output directory: `conformance/` and `transfer/` are written under it.
    pub out: std::path::PathBuf,
}

/// Both reports of the main job.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MainJob {
    /// The physics conformance report (written to `out/conformance`).
    pub conformance: crate::conformance::ConformanceReport,
    /// The transfer report: trot and shipped policies on every engine (written to `out/transfer`).
    pub transfer: crate::transfer::TransferReport,
    /// Wall time of the whole job (s).
    pub wall_seconds: f64,
}

/// The main job: the conformance scenes, then the open-loop trot and every shipped policy on every
/// engine and terrain; writes both reports (Markdown, JSON, SVG) under `cfg.out`.
///
/// # Errors
/// [`BenchError`] when an engine cannot be built, a policy file is corrupt, an evaluation fails or
/// a report cannot be written.
pub fn main_job(cfg: &MainJobConfig) -> Result<MainJob, BenchError> {
    let start = std::time::Instant::now();
    if cfg.backends.is_empty() {
        return Err(BenchError::Argument {
            arg: "--backends",
            message: "no engine selected".into(),
        });
    }
    let conformance = crate::conformance::run(&cfg.backends)?;
    crate::conformance::write(&cfg.out.join("conformance"), &conformance)?;
    let mut policies = vec![crate::transfer::PolicySource::trot()];
    if cfg.policies.is_dir() {
        policies.extend(crate::transfer::discover_policies(&cfg.policies)?);
    }
    let tcfg = crate::transfer::TransferConfig {
        policies,
        backends: cfg.backends.clone(),
        terrains: TerrainSpec::NAMES.iter().map(|s| s.to_string()).collect(),
        episodes: cfg.episodes,
        rl_steps: cfg.rl_steps,
        threads: cfg.threads,
    };
    let (transfer, records, keys) = crate::transfer::evaluate(&tcfg)?;
    crate::transfer::write(&cfg.out.join("transfer"), &transfer, &tcfg, &records, &keys)?;
    Ok(MainJob {
        conformance,
        transfer,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

/// The main job's summary: one row per policy and engine, one column per terrain with the pass
/// rate and mean forward distance (m), then the conformance figures per engine.
pub fn main_job_summary(job: &MainJob) -> String {
    let t = &job.transfer;
    let mut s = format!(
        "Policies x engines x terrains: pass rate / mean forward distance (m) over {} episodes (seeded start noise)\n\n| policy | engine |",
        t.episodes
    );
    for terrain in &t.terrains {
        s.push_str(&format!(" {terrain} |"));
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---:|".repeat(t.terrains.len()));
    s.push('\n');
    let mut rows: Vec<(&str, &str)> = vec![];
    for c in &t.cells {
        if !rows.contains(&(c.policy.as_str(), c.target_backend.as_str())) {
            rows.push((c.policy.as_str(), c.target_backend.as_str()));
        }
    }
    for (policy, engine) in rows {
        s.push_str(&format!("| {policy} | {engine} |"));
        for terrain in &t.terrains {
            match t
                .cells
                .iter()
                .find(|c| c.policy == policy && c.target_backend == engine && &c.terrain == terrain)
            {
                Some(c) => s.push_str(&format!(" {:.2} / {:.2} |", c.pass_rate, c.mean_distance_m)),
                None => s.push_str(" - |"),
            }
        }
        s.push('\n');
    }
    s.push_str(
        "\n| engine | free fall | pendulum period | sliding box | energy drift at 2 ms | servo rise (ms) | overshoot | standing height (m) |\n|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for e in &job.conformance.engines {
        let err = |scene: &str| {
            e.comparisons
                .iter()
                .find(|c| c.scene == scene)
                .map(|c| format!("{:+.2} %", 100.0 * c.relative_error))
                .unwrap_or_else(|| "-".into())
        };
        let drift = e
            .drift
            .iter()
            .find(|d| (d.timestep_s - 0.002).abs() < 1e-12)
            .map(|d| format!("{:.2e}", d.energy_drift))
            .unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} % | {:.4} |\n",
            e.backend,
            err("free_fall"),
            err("pendulum"),
            err("sliding_box"),
            drift,
            e.servo_step
                .rise_time_s
                .map(|t| format!("{:.1}", 1e3 * t))
                .unwrap_or_else(|| "-".into()),
            100.0 * e.servo_step.overshoot,
            e.standing.height_m,
        ));
    }
    s.push_str(&format!("\nWall time: {:.0} s\n", job.wall_seconds));
    s
}
