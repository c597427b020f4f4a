//! `rat-bench bench-step`: raw engine steps against env steps.

use super::{SpecArgs, print_json, terrain};
use crate::error::BenchError;
use clap::Args;
use rat_core::engine::{EngineId, Registry};
use rat_core::error::RegistryError;
use rat_eval::rollout::bench_step;

/// Measure raw engine steps/s against env steps/s on one backend and terrain.
#[derive(Args, Debug)]
pub struct BenchStepArgs {
    /// Engine.
    #[arg(long, default_value = "rapier")]
    pub backend: String,
    /// Terrain: a shipped one or a terrain file.
    #[arg(long, default_value = "flat")]
    pub terrain: String,
    /// Physics steps per measurement.
    #[arg(long, default_value_t = 100_000)]
    pub steps: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Robot and env spec files.
    #[command(flatten)]
    pub specs: SpecArgs,
}

impl BenchStepArgs {
    /// The engine `--backend` names, in `registry`.
    ///
    /// # Errors
    /// [`RegistryError`] for an unknown engine or one this build left out.
    pub fn engine(&self, registry: &Registry) -> Result<EngineId, RegistryError> {
        registry.parse(&self.backend)
    }
}

impl super::EngineArgs for BenchStepArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        Ok(vec![self.engine(registry)?])
    }
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments or specs, an unavailable engine, or an engine failure.
pub fn run(a: BenchStepArgs) -> Result<(), BenchError> {
    super::check_count(
        "--steps",
        a.steps,
        1,
        10_000_000,
        "the env's joint targets of a round are precomputed; 1e7 steps are minutes of Rapier time",
    )?;
    let registry = crate::engines::registry(1);
    let engine = a.engine(&registry)?;
    let specs = a.specs.load()?;
    let mut env_spec = specs.env.clone();
    env_spec.episode.max_rl_steps = rat_core::limits::MAX_RL_STEPS;
    let scene = specs.compile(specs.scene(&terrain(&a.terrain)?), env_spec)?;
    let report = bench_step(registry.compile(engine, &scene)?.as_ref(), a.steps)?;
    if a.json {
        print_json(&report)?;
    } else {
        crate::output::outln(&format!(
            "{} on {}: raw {:.0} steps/s, env {:.0} steps/s, overhead {:.2} %",
            report.backend,
            report.terrain,
            report.raw_steps_per_second,
            report.env_steps_per_second,
            report.overhead_percent
        ))?;
    }
    Ok(())
}
