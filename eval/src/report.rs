//! The main job (`rat-bench report`): the conformance scenes, then the open-loop trot and every
//! policy of a directory on every engine and terrain; and the trot's own tables.
//!
//! Everything runs with the engines of a [`Registry`], so an engine a crate registers itself is
//! reported like the built-in ones.

use crate::conformance::{self, ConformanceReport};
use crate::error::EvalError;
use crate::evaluate::{EvalConfig, EvalStats, check_episodes, evaluate};
use crate::policy::{PolicySource, discover_policies};
use crate::render;
use crate::rollout::{RolloutReport, rollout_report};
use crate::transfer::{self, TransferConfig, TransferReport};
use rat_core::engine::{EngineId, Registry};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;
use serde::Serialize;
use std::path::PathBuf;

/// The specs a report runs: a robot, its terrains and the trot's env spec (the shipped ones by
/// default).
#[derive(Debug, Clone, PartialEq)]
pub struct ReportSpecs {
    /// The robot.
    pub robot: RobotSpec,
    /// The terrains, in report order.
    pub terrains: Vec<TerrainSpec>,
    /// The env spec of the open-loop trot (policy files bring their own).
    pub env: EnvSpec,
}

impl ReportSpecs {
    /// The shipped robot on every shipped terrain with the shipped env spec.
    pub fn shipped() -> ReportSpecs {
        ReportSpecs {
            robot: RobotSpec::shipped(),
            terrains: TerrainSpec::NAMES
                .iter()
                .map(|n| TerrainSpec::named(n).expect("the shipped terrains parse"))
                .collect(),
            env: EnvSpec::shipped(),
        }
    }

    /// The robot on `terrain`.
    pub fn scene(&self, terrain: &TerrainSpec) -> Scene {
        Scene {
            robot: self.robot.clone(),
            terrain: terrain.clone(),
        }
    }

    /// The robot on flat ground with the trot's env spec, where the conformance report puts the
    /// twin.
    ///
    /// # Errors
    /// [`EvalError::Spec`] if the specs do not compile.
    pub fn flat(&self) -> Result<CompiledScene, EvalError> {
        Ok(CompiledScene::new(
            self.scene(&TerrainSpec::named("flat")?),
            self.env.clone(),
        )?)
    }
}

/// Runs the open-loop trot (`a = 1`, `rl_steps` RL steps, seed 0, the env spec's start noise) on
/// every terrain of `specs` for each engine; one row per engine and terrain.
///
/// # Errors
/// [`EvalError`] when an engine cannot be built or a rollout fails.
pub fn trot_table(
    registry: &Registry,
    engines: &[EngineId],
    specs: &ReportSpecs,
    rl_steps: u32,
) -> Result<Vec<RolloutReport>, EvalError> {
    let mut env = specs.env.clone();
    env.episode.max_rl_steps = rl_steps;
    let mut out = vec![];
    for &id in engines {
        for terrain in &specs.terrains {
            let scene = CompiledScene::new(specs.scene(terrain), env.clone())?;
            let compiled = registry.compile(id, &scene)?;
            out.push(rollout_report(
                compiled.as_ref(),
                &mut OpenLoopTrot::default(),
                "trot",
                0,
            )?);
        }
    }
    Ok(out)
}

/// The open-loop trot over seeds `0..episodes` with the evaluation start noise on every terrain of
/// every engine: [`evaluate`] of [`PolicySource::trot`] on `threads` workers, one row per engine
/// and terrain (see [`render::tables::TrotStatsRow`] for its JSON view).
///
/// # Errors
/// [`EvalError`] when an engine cannot be built or a rollout fails; [`EvalError::Config`] for zero
/// episodes.
pub fn trot_stats(
    registry: &Registry,
    engines: &[EngineId],
    specs: &ReportSpecs,
    episodes: usize,
    rl_steps: u32,
    threads: usize,
) -> Result<Vec<EvalStats>, EvalError> {
    let mut out = vec![];
    for &id in engines {
        for terrain in &specs.terrains {
            let cfg = EvalConfig {
                engine: id,
                scene: specs.scene(terrain),
                env: specs.env.clone(),
                episodes,
                first_seed: 0,
                rl_steps: Some(rl_steps),
                threads,
            };
            out.extend(evaluate(registry, &[PolicySource::trot()], &cfg)?);
        }
    }
    Ok(out)
}

/// What the main job (`rat-bench report`) runs.
#[derive(Debug, Clone)]
pub struct MainJobConfig {
    /// Engines (at least one).
    pub engines: Vec<EngineId>,
    /// Robot, terrains and the trot's env spec.
    pub specs: ReportSpecs,
    /// Directory of policies (`*/policy.json`, `*.json`); a missing directory means the trot alone.
    pub policies: PathBuf,
    /// Episodes per policy, engine and terrain (seeds `0..episodes`, evaluation start noise), at
    /// least 1.
    pub episodes: usize,
    /// RL steps per episode (`None`: each policy's env spec, 200).
    pub rl_steps: Option<u32>,
    /// Worker threads.
    pub threads: usize,
    /// Output directory: `conformance/` and `transfer/` are written under it.
    pub out: PathBuf,
}

/// Both reports of the main job.
#[derive(Debug, Clone, Serialize)]
pub struct MainJob {
    /// The physics conformance report (written to `out/conformance`).
    pub conformance: ConformanceReport,
    /// The transfer report: trot and policies on every engine (written to `out/transfer`).
    pub transfer: TransferReport,
    /// Wall time of the whole job (s).
    pub wall_seconds: f64,
}

/// The main job: the conformance scenes, then the open-loop trot and every policy of
/// `cfg.policies` on every engine and terrain; writes both reports (Markdown, JSON, SVG) under
/// `cfg.out`.
///
/// # Errors
/// [`EvalError::Config`] without engines or episodes; [`EvalError`] when an engine cannot be built,
/// a policy file is corrupt, an evaluation fails or a report cannot be written.
pub fn main_job(registry: &Registry, cfg: &MainJobConfig) -> Result<MainJob, EvalError> {
    let start = std::time::Instant::now();
    if cfg.engines.is_empty() {
        return Err(EvalError::Config {
            field: "engines",
            value: "[]".into(),
            reason: "at least one engine",
        });
    }
    check_episodes(cfg.episodes)?;
    let mut policies = vec![PolicySource::trot()];
    if cfg.policies.is_dir() {
        policies.extend(discover_policies(&cfg.policies)?);
    }
    let conformance = conformance::run(registry, &cfg.engines, &cfg.specs.flat()?, cfg.threads)?;
    render::conformance::write(&cfg.out.join("conformance"), &conformance)?;
    let tcfg = TransferConfig {
        policies,
        engines: cfg.engines.clone(),
        specs: cfg.specs.clone(),
        episodes: cfg.episodes,
        rl_steps: cfg.rl_steps,
        threads: cfg.threads,
    };
    let evaluation = transfer::evaluate(registry, &tcfg)?;
    transfer::render::write(&cfg.out.join("transfer"), &evaluation, &tcfg)?;
    Ok(MainJob {
        conformance,
        transfer: evaluation.report,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}
