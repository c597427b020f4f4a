//! The library's own pieces from Python: policy files, the Rust PPO trainer, evaluation and the
//! transfer report. Results cross as JSON text (the CLI's `--json` objects), which the Python
//! side turns into dicts and lists.

use crate::buffers;
use crate::error::{BindingError, Result};
use crate::scene;
use pyo3::prelude::*;
use rat_core::engine::AnyEngine;
use rat_core::policy::Policy as _;
use rat_core::spec::{Scene, TerrainSpec};
use rat_eval::evaluate::EvalConfig;
use rat_eval::policy::{PolicySource, discover_policies, expand_policies};
use rat_eval::report::ReportSpecs;
use rat_eval::transfer::{self, TransferConfig};
use rat_policies::checkpoint::PolicyFile;
use rat_policies::{GaussianMlp, PpoConfig, TrainSetup};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A trained policy loaded from a `policy.json`, acting deterministically (the Gaussian's mean).
#[pyclass(module = "rat_locomotion._native")]
pub struct Policy {
    /// Used through `&mut self` only.
    policy: GaussianMlp,
    file: PolicyFile,
}

#[pymethods]
impl Policy {
    /// Loads a policy file (`models/policies/<terrain>/policy.json` or a training's
    /// `policy.json`).
    ///
    /// # Errors
    /// `RatError` for a missing, corrupt or inconsistent file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Policy> {
        let file = PolicyFile::load(&path).map_err(BindingError::from)?;
        let policy = file.to_policy();
        Ok(Policy { policy, file })
    }

    /// `"hierarchical"` or `"joint"`: the action space the policy acts in.
    #[getter]
    fn action_space(&self) -> &'static str {
        self.policy.action_space().name()
    }

    /// The env spec the policy was trained in, as TOML (pass it as `env=` to the Gymnasium env).
    #[getter]
    fn env_toml(&self) -> String {
        self.file.env_spec.to_toml()
    }

    /// Training provenance as JSON text.
    ///
    /// # Errors
    /// `RatError` if serialisation fails.
    fn trained_json(&self) -> PyResult<String> {
        Ok(serde_json::to_string(&self.file.trained).map_err(BindingError::from)?)
    }

    /// The action for `obs` (a float64 array of the observation's length), written into `out`
    /// (a float64 array of the action's length), in the Rust env's action bounds.
    ///
    /// # Errors
    /// `ValueError` for bad arrays; `RatError` if the policy refuses the observation.
    fn act_into(
        &mut self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        out: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let space = self.policy.action_space();
        let mut o = [0.0; rat_core::env::MAX_OBSERVATION];
        let o = &mut o[..space.observation_dim()];
        buffers::read(py, obs, "obs", o)?;
        let mut a = [0.0; 8];
        let a = &mut a[..space.action_dim()];
        self.policy.act(o, a).map_err(BindingError::from)?;
        let buf = buffers::f64_buffer(out, "out", a.len())?;
        buffers::write(py, &buf, "out", a)?;
        Ok(())
    }
}

fn report_specs(
    robot: Option<&str>,
    env: Option<&str>,
    terrains: &[String],
) -> Result<ReportSpecs> {
    let robot = scene::robot(robot)?;
    let env = scene::env(env)?;
    let terrains = terrains
        .iter()
        .map(|t| scene::terrain(t))
        .collect::<Result<Vec<TerrainSpec>>>()?;
    for t in &terrains {
        rat_core::scene::CompiledScene::new(
            Scene {
                robot: robot.clone(),
                terrain: t.clone(),
            },
            env.clone(),
        )?;
    }
    Ok(ReportSpecs {
        robot,
        terrains,
        env,
    })
}

/// Evaluates policies (`"trot"`, policy files, training directories) on one engine and terrain
/// over seeds `first_seed..first_seed + episodes`; returns the rows of `rat-bench evaluate
/// --json` as JSON text.
///
/// # Errors
/// `RatError` for bad specs, policies, an unknown engine, or a failed evaluation.
#[pyfunction]
#[pyo3(signature = (engine, terrain, policies, episodes=10, first_seed=0, rl_steps=None, threads=1, robot=None, env=None))]
#[allow(clippy::too_many_arguments)]
fn evaluate_json(
    py: Python<'_>,
    engine: String,
    terrain: String,
    policies: Vec<String>,
    episodes: usize,
    first_seed: u64,
    rl_steps: Option<u32>,
    threads: usize,
    robot: Option<String>,
    env: Option<String>,
) -> PyResult<String> {
    Ok(py.detach(|| -> Result<String> {
        let list = expand_policies(&policies)?;
        let specs = report_specs(robot.as_deref(), env.as_deref(), &[terrain])?;
        let registry = rat_eval::registry::builtin_for_threads(threads.max(1));
        let cfg = EvalConfig {
            engine: registry.parse(&engine)?,
            scene: Scene {
                robot: specs.robot,
                terrain: specs.terrains[0].clone(),
            },
            env: specs.env,
            episodes,
            first_seed,
            rl_steps,
            threads: threads.max(1),
        };
        let rows = rat_eval::evaluate::evaluate(&registry, &list, &cfg)?;
        Ok(serde_json::to_string(&rows)?)
    })?)
}

