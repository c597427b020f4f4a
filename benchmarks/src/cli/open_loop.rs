//! `rat-bench open-loop`: the open-loop trot on both twins and every engine, next to the authors'
//! model.

use super::{check_count, print_json, rl_steps_u32};
use crate::error::BenchError;
use clap::Args;
use rat_core::engine::{EngineId, Registry};
use rat_core::error::RegistryError;
use rat_core::spec::TerrainSpec;
use rat_eval::open_loop::{AuthorsReference, OpenLoopPlan, OpenLoopTable, Twin};
use std::path::PathBuf;

/// The most noisy starts per cell (`--starts`).
pub const MAX_STARTS: u64 = 1000;

/// Run the open-loop trot (a = 1) from noisy starts with the definitions of the authors' reference
/// harness on each engine and twin, and print outcome, clearance and posture next to the authors'
/// model (`models/reference/authors-open-loop.json`).
#[derive(Args, Debug)]
pub struct OpenLoopArgs {
    /// Engines (comma-separated, or `all` for every compiled one).
    #[arg(long, default_value = "all")]
    pub backends: String,
    /// Twins: `faithful`, `rigid` or both, comma-separated.
    #[arg(long, default_value = "faithful,rigid")]
    pub twins: String,
    /// Shipped terrains (comma-separated, or `all`).
    #[arg(long, default_value = "all")]
    pub terrains: String,
    /// Noisy starts per cell (seeds 0..N, the evaluation noise).
    #[arg(long, default_value_t = 10)]
    pub starts: u64,
    /// Clusters per episode after the stand.
    #[arg(long, default_value_t = 200)]
    pub rl_steps: u64,
    /// The authors' reference data (default: the shipped copy of
    /// models/reference/authors-open-loop.json).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Output directory (README.md, open-loop.json).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the JSON table on stdout instead of Markdown.
    #[arg(long)]
    pub json: bool,
}

impl super::EngineArgs for OpenLoopArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        registry.parse_list(&self.backends)
    }
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments, an unknown engine or terrain, an unreadable reference file, a
/// failed episode or an unwritable output.
pub fn run(a: OpenLoopArgs) -> Result<(), BenchError> {
    let registry = crate::engines::registry(1);
    let engines = super::EngineArgs::engines(&a, &registry)?;
    let mut twins = vec![];
    for name in a.twins.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let twin = Twin::parse(name).ok_or_else(|| BenchError::Argument {
            arg: "--twins",
            message: format!("unknown twin `{name}`; the twins are faithful and rigid"),
        })?;
        if twins.contains(&twin) {
            return Err(BenchError::Argument {
                arg: "--twins",
                message: format!("twin `{name}` is listed twice"),
            });
        }
        twins.push(twin);
    }
    if twins.is_empty() {
        return Err(BenchError::Argument {
            arg: "--twins",
            message: "no twin given".into(),
        });
    }
    let terrains: Vec<String> = if a.terrains.trim() == "all" {
        TerrainSpec::NAMES.iter().map(|s| s.to_string()).collect()
    } else {
        let mut out: Vec<String> = vec![];
        for t in a
            .terrains
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
        {
            TerrainSpec::named(t)?;
            if out.iter().any(|o| o == t) {
                return Err(BenchError::Argument {
                    arg: "--terrains",
                    message: format!("terrain `{t}` is listed twice"),
                });
            }
            out.push(t.to_string());
        }
        out
    };
    if terrains.is_empty() {
        return Err(BenchError::Argument {
            arg: "--terrains",
            message: "no terrain given".into(),
        });
    }
    check_count(
        "--starts",
        a.starts,
        1,
        MAX_STARTS,
        "noisy starts per engine, twin and terrain",
    )?;
    let rl_steps = rl_steps_u32(a.rl_steps)?;
    let reference = match &a.reference {
        Some(p) => AuthorsReference::load(p)?,
        None => AuthorsReference::shipped()?,
    };
    let _lock = match &a.out {
        Some(out) => Some(crate::lock::OutLock::acquire(out)?),
        None => None,
    };
    let t0 = std::time::Instant::now();
    let mut progress = |c: &rat_eval::open_loop::OpenLoopCell| {
        let what = match (&c.summary, &c.error) {
            (Some(s), _) => format!(
                "passed {} stuck {} fallen {}, {:.3} m",
                s.passed, s.stuck, s.fallen, s.distance_mean_m
            ),
            (None, Some(e)) => e.clone(),
            (None, None) => "-".into(),
        };
        // Progress is best effort: a closed stderr does not stop the table.
        let _ = crate::output::note(&format!(
            "{} twin, {}, {}: {what} ({:.0} s)",
            c.twin,
            c.engine,
            c.terrain,
            t0.elapsed().as_secs_f64()
        ));
    };
    let plan = OpenLoopPlan {
        engines,
        twins,
        terrains,
        starts: a.starts,
        rl_steps,
    };
    let table = OpenLoopTable::run(&registry, &plan, &reference, &mut progress)?;
    if let Some(out) = &a.out {
        table.write(out)?;
    }
    if a.json {
        print_json(&table)?;
    } else {
        crate::output::out(&table.markdown())?;
    }
    Ok(())
}
