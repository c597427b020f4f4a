//! `rat-bench attribute`: how much of a policy's gap between two engines (or robot specs) each
//! difference explains.

use super::{SpecArgs, check_count, print_json, terrain};
use crate::error::BenchError;
use clap::Args;
use rat_core::engine::{EngineId, Registry};
use rat_core::error::RegistryError;
use rat_core::spec::RobotSpec;
use rat_eval::attribute::render::AttributionReport;
use rat_eval::attribute::sensitivity::{MAX_SCALES, sweep};
use rat_eval::attribute::{AttributionConfig, Factor, Side, attribute};
use rat_eval::policy::expand_policies;
use std::path::PathBuf;

/// Attribute a policy's gap between a source and a target configuration (engine and robot spec)
/// to its factors (engine, timestep, contact, servo, body): every coalition of factors is
/// evaluated on the same seeded noisy starts, and each factor's share is its Shapley value (its
/// effect averaged over every order of the moves), with a 95 % interval over seeds. Writes
/// attribution.md, attribution.json and waterfall.svg with --out.
#[derive(Args, Debug)]
pub struct AttributeArgs {
    /// `trot`, a policy file, or a training directory's policy.json.
    #[arg(long)]
    pub policy: String,
    /// The source engine (e.g. the one the policy was trained on).
    #[arg(long)]
    pub from: String,
    /// The target engine.
    #[arg(long)]
    pub to: String,
    /// Terrain: a shipped one or a terrain file.
    #[arg(long)]
    pub terrain: String,
    /// Seeded noisy starts per configuration (seeds F..F+N, F being --first-seed).
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// The first reset seed.
    #[arg(long, default_value_t = 0)]
    pub first_seed: u64,
    /// Factors to move, comma-separated (engine, timestep, contact, servo, body); default: every
    /// one in which the two configurations differ.
    #[arg(long)]
    pub factors: Option<String>,
    /// The source's robot spec (default: --robot, or the shipped robot).
    #[arg(long, value_name = "FILE")]
    pub from_robot: Option<PathBuf>,
    /// The target's robot spec (default: --robot, or the shipped robot).
    #[arg(long, value_name = "FILE")]
    pub to_robot: Option<PathBuf>,
    /// Also sweep the target one parameter at a time (mass, friction, servo kp, torque limit,
    /// timestep) by each of --scales.
    #[arg(long)]
    pub sweep: bool,
    /// The sweep's factors on the target's values, comma-separated.
    #[arg(long, default_value = "0.8,1.25")]
    pub scales: String,
    /// RL steps per episode (default: the policy's env spec, 200).
    #[arg(long)]
    pub rl_steps: Option<u32>,
    /// Worker threads (PyBullet runs one worker process per simulation with more than one).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Output directory (attribution.md, attribution.json, waterfall.svg).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the JSON report on stdout instead of Markdown.
    #[arg(long)]
    pub json: bool,
    /// Robot and env spec files.
    #[command(flatten)]
    pub specs: SpecArgs,
}

impl AttributeArgs {
    /// The source and target engines `--from` and `--to` name, in `registry`.
    ///
    /// # Errors
    /// [`RegistryError`] for an unknown engine or one this build left out.
    pub fn ends(&self, registry: &Registry) -> Result<(EngineId, EngineId), RegistryError> {
        Ok((registry.parse(&self.from)?, registry.parse(&self.to)?))
    }
}

impl super::EngineArgs for AttributeArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        let (a, b) = self.ends(registry)?;
        Ok(if a == b { vec![a] } else { vec![a, b] })
    }
}

fn robot(file: &Option<PathBuf>, default: &RobotSpec) -> Result<RobotSpec, BenchError> {
    match file {
        Some(p) => SpecArgs {
            robot: Some(p.clone()),
            env: None,
        }
        .load()
        .map(|s| s.robot),
        None => Ok(default.clone()),
    }
}

fn factors(arg: &str) -> Result<Vec<Factor>, BenchError> {
    let mut out = vec![];
    for name in arg.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let f: Factor = name.parse().map_err(|message| BenchError::Argument {
            arg: "--factors",
            message,
        })?;
        if out.contains(&f) {
            return Err(BenchError::Argument {
                arg: "--factors",
                message: format!("factor `{name}` is listed twice"),
            });
        }
        out.push(f);
    }
    if out.is_empty() {
        return Err(BenchError::Argument {
            arg: "--factors",
            message: "no factor given".into(),
        });
    }
    Ok(out)
}

