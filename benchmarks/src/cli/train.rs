//! `rat-bench train`: PPO training ([`crate::train`]).

use super::{SpecArgs, print_json, terrain};
use crate::error::BenchError;
use crate::train::{TrainOptions, TrainSummary, load_randomization, train};
use clap::Args;
use rat_core::engine::{AnyEngine, EngineId, Registry};
use rat_core::error::RegistryError;
use rat_core::spec::ActionSpace;
use rat_policies::{PpoConfig, TrainSetup};
use std::path::PathBuf;
use std::sync::Arc;

/// Train a Gaussian MLP policy with PPO; writes checkpoint.json, policy.json, progress.csv and
/// curve.svg into --out.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Engine (rapier, mujoco, pybullet, or another registered one).
    #[arg(long)]
    pub backend: String,
    /// Terrain: a shipped one (flat, planks, uphill, logs, stairs) or a terrain file.
    #[arg(long)]
    pub terrain: String,
    /// Train until at least this many RL steps (whole updates of n_steps * envs).
    #[arg(long)]
    pub rl_steps: u64,
    /// Run seed: same seed and same --envs give bit-identical training.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Parallel environments, each on its own worker thread (PyBullet: each in its own worker
    /// process when there are several).
    #[arg(long, default_value_t = 1)]
    pub envs: usize,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Action space: hierarchical (the paper's 4 radius ratios per time cluster) or joint (8
    /// motor signals every physics step). Default: the env spec's (hierarchical in the shipped
    /// one).
    #[arg(long)]
    pub action_space: Option<ActionSpace>,
    /// PPO configuration file (default: the shipped models/ppo.toml, without its
    /// `network.initial_action` for `--action-space joint`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Domain randomisation ranges (a TOML table like `models/randomization.toml`): every
    /// episode samples mass, friction, servo gain and torque limit, IMU noise and latency.
    /// Replaces the config's `[randomization]` table.
    #[arg(long)]
    pub randomization: Option<PathBuf>,
    /// Continue the run in --out from its checkpoint (same backend, terrain, seed, envs, config).
    #[arg(long)]
    pub resume: bool,
    /// Write the checkpoint and the other files every N updates (and at the end).
    #[arg(long, default_value_t = 1)]
    pub checkpoint_every: u64,
    /// Stop after N updates of this session (resume later with --resume).
    #[arg(long)]
    pub max_updates: Option<u64>,
    /// Also save the policy as snapshots/policy-<rl_steps>.json at every multiple of N RL steps
    /// (the first update reaching it), for `rat-bench evaluate DIR`.
    #[arg(long)]
    pub snapshot_every: Option<u64>,
    /// Print one JSON summary on stdout (the progress bar stays on stderr).
    #[arg(long)]
    pub json: bool,
    /// Robot and env spec files.
    #[command(flatten)]
    pub specs: SpecArgs,
}

impl TrainArgs {
    /// The engine `--backend` names, in `registry`.
    ///
    /// # Errors
    /// [`RegistryError`] for an unknown engine or one this build left out.
    pub fn engine(&self, registry: &Registry) -> Result<EngineId, RegistryError> {
        registry.parse(&self.backend)
    }
}

impl super::EngineArgs for TrainArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        Ok(vec![self.engine(registry)?])
    }
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments, specs or configuration, an unavailable engine, or a failed
/// training.
pub fn run(a: TrainArgs) -> Result<(), BenchError> {
    super::check_count(
        "--rl-steps",
        a.rl_steps,
        1,
        super::MAX_TRAIN_RL_STEPS,
        "RL steps of the whole run; 1e9 are weeks of Rapier time",
    )?;
    super::check_count(
        "--envs",
        a.envs as u64,
        1,
        rat_policies::limits::MAX_ENVS as u64,
        "one worker and n_steps transitions of the buffer each",
    )?;
    let terrain = terrain(&a.terrain)?;
    let specs = a.specs.load()?;
    let scene = specs.scene(&terrain);
    let mut env_spec = specs.env.clone();
    if let Some(space) = a.action_space {
        env_spec.action_space = space;
    }
    specs.compile(scene.clone(), env_spec.clone())?;
    let mut config = match &a.config {
        Some(path) => PpoConfig::load(path).map_err(|source| match source {
            source @ rat_policies::error::ConfigError::Invalid { .. } => BenchError::ConfigFile {
                path: path.clone(),
                source,
            },
            source => BenchError::Config(source),
        })?,
        // The shipped initial action (a = 1, the trot) is a hierarchical-space setting; the
        // joint-space policy starts at network output 0 (SB3's convention).
        None => PpoConfig::shipped().for_action_space(env_spec.action_space),
    };
    if let Some(path) = &a.randomization {
        config.randomization = load_randomization(path)?;
    }
    // Every sample of the ranges must be a scene the specs accept: checked before any work.
    if let Err(source) = config.randomization.validate_for(&scene) {
        return Err(match a.randomization.as_ref().or(a.config.as_ref()) {
            Some(path) => BenchError::SpecFile {
                path: path.clone(),
                source,
            },
            None => BenchError::Spec(source),
        });
    }
    let setup = TrainSetup {
        scene,
        env_spec,
        config,
        seed: a.seed,
        num_envs: a.envs,
    };
    // One env per worker thread; PyBullet's envs then run in worker processes (one each), as the
    // GIL would let one env step at a time in this process.
    let registry = crate::engines::registry(a.envs);
    let engine = registry.get(a.engine(&registry)?)?.clone();
    let opts = TrainOptions {
        rl_steps: a.rl_steps,
        out: a.out,
        resume: a.resume,
        checkpoint_every: a.checkpoint_every,
        max_updates: a.max_updates,
        progress: true,
        snapshot_every: a.snapshot_every,
    };
    // `--out` is created, checked writable and locked before any work: a second run into it, or
    // an unwritable directory, is an error now rather than after the training.
    let _lock = crate::lock::OutLock::acquire(&opts.out)?;
    crate::signal::install();
    let summary: TrainSummary = train(setup, Arc::new(AnyEngine(engine)), &opts)?;
    if a.json {
        print_json(&summary)?;
    } else {
        crate::output::outln(&format!(
            "{} on {} ({}): {} RL steps, {} physics steps in {:.1} s ({:.0} RL steps/s, {:.0} physics steps/s), mean return {}, peak memory {} MB; policy in {}",
            summary.backend,
            summary.terrain,
            summary.action_space.name(),
            summary.rl_steps,
            summary.physics_steps,
            summary.wall_seconds,
            summary.rl_steps_per_second,
            summary.physics_steps_per_second,
            summary
                .final_mean_return
                .map(|r| format!("{r:.3}"))
                .unwrap_or_else(|| "-".into()),
            summary
                .peak_rss_mb
                .map(|m| format!("{m:.0}"))
                .unwrap_or_else(|| "?".into()),
            summary.files.policy.display()
        ))?;
    }
    Ok(())
}
