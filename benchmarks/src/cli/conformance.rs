//! `rat-bench conformance`: the physics conformance report.

use super::{SpecArgs, print_json};
use crate::error::BenchError;
use clap::Args;
use rat_core::engine::{EngineId, Registry};
use rat_core::error::RegistryError;
use rat_core::spec::TerrainSpec;
use rat_eval::conformance;
use rat_eval::render::conformance::{markdown, write};
use std::path::PathBuf;

/// Canonical physics scenes with analytic answers and the twin's servo and standing, per engine.
#[derive(Args, Debug)]
pub struct ConformanceArgs {
    /// Engines (comma-separated, or `all` for every compiled one).
    #[arg(long, default_value = "all")]
    pub backends: String,
    /// Worker threads (the engines run in parallel).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Output directory (report.md, report.json, SVG plots).
    #[arg(long, default_value = "reports/conformance")]
    pub out: PathBuf,
    /// Print the JSON report on stdout.
    #[arg(long)]
    pub json: bool,
    /// Robot (the twin) and env spec files.
    #[command(flatten)]
    pub specs: SpecArgs,
}

impl super::EngineArgs for ConformanceArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        registry.parse_list(&self.backends)
    }
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments or specs, an unavailable engine, a failed scene or an
/// unwritable report.
pub fn run(a: ConformanceArgs) -> Result<(), BenchError> {
    let registry = crate::engines::registry(a.threads);
    let engines = super::EngineArgs::engines(&a, &registry)?;
    let specs = a.specs.load()?;
    let flat = specs.compile(specs.scene(&TerrainSpec::named("flat")?), specs.env.clone())?;
    super::check_threads(a.threads)?;
    let _lock = crate::lock::OutLock::acquire(&a.out)?;
    let report = conformance::run(&registry, &engines, &flat, a.threads)?;
    write(&a.out, &report)?;
    if a.json {
        print_json(&report)?;
    } else {
        crate::output::out(&markdown(&report))?;
        crate::output::note(&format!(
            "conformance report written to {}",
            a.out.display()
        ))?;
    }
    Ok(())
}