fn scales(arg: &str) -> Result<Vec<f64>, BenchError> {
    let mut out = vec![];
    for s in arg.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let v: f64 = s.parse().map_err(|_| BenchError::Argument {
            arg: "--scales",
            message: format!("`{s}` is not a number"),
        })?;
        if !(v.is_finite() && (0.1..=10.0).contains(&v)) {
            return Err(BenchError::Argument {
                arg: "--scales",
                message: format!("{v} is outside [0.1, 10] (a factor on a physical parameter)"),
            });
        }
        out.push(v);
    }
    check_count(
        "--scales",
        out.len() as u64,
        1,
        MAX_SCALES as u64,
        "scales per parameter of the sweep",
    )?;
    Ok(out)
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments, specs or a policy, an unavailable engine, a configuration
/// that does not compile, a failed evaluation or an unwritable output.
pub fn run(a: AttributeArgs) -> Result<(), BenchError> {
    super::check_episodes(a.episodes)?;
    super::check_threads(a.threads)?;
    if let Some(n) = a.rl_steps {
        super::rl_steps_u32(u64::from(n))?;
    }
    let factor_list = a.factors.as_deref().map(factors).transpose()?;
    let scale_list = scales(&a.scales)?;
    let mut list = expand_policies(std::slice::from_ref(&a.policy))?;
    if list.len() != 1 {
        return Err(BenchError::Argument {
            arg: "--policy",
            message: format!(
                "{} names {} policies (a directory of snapshots?): give one policy file",
                a.policy,
                list.len()
            ),
        });
    }
    let policy = list.remove(0);
    let specs = a.specs.load()?;
    let registry = crate::engines::registry(a.threads);
    let (from_engine, to_engine) = a.ends(&registry)?;
    let from = Side {
        engine: from_engine,
        robot: robot(&a.from_robot, &specs.robot)?,
    };
    let to = Side {
        engine: to_engine,
        robot: robot(&a.to_robot, &specs.robot)?,
    };
    let terrain = terrain(&a.terrain)?;
    for side in [&from, &to] {
        specs.compile(
            rat_core::spec::Scene {
                robot: side.robot.clone(),
                terrain: terrain.clone(),
            },
            policy.env_spec(&specs.env),
        )?;
    }
    let _lock = match &a.out {
        Some(out) => Some(crate::lock::OutLock::acquire(out)?),
        None => None,
    };
    let cfg = AttributionConfig {
        policy,
        from,
        to,
        terrain,
        env: specs.env.clone(),
        factors: factor_list,
        episodes: a.episodes,
        first_seed: a.first_seed,
        rl_steps: a.rl_steps,
        threads: a.threads,
    };
    let t0 = std::time::Instant::now();
    let attribution = attribute(&registry, &cfg, &mut |e| {
        let moved: Vec<_> = e.moved.iter().map(|f| f.name()).collect();
        // Progress is best effort: a closed stderr does not stop the run.
        let _ = crate::output::note(&format!(
            "{} with [{}] moved: {:.3} m, pass {:.2} ({:.0} s)",
            e.engine,
            moved.join(", "),
            e.mean_distance_m,
            e.pass_rate,
            t0.elapsed().as_secs_f64()
        ));
    })?;
    let sweep = if a.sweep {
        Some(sweep(
            &registry,
            &cfg,
            attribution.source.mean_distance_m,
            &scale_list,
            &mut |p| {
                let _ = crate::output::note(&format!(
                    "sweep {} x{}: {:.3} m, pass {:.2} ({:.0} s)",
                    p.knob,
                    p.scale,
                    p.mean_distance_m,
                    p.pass_rate,
                    t0.elapsed().as_secs_f64()
                ));
            },
        )?)
    } else {
        None
    };
    let report = AttributionReport { attribution, sweep };
    if let Some(out) = &a.out {
        report.write(out)?;
    }
    if a.json {
        print_json(&report)?;
    } else {
        crate::output::out(&report.markdown())?;
    }
    Ok(())
}
