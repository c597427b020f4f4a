//! `rat-bench transfer`: the cross-engine transfer report.

use super::{SpecArgs, print_json, terrains};
use crate::error::BenchError;
use clap::Args;
use rat_core::engine::{EngineId, Registry};
use rat_core::error::RegistryError;
use rat_eval::policy::{PolicySource, discover_policies};
use rat_eval::transfer::{self, TransferConfig};
use std::path::{Path, PathBuf};

/// Evaluate every policy (and the trot) on every engine and terrain; write the transfer report.
#[derive(Args, Debug)]
pub struct TransferArgs {
    /// Directory of policy files (`*.json` or `*/policy.json`).
    #[arg(long, default_value = "models/policies")]
    pub policies: PathBuf,
    /// Engines (comma-separated, or `all` for every compiled one).
    #[arg(long, default_value = "all")]
    pub backends: String,
    /// Terrains (comma-separated shipped names or terrain files, or `all` for the shipped ones).
    #[arg(long, default_value = "all")]
    pub terrains: String,
    /// Episodes per policy, engine and terrain (seeds 0..N with the evaluation start noise).
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Leave the open-loop trot out.
    #[arg(long)]
    pub no_trot: bool,
    /// Worker threads (PyBullet runs one worker process per simulation with more than one).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Output directory (report.md, report.json, SVG plots).
    #[arg(long, default_value = "reports/transfer")]
    pub out: PathBuf,
    /// Also record the notable cells (each policy's best and worst, every policy and terrain
    /// where two engines disagree on pass or fail) as 3D replays in OUT/replays/, linked from
    /// report.md (without: report.md gives the `rat-bench replay` command of each).
    #[arg(long)]
    pub replays: bool,
    /// Print the JSON report on stdout.
    #[arg(long)]
    pub json: bool,
    /// Robot and env spec files.
    #[command(flatten)]
    pub specs: SpecArgs,
}

impl super::EngineArgs for TransferArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        registry.parse_list(&self.backends)
    }
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments, specs or policies, an unavailable engine, a failed
/// evaluation or an unwritable report.
pub fn run(a: TransferArgs) -> Result<(), BenchError> {
    super::check_episodes(a.episodes)?;
    super::check_threads(a.threads)?;
    let registry = crate::engines::registry(a.threads);
    let engines = super::EngineArgs::engines(&a, &registry)?;
    let specs = a.specs.load()?.report(terrains(&a.terrains)?)?;
    let mut policies = vec![];
    if !a.no_trot {
        policies.push(PolicySource::trot());
    }
    if a.policies.is_dir() {
        policies.extend(discover_policies(&a.policies)?);
    } else if a.policies != Path::new("models/policies") {
        return Err(BenchError::Argument {
            arg: "--policies",
            message: format!("{} is not a directory", a.policies.display()),
        });
    } else {
        super::warn_no_default_policies(&a.policies)?;
    }
    if policies.is_empty() {
        return Err(BenchError::Argument {
            arg: "--policies",
            message: format!(
                "nothing to evaluate: no policy in {} and --no-trot leaves the trot out",
                a.policies.display()
            ),
        });
    }
    let _lock = crate::lock::OutLock::acquire(&a.out)?;
    let cfg = TransferConfig {
        policies,
        engines,
        specs,
        episodes: a.episodes,
        rl_steps: None,
        threads: a.threads,
    };
    let evaluation = transfer::evaluate(&registry, &cfg)?;
    if a.replays {
        let t0 = std::time::Instant::now();
        let written = transfer::render::write_with_replays(&a.out, &evaluation, &cfg, &registry)?;
        let bytes: usize = written.iter().map(|w| w.files.page_bytes).sum();
        crate::output::note(&format!(
            "{} replays written to {} ({:.1} MB of pages) in {:.1} s",
            written.len(),
            a.out.join("replays").display(),
            bytes as f64 / 1e6,
            t0.elapsed().as_secs_f64()
        ))?;
    } else {
        transfer::render::write(&a.out, &evaluation, &cfg)?;
    }
    if a.json {
        print_json(&evaluation.report)?;
    } else {
        crate::output::out(&transfer::render::markdown(&evaluation.report))?;
        crate::output::note(&format!("transfer report written to {}", a.out.display()))?;
    }
    Ok(())
}
