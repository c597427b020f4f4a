//! `rat-bench evaluate`: deterministic evaluation of policies over seeds.

use super::{SpecArgs, print_json, terrain};
use crate::error::BenchError;
use clap::Args;
use rat_core::engine::{EngineId, Registry};
use rat_core::error::RegistryError;
use rat_eval::evaluate::{EvalConfig, evaluate};
use rat_eval::policy::expand_policies;
use rat_eval::render::tables::evaluation_markdown;

/// Evaluate policies deterministically over seeds F..F+N with the evaluation start noise: pass
/// and fall rates, distance, return, and the obstacle crossing time (planks, logs).
#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// Engine.
    #[arg(long, default_value = "mujoco")]
    pub backend: String,
    /// Terrain: a shipped one or a terrain file.
    #[arg(long)]
    pub terrain: String,
    /// Episodes per policy (seeds F..F+N, F being --first-seed).
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// The first reset seed.
    #[arg(long, default_value_t = 0)]
    pub first_seed: u64,
    /// RL steps per episode (default: the policy's env spec, 200).
    #[arg(long)]
    pub rl_steps: Option<u32>,
    /// Worker threads (PyBullet runs one worker process per simulation with more than one).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Print JSON (with every episode) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Robot and env spec files.
    #[command(flatten)]
    pub specs: SpecArgs,
    /// `trot`, policy files, or training directories (their snapshots and final policy).
    #[arg(required = true)]
    pub policies: Vec<String>,
}

impl EvaluateArgs {
    /// The engine `--backend` names, in `registry`.
    ///
    /// # Errors
    /// [`RegistryError`] for an unknown engine or one this build left out.
    pub fn engine(&self, registry: &Registry) -> Result<EngineId, RegistryError> {
        registry.parse(&self.backend)
    }
}

impl super::EngineArgs for EvaluateArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        Ok(vec![self.engine(registry)?])
    }
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments, specs or policies, an unavailable engine, or a failed
/// evaluation.
pub fn run(a: EvaluateArgs) -> Result<(), BenchError> {
    super::check_episodes(a.episodes)?;
    super::check_threads(a.threads)?;
    if let Some(n) = a.rl_steps {
        super::rl_steps_u32(u64::from(n))?;
    }
    let list = expand_policies(&a.policies)?;
    let specs = a.specs.load()?;
    let scene = specs.scene(&terrain(&a.terrain)?);
    specs.compile(scene.clone(), specs.env.clone())?;
    let registry = crate::engines::registry(a.threads);
    let cfg = EvalConfig {
        engine: a.engine(&registry)?,
        scene,
        env: specs.env.clone(),
        episodes: a.episodes,
        first_seed: a.first_seed,
        rl_steps: a.rl_steps,
        threads: a.threads,
    };
    let rows = evaluate(&registry, &list, &cfg)?;
    if a.json {
        print_json(&rows)?;
    } else {
        crate::output::out(&evaluation_markdown(&rows))?;
    }
    Ok(())
}