/// The registry and configuration of a transfer report, as `rat-bench transfer` builds them.
///
/// # Errors
/// [`BindingError`] for bad specs, policies or engines, or no policy at all.
pub fn transfer_config(
    a: &crate::sweep::TransferArgs,
) -> Result<(rat_core::engine::Registry, TransferConfig)> {
    let threads = a.threads.max(1);
    let registry = rat_eval::registry::builtin_for_threads(threads);
    let engines = registry.parse_list(&a.engines)?;
    let specs = report_specs(a.robot.as_deref(), a.env.as_deref(), &a.terrains)?;
    let mut list = vec![];
    if !a.no_trot {
        list.push(PolicySource::trot());
    }
    for p in a.policies.clone().unwrap_or_default() {
        if Path::new(&p).is_dir() {
            list.extend(discover_policies(Path::new(&p))?);
        } else {
            list.extend(expand_policies(&[p])?);
        }
    }
    if list.is_empty() {
        return Err(BindingError::Argument {
            field: "policies",
            value: "none".into(),
            expected: "at least one policy, or the trot".into(),
        });
    }
    let cfg = TransferConfig {
        policies: list,
        engines,
        specs,
        episodes: a.episodes,
        rl_steps: None,
        threads,
    };
    Ok((registry, cfg))
}

/// The transfer report of `rat-bench transfer`: every policy (the trot unless `no_trot`, then
/// the policies of the directories or files in `policies`) on every engine and terrain; writes
/// the CLI's files into `out` and returns the report as JSON text.
///
/// # Errors
/// `RatError` for bad specs, policies, engines, or a failed evaluation or write.
#[pyfunction]
fn transfer_json(
    py: Python<'_>,
    out: PathBuf,
    args: crate::sweep::TransferArgs,
) -> PyResult<String> {
    Ok(py.detach(|| -> Result<String> {
        let (registry, cfg) = transfer_config(&args)?;
        let evaluation = transfer::evaluate(&registry, &cfg)?;
        transfer::render::write(&out, &evaluation, &cfg)?;
        Ok(serde_json::to_string(&evaluation.report)?)
    })?)
}

/// The gap attribution of `rat-bench attribute`: `policy` (`"trot"` or a policy file) from
/// `from_engine` (with `from_robot`, default `robot`) to `to_engine` (with `to_robot`) on
/// `terrain`, over seeds `first_seed..first_seed + episodes`; `factors` (names: engine,
/// timestep, contact, servo, body) default to every one in which the ends differ; `sweep_scales`
/// adds the target's one-parameter-at-a-time sweep. Writes the CLI's files into `out` if given;
/// returns the report (`attribution.json`) as JSON text.
///
/// # Errors
/// `RatError` for bad specs, policies, engines or factors, or a failed evaluation or write.
#[pyfunction]
#[pyo3(signature = (policy, from_engine, to_engine, terrain, episodes=10, first_seed=0, rl_steps=None, threads=1, factors=None, robot=None, from_robot=None, to_robot=None, env=None, sweep_scales=None, out=None))]
#[allow(clippy::too_many_arguments)]
fn attribute_json(
    py: Python<'_>,
    policy: String,
    from_engine: String,
    to_engine: String,
    terrain: String,
    episodes: usize,
    first_seed: u64,
    rl_steps: Option<u32>,
    threads: usize,
    factors: Option<Vec<String>>,
    robot: Option<String>,
    from_robot: Option<String>,
    to_robot: Option<String>,
    env: Option<String>,
    sweep_scales: Option<Vec<f64>>,
    out: Option<PathBuf>,
) -> PyResult<String> {
    use rat_eval::attribute::{self, AttributionConfig, Factor, Side};
    Ok(py.detach(|| -> Result<String> {
        let mut list = expand_policies(std::slice::from_ref(&policy))?;
        if list.len() != 1 {
            return Err(BindingError::Argument {
                field: "policy",
                value: policy,
                expected: "one policy file or `trot`".into(),
            });
        }
        let specs = report_specs(robot.as_deref(), env.as_deref(), &[terrain])?;
        let factors = factors
            .map(|names| {
                names
                    .iter()
                    .map(|n| {
                        n.parse::<Factor>()
                            .map_err(|expected| BindingError::Argument {
                                field: "factors",
                                value: n.clone(),
                                expected,
                            })
                    })
                    .collect::<Result<Vec<_>>>()
            })
            .transpose()?;
        let registry = rat_eval::registry::builtin_for_threads(threads.max(1));
        let side = |engine: &str, file: Option<&str>| -> Result<Side> {
            Ok(Side {
                engine: registry.parse(engine)?,
                robot: match file {
                    Some(_) => scene::robot(file)?,
                    None => specs.robot.clone(),
                },
            })
        };
        let cfg = AttributionConfig {
            policy: list.remove(0),
            from: side(&from_engine, from_robot.as_deref())?,
            to: side(&to_engine, to_robot.as_deref())?,
            terrain: specs.terrains[0].clone(),
            env: specs.env.clone(),
            factors,
            episodes,
            first_seed,
            rl_steps,
            threads: threads.max(1),
        };
        let attribution = attribute::attribute(&registry, &cfg, &mut |_| {})?;
        let sweep = match &sweep_scales {
            Some(scales) => Some(attribute::sensitivity::sweep(
                &registry,
                &cfg,
                attribution.source.mean_distance_m,
                scales,
                &mut |_| {},
            )?),
            None => None,
        };
        let report = attribute::render::AttributionReport { attribution, sweep };
        if let Some(out) = &out {
            report.write(out)?;
        }
        Ok(serde_json::to_string(&report)?)
    })?)
}

