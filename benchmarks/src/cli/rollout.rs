//! `rat-bench rollout`: one episode of a policy.

use super::{SpecArgs, print_json, rl_steps_u32, terrain};
use crate::error::BenchError;
use clap::Args;
use rat_core::engine::{EngineId, Registry};
use rat_core::error::RegistryError;
use rat_core::policy::Policy;
use rat_core::spec::EnvSpec;
use rat_eval::rollout::rollout_report;
use rat_policies::OpenLoopTrot;
use rat_policies::checkpoint::PolicyFile;
use std::path::Path;

/// Run one episode of a policy and report distance, speed and whether the terrain was passed.
#[derive(Args, Debug)]
pub struct RolloutArgs {
    /// Engine (rapier, mujoco, pybullet, or another registered one).
    #[arg(long, default_value = "rapier")]
    pub backend: String,
    /// Terrain: a shipped one (flat, planks, uphill, logs, stairs) or a terrain file.
    #[arg(long, default_value = "flat")]
    pub terrain: String,
    /// `trot` (open-loop, a = 1) or the path of a policy file.
    #[arg(long, default_value = "trot")]
    pub policy: String,
    /// RL steps (time clusters) of the episode.
    #[arg(long, default_value_t = 200)]
    pub rl_steps: u64,
    /// Reset seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object instead of a line of text.
    #[arg(long)]
    pub json: bool,
    /// Robot and env spec files.
    #[command(flatten)]
    pub specs: SpecArgs,
}

impl RolloutArgs {
    /// The engine `--backend` names, in `registry`.
    ///
    /// # Errors
    /// [`RegistryError`] for an unknown engine or one this build left out.
    pub fn engine(&self, registry: &Registry) -> Result<EngineId, RegistryError> {
        registry.parse(&self.backend)
    }
}

impl super::EngineArgs for RolloutArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        Ok(vec![self.engine(registry)?])
    }
}

/// The policy of `--policy` and, for a policy file, the env spec it was trained in.
///
/// # Errors
/// [`BenchError::Checkpoint`] for a missing or bad policy file (naming it),
/// [`BenchError::Argument`] for a directory.
pub fn policy_from_arg(arg: &str) -> Result<(Box<dyn Policy>, Option<EnvSpec>), BenchError> {
    match arg {
        "trot" => Ok((Box::new(OpenLoopTrot::default()), None)),
        path if Path::new(path).is_dir() => Err(BenchError::Argument {
            arg: "--policy",
            message: format!(
                "{path} is a directory; rollout runs one policy file (e.g. {}), `rat-bench evaluate` takes training directories",
                Path::new(path).join("policy.json").display()
            ),
        }),
        path => {
            let file = PolicyFile::load(path)?;
            Ok((Box::new(file.to_policy()), Some(file.env_spec)))
        }
    }
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments or specs, an unavailable engine, or a failed rollout.
pub fn run(a: RolloutArgs) -> Result<(), BenchError> {
    let (mut p, trained_in) = policy_from_arg(&a.policy)?;
    let specs = a.specs.load()?;
    let mut env_spec = trained_in.unwrap_or_else(|| specs.env.clone());
    env_spec.episode.max_rl_steps = rl_steps_u32(a.rl_steps)?;
    let scene = specs.compile(specs.scene(&terrain(&a.terrain)?), env_spec)?;
    let registry = crate::engines::registry(1);
    let compiled = registry.compile(a.engine(&registry)?, &scene)?;
    let report = rollout_report(compiled.as_ref(), p.as_mut(), &a.policy, a.seed)?;
    if a.json {
        print_json(&report)?;
    } else {
        let s = &report.summary;
        let ended = match &s.termination {
            Some(t) => t.to_string(),
            None if s.truncated => "time limit".into(),
            None => "running".into(),
        };
        crate::output::outln(&format!(
            "{} on {} with {}: {:.3} m in {:.2} s ({:.3} m/s), passed: {}, {ended}",
            report.backend,
            report.terrain,
            report.policy,
            s.distance_m,
            s.sim_seconds,
            s.mean_speed_mps,
            s.passed,
        ))?;
        if let Some(p) = &report.posture {
            crate::output::outln(&format!("  {}", p.describe()))?;
        }
    }
    Ok(())
}
