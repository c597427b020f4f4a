//! The cross-engine transfer report: every policy (trained on engine X, terrain T) and the
//! open-loop trot, evaluated on every engine and terrain with seeded start noise, compared with
//! the same policy on its reference engine (where it was trained; MuJoCo, the paper's engine, for
//! the trot).
//!
//! - [`jobs`]: the episodes, one job each on the shared runner ([`crate::jobs`]);
//! - [`metrics`]: the figures of a cell (policy, engine, terrain) against its reference;
//! - [`reading`]: the report's verdicts in words;
//! - [`render`]: Markdown, JSON and the SVG plots;
//! - [`replays`]: the notable cells (each policy's best and worst, engines disagreeing on pass or
//!   fail) and their 3D replays.

pub mod jobs;
pub mod metrics;
pub mod reading;
pub mod render;
pub mod replays;

pub use jobs::EpisodeRecord;
pub use metrics::{CellMetrics, RandomizationPair};

use crate::error::EvalError;
use crate::evaluate::{check_episodes, episode_scene};
use crate::policy::PolicySource;
use crate::report::ReportSpecs;
use rat_core::cluster::TimeCluster;
use rat_core::engine::{EngineId, Registry};
use rat_core::scene::CompiledScene;
use rat_core::spec::InitNoiseSpec;
use serde::Serialize;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct TransferConfig {
    /// Policies (the trot included if wanted).
    pub policies: Vec<PolicySource>,
    /// Engines (at least one); the first stands in as the reference of a policy whose own engine
    /// is not among them.
    pub engines: Vec<EngineId>,
    /// Robot, terrains (at least one) and the trot's env spec.
    pub specs: ReportSpecs,
    /// Episodes per cell (seeds `0..episodes`), at least 1.
    pub episodes: usize,
    /// RL steps per episode (`None`: the policy's env spec, 200).
    pub rl_steps: Option<u32>,
    /// Worker threads.
    pub threads: usize,
}

/// The whole transfer report.
#[derive(Debug, Clone, Serialize)]
pub struct TransferReport {
    /// Engines evaluated.
    pub backends: Vec<EngineId>,
    /// Terrains evaluated.
    pub terrains: Vec<String>,
    /// Episodes per cell.
    pub episodes: usize,
    /// The start noise of the episodes.
    pub init_noise: InitNoiseSpec,
    /// Every cell.
    pub cells: Vec<CellMetrics>,
    /// A short reading of the results.
    pub reading: Vec<String>,
    /// Policies evaluated both without and with domain randomisation (labels `X` and `X-dr`).
    pub randomization: Vec<RandomizationPair>,
    /// Wall time of the evaluation (s).
    pub wall_seconds: f64,
}

/// A cell of the report: a policy on an engine and terrain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellKey {
    /// Index into [`TransferConfig::policies`].
    pub policy: usize,
    /// The engine evaluated on.
    pub engine: EngineId,
    /// Index into the configuration's terrains.
    pub terrain: usize,
}

/// A finished evaluation: the report, and what its plots are drawn from.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The report.
    pub report: TransferReport,
    /// Every cell's episodes, in the order of `keys`.
    pub records: Vec<Vec<EpisodeRecord>>,
    /// The cells, policy-major, then engine, then terrain.
    pub keys: Vec<CellKey>,
    /// Each policy's time-cluster layout (its env spec on the configuration's robot).
    pub clusters: Vec<TimeCluster>,
}

/// The cells of `cfg`, policy-major, then engine, then terrain.
pub fn cells(cfg: &TransferConfig) -> Vec<CellKey> {
    let mut keys = vec![];
    for policy in 0..cfg.policies.len() {
        for &engine in &cfg.engines {
            for terrain in 0..cfg.specs.terrains.len() {
                keys.push(CellKey {
                    policy,
                    engine,
                    terrain,
                });
            }
        }
    }
    keys
}

/// The scene of every policy on every terrain: `[policy][terrain]` (see
/// [`episode_scene`]).
///
/// # Errors
/// [`EvalError::Spec`] for invalid specs.
pub fn scenes(cfg: &TransferConfig) -> Result<Vec<Vec<CompiledScene>>, EvalError> {
    cfg.policies
        .iter()
        .map(|p| {
            cfg.specs
                .terrains
                .iter()
                .map(|t| {
                    episode_scene(
                        &cfg.specs.scene(t),
                        p.env_spec(&cfg.specs.env),
                        cfg.rl_steps,
                    )
                })
                .collect()
        })
        .collect()
}

/// Evaluates every policy on every engine and terrain with the engines of `registry`.
///
/// # Errors
/// [`EvalError::Config`] without engines, terrains or episodes; [`EvalError`] from an engine, env
/// or policy.
pub fn evaluate(registry: &Registry, cfg: &TransferConfig) -> Result<Evaluation, EvalError> {
    let t0 = std::time::Instant::now();
    check_episodes(cfg.episodes)?;
    for (field, empty) in [
        ("engines", cfg.engines.is_empty()),
        ("terrains", cfg.specs.terrains.is_empty()),
    ] {
        if empty {
            return Err(EvalError::Config {
                field,
                value: "[]".into(),
                reason: "at least one",
            });
        }
    }
    for &id in &cfg.engines {
        registry.get(id)?;
    }
    let scenes = scenes(cfg)?;
    let keys = cells(cfg);
    let records = jobs::run_cells(registry, cfg, &scenes, &keys)?;
    let mut cells = metrics::cell_metrics(cfg, &keys, &records);
    metrics::fill_best_here(&mut cells);
    let report = TransferReport {
        backends: cfg.engines.clone(),
        terrains: cfg.specs.terrains.iter().map(|t| t.name.clone()).collect(),
        episodes: cfg.episodes,
        init_noise: InitNoiseSpec::evaluation(),
        reading: reading::reading(&cells),
        randomization: metrics::randomization_pairs(&cells),
        cells,
        wall_seconds: t0.elapsed().as_secs_f64(),
    };
    Ok(Evaluation {
        report,
        records,
        keys,
        clusters: scenes
            .iter()
            .filter_map(|per_terrain| per_terrain.first().map(CompiledScene::cluster))
            .collect(),
    })
}