/// Trains a policy with the Rust PPO trainer as `rat-bench train` does (same files in `out`:
/// checkpoint.json, policy.json, progress.csv, curve.svg); returns the summary of `rat-bench
/// train --json` as JSON text. `config` is a PPO configuration file (default: the shipped
/// `models/ppo.toml`); `action_space` overrides the env spec's.
///
/// # Errors
/// `RatError` for bad arguments, specs or configuration, an existing run in `out` (unless
/// `resume`), or a failed training.
#[pyfunction]
#[pyo3(signature = (engine, terrain, rl_steps, seed, envs, out, config=None, robot=None, env=None, action_space=None, resume=false))]
#[allow(clippy::too_many_arguments)]
fn train_json(
    py: Python<'_>,
    engine: String,
    terrain: String,
    rl_steps: u64,
    seed: u64,
    envs: usize,
    out: PathBuf,
    config: Option<PathBuf>,
    robot: Option<String>,
    env: Option<String>,
    action_space: Option<String>,
    resume: bool,
) -> PyResult<String> {
    Ok(py.detach(|| -> Result<String> {
        let args = scene::SceneArgs {
            engine: engine.clone(),
            terrain,
            robot,
            env,
            action_space,
        };
        let compiled = args.scene()?;
        let env_spec = compiled.env().clone();
        let mut cfg = match &config {
            Some(p) => PpoConfig::load(p).map_err(|e| BindingError::Argument {
                field: "config",
                value: p.display().to_string(),
                expected: e.to_string(),
            })?,
            None => PpoConfig::shipped().for_action_space(env_spec.action_space),
        };
        cfg.randomization.validate_for(compiled.scene())?;
        let _ = &mut cfg;
        let setup = TrainSetup {
            scene: compiled.scene().clone(),
            env_spec,
            config: cfg,
            seed,
            num_envs: envs,
        };
        let opts = rat_bench::train::TrainOptions {
            rl_steps,
            out,
            resume,
            checkpoint_every: 1,
            max_updates: None,
            progress: false,
            snapshot_every: None,
        };
        let registry = rat_eval::registry::builtin_for_threads(envs.max(1));
        let e = registry.get(registry.parse(&engine)?)?.clone();
        let summary =
            rat_bench::train::train(setup, Arc::new(AnyEngine(e)), &opts).map_err(|e| {
                BindingError::Argument {
                    field: "train",
                    value: "the run".into(),
                    expected: e.to_string(),
                }
            })?;
        Ok(serde_json::to_string(&summary)?)
    })?)
}

/// Registers this module's functions.
///
/// # Errors
/// Python errors from adding them.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(evaluate_json, m)?)?;
    m.add_function(wrap_pyfunction!(transfer_json, m)?)?;
    m.add_function(wrap_pyfunction!(attribute_json, m)?)?;
    m.add_function(wrap_pyfunction!(train_json, m)?)?;
    m.add_function(wrap_pyfunction!(crate::sweep::transfer_cell, m)?)?;
    m.add_function(wrap_pyfunction!(crate::sweep::transfer_cell_valid, m)?)?;
    m.add_function(wrap_pyfunction!(crate::sweep::transfer_gather, m)?)?;
    Ok(())
}
