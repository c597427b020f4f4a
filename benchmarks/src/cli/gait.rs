//! `rat-bench gait`: the foot end-point figures of one traced episode per policy.

use super::{SpecArgs, terrain};
use crate::error::BenchError;
use clap::Args;
use rat_core::engine::{EngineId, Registry};
use rat_core::error::RegistryError;
use rat_eval::EvalError;
use rat_eval::gait::trace_policy;
use rat_eval::policy::expand_policies;
use rat_eval::render::gait::write_figures;
use std::path::PathBuf;

/// Trace one episode of each policy and draw the foot end points in the world and hip frames
/// with the terrain profile (the paper's Fig. 9 and 10).
#[derive(Args, Debug)]
pub struct GaitArgs {
    /// Engine.
    #[arg(long, default_value = "mujoco")]
    pub backend: String,
    /// Terrain: a shipped one or a terrain file.
    #[arg(long, default_value = "planks")]
    pub terrain: String,
    /// Reset seed (with the evaluation start noise).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Robot and env spec files.
    #[command(flatten)]
    pub specs: SpecArgs,
    /// `LABEL=POLICY` pairs, POLICY being `trot` or a policy file.
    #[arg(required = true)]
    pub policies: Vec<String>,
}

impl GaitArgs {
    /// The engine `--backend` names, in `registry`.
    ///
    /// # Errors
    /// [`RegistryError`] for an unknown engine or one this build left out.
    pub fn engine(&self, registry: &Registry) -> Result<EngineId, RegistryError> {
        registry.parse(&self.backend)
    }
}

impl super::EngineArgs for GaitArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        Ok(vec![self.engine(registry)?])
    }
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments, specs or policies, an unavailable engine, a failed episode or
/// an unwritable output.
pub fn run(a: GaitArgs) -> Result<(), BenchError> {
    let registry = crate::engines::registry(1);
    let engine = a.engine(&registry)?;
    let specs = a.specs.load()?;
    let terrain = terrain(&a.terrain)?;
    let scene = specs.scene(&terrain);
    let mut traces = vec![];
    for p in &a.policies {
        let (label, path) = p.split_once('=').ok_or_else(|| BenchError::Argument {
            arg: "POLICIES",
            message: format!("`{p}`: expected LABEL=POLICY"),
        })?;
        let policy = expand_policies(&[path.to_string()])?.pop().ok_or_else(|| {
            EvalError::UnknownPolicy {
                name: path.to_string(),
            }
        })?;
        traces.push(trace_policy(
            &registry, engine, &scene, &specs.env, &policy, label, a.seed,
        )?);
    }
    for f in write_figures(&a.out, &terrain.name, &traces)? {
        crate::output::outln(&format!("{}", f.display()))?;
    }
    for t in &traces {
        let e = &t.episode;
        crate::output::outln(&format!(
            "{}: distance {:.3} m, passed {}, fell {}, crossing {}",
            t.label,
            e.distance_m,
            e.passed,
            e.fell,
            e.crossing
                .map(|c| format!(
                    "first touch {:.2} s, last touch {:.2} s, crossing {}",
                    c.first_touch_s,
                    c.last_touch_s,
                    c.crossing_s
                        .map(|x| format!("{x:.2} s"))
                        .unwrap_or_else(|| "-".into())
                ))
                .unwrap_or_else(|| "-".into())
        ))?;
        if let Some(p) = &t.posture {
            crate::output::outln(&format!("  {}", p.describe()))?;
        }
    }
    Ok(())
}
