//! The commands of `rat-bench`, one module each: argument handling and printing around
//! [`rat_eval`] (evaluations and reports) and [`crate::train`] (training). Shared here: the spec
//! arguments every command that simulates the robot takes, and JSON printing.
//!
//! # User specs
//! `--robot FILE` and `--env FILE` replace the shipped robot (`models/robot/rat.toml`) and env
//! spec (`models/env.toml`); `--terrain NAME|FILE` (and the lists of `--terrains`) take a shipped
//! terrain by name, or a terrain file: anything with a path separator or ending in `.toml`. The
//! files are validated exactly like the shipped ones; an invalid field is reported with the file
//! and the field. A policy file brings the env spec it was trained in: `--env` applies to the
//! open-loop trot and to training.

pub mod attribute;
pub mod bench_step;
pub mod conformance;
pub mod curves;
pub mod evaluate;
pub mod gait;
pub mod open_loop;
pub mod replay;
pub mod report;
pub mod rollout;
pub mod train;
pub mod transfer;

use crate::error::BenchError;
use clap::Args;
use rat_core::error::SpecError;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use rat_eval::report::ReportSpecs;
use std::path::{Path, PathBuf};

/// The engines a command's arguments ask for (`--backend`, `--backends`, `--engines`, with their
/// defaults; `all` is every engine of the registry). Each command's `run` resolves its engines
/// through this method, and [`crate::app`] through the same one before any work starts, to hand
/// commands that ask for MuJoCo to `rat-bench-mujoco` ([`crate::engines`]).
pub trait EngineArgs {
    /// The engines, in the order the command runs them.
    ///
    /// # Errors
    /// [`RegistryError`](rat_core::error::RegistryError) for an unknown engine, one this build
    /// left out, a repeated one or an empty list.
    fn engines(
        &self,
        registry: &rat_core::engine::Registry,
    ) -> Result<Vec<rat_core::engine::EngineId>, rat_core::error::RegistryError>;
}

/// The robot and env spec arguments.
#[derive(Args, Debug, Clone, Default)]
pub struct SpecArgs {
    /// Robot spec file (TOML like models/robot/rat.toml; default: the shipped robot).
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Env spec file (TOML like models/env.toml; default: the shipped env spec). Used for the
    /// open-loop trot and for training; a policy file acts in the env spec it was trained in.
    #[arg(long, value_name = "FILE")]
    pub env: Option<PathBuf>,
}

/// The robot and env spec of a command, with the files they came from.
#[derive(Debug, Clone)]
pub struct Specs {
    /// The robot.
    pub robot: RobotSpec,
    /// The env spec (of the trot, and of training).
    pub env: EnvSpec,
    robot_file: Option<PathBuf>,
    env_file: Option<PathBuf>,
}

/// Names the file of an invalid spec: `source` about a spec of kind `what` loaded from `file`.
fn in_file(file: Option<&Path>, source: SpecError) -> BenchError {
    match (file, &source) {
        (Some(path), SpecError::Invalid { .. }) => BenchError::SpecFile {
            path: path.to_path_buf(),
            source,
        },
        _ => BenchError::Spec(source),
    }
}

impl SpecArgs {
    /// Loads and validates the files given (the shipped specs otherwise).
    ///
    /// # Errors
    /// [`BenchError::Spec`] for an unreadable or malformed file (naming it),
    /// [`BenchError::SpecFile`] for an invalid field (naming the file and the field).
    pub fn load(&self) -> Result<Specs, BenchError> {
        let robot = match &self.robot {
            Some(p) => RobotSpec::load(p).map_err(|e| in_file(Some(p), e))?,
            None => RobotSpec::shipped(),
        };
        let env = match &self.env {
            Some(p) => EnvSpec::load(p).map_err(|e| in_file(Some(p), e))?,
            None => EnvSpec::shipped(),
        };
        Ok(Specs {
            robot,
            env,
            robot_file: self.robot.clone(),
            env_file: self.env.clone(),
        })
    }
}

impl Specs {
    /// The robot on `terrain`.
    pub fn scene(&self, terrain: &TerrainSpec) -> Scene {
        Scene {
            robot: self.robot.clone(),
            terrain: terrain.clone(),
        }
    }

    /// Names the file behind a spec error of a compiled scene: the robot's or the env spec's.
    pub fn error(&self, source: SpecError) -> BenchError {
        let file = match &source {
            SpecError::Invalid { what: "robot", .. } => self.robot_file.as_deref(),
            SpecError::Invalid { what: "env", .. } => self.env_file.as_deref(),
            _ => None,
        };
        in_file(file, source)
    }

    /// `scene` compiled with `env`, errors naming the file of the offending spec.
    ///
    /// # Errors
    /// As [`CompiledScene::new`], as [`BenchError::SpecFile`] for a field of a file.
    pub fn compile(&self, scene: Scene, env: EnvSpec) -> Result<CompiledScene, BenchError> {
        CompiledScene::new(scene, env).map_err(|e| self.error(e))
    }

    /// The specs of a report over `terrains`, checked to compile on each of them.
    ///
    /// # Errors
    /// As [`compile`](Self::compile).
    pub fn report(&self, terrains: Vec<TerrainSpec>) -> Result<ReportSpecs, BenchError> {
        for t in &terrains {
            self.compile(self.scene(t), self.env.clone())?;
        }
        Ok(ReportSpecs {
            robot: self.robot.clone(),
            terrains,
            env: self.env.clone(),
        })
    }
}

/// Whether a terrain argument names a file rather than a shipped terrain: it has a path
/// separator or ends in `.toml`.
pub fn is_terrain_file(arg: &str) -> bool {
    arg.contains('/') || arg.contains(std::path::MAIN_SEPARATOR) || arg.ends_with(".toml")
}

/// A `--terrain NAME|FILE` argument.
///
/// # Errors
/// [`BenchError::Spec`] for an unknown name or an unreadable or malformed file,
/// [`BenchError::SpecFile`] for an invalid field of a file.
pub fn terrain(arg: &str) -> Result<TerrainSpec, BenchError> {
    if is_terrain_file(arg) {
        let path = Path::new(arg);
        TerrainSpec::load(path).map_err(|e| in_file(Some(path), e))
    } else {
        Ok(TerrainSpec::named(arg)?)
    }
}

/// A `--terrains` list: `all` for every shipped terrain, or comma-separated names and files.
///
/// # Errors
/// As [`terrain`]; [`BenchError::Argument`] for an empty list or a terrain named twice.
pub fn terrains(arg: &str) -> Result<Vec<TerrainSpec>, BenchError> {
    if arg.trim() == "all" {
        return TerrainSpec::NAMES.iter().map(|n| terrain(n)).collect();
    }
    let mut out: Vec<TerrainSpec> = vec![];
    for t in arg.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        let spec = terrain(t)?;
        if out.iter().any(|o| o.name == spec.name) {
            return Err(BenchError::Argument {
                arg: "--terrains",
                message: format!("terrain `{}` is listed twice", spec.name),
            });
        }
        out.push(spec);
    }
    if out.is_empty() {
        return Err(BenchError::Argument {
            arg: "--terrains",
            message: "no terrain given".into(),
        });
    }
    Ok(out)
}

/// `--rl-steps` as the env's RL step limit, 1 to
/// [`MAX_RL_STEPS`](rat_core::limits::MAX_RL_STEPS).
///
/// # Errors
/// [`BenchError::Argument`] naming `--rl-steps` for a value out of range.
pub fn rl_steps_u32(rl_steps: u64) -> Result<u32, BenchError> {
    let max = rat_core::limits::MAX_RL_STEPS;
    check_count(
        "--rl-steps",
        rl_steps,
        1,
        u64::from(max),
        "RL steps of one episode; buffers and traces grow with them",
    )?;
    Ok(rl_steps as u32)
}

/// Prints `v` as pretty JSON on stdout.
///
/// # Errors
/// [`BenchError::Output`] when stdout cannot be written (or `v` has no JSON form).
pub fn print_json<T: serde::Serialize>(v: &T) -> Result<(), BenchError> {
    let text = serde_json::to_string_pretty(v).map_err(|e| BenchError::Output {
        stream: "stdout",
        source: std::io::Error::other(e),
    })?;
    crate::output::outln(&text)
}

/// Checks a count argument against its allowed range.
///
/// # Errors
/// [`BenchError::Argument`] naming the argument, the value and the range.
pub fn check_count(
    arg: &'static str,
    value: u64,
    low: u64,
    high: u64,
    reason: &str,
) -> Result<(), BenchError> {
    if (low..=high).contains(&value) {
        Ok(())
    } else {
        Err(BenchError::Argument {
            arg,
            message: format!("{value} is outside the allowed range [{low}, {high}] ({reason})"),
        })
    }
}

/// Warns on stderr that the default policy directory (`models/policies`, relative to the current
/// directory) is absent, so that only the open-loop trot is evaluated.
///
/// # Errors
/// [`BenchError::Output`] when stderr cannot be written.
pub fn warn_no_default_policies(dir: &Path) -> Result<(), BenchError> {
    crate::output::warn(&format!(
        "no policy directory {} here (it is relative to the current directory: run from the repository root, or pass --policies DIR); only the open-loop trot is evaluated",
        dir.display()
    ))
}

/// The most episodes per policy, engine and terrain of an evaluation (`--episodes`).
pub const MAX_EPISODES: u64 = 10_000;
/// The most worker threads (`--threads`).
pub const MAX_THREADS: u64 = 256;
/// The most RL steps a training run asks for (`train --rl-steps`): 1e9 RL steps are weeks of
/// Rapier time.
pub const MAX_TRAIN_RL_STEPS: u64 = 1_000_000_000;

/// `--episodes N` checked: 1 to [`MAX_EPISODES`].
///
/// # Errors
/// [`BenchError::Argument`] out of range.
pub fn check_episodes(n: usize) -> Result<(), BenchError> {
    check_count(
        "--episodes",
        n as u64,
        1,
        MAX_EPISODES,
        "statistics need at least one episode; the time grows with them",
    )
}

/// `--threads N` checked: 1 to [`MAX_THREADS`].
///
/// # Errors
/// [`BenchError::Argument`] out of range.
pub fn check_threads(n: usize) -> Result<(), BenchError> {
    check_count(
        "--threads",
        n as u64,
        1,
        MAX_THREADS,
        "one worker per thread (PyBullet: one process each)",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terrains_parse_names_and_files() {
        assert_eq!(terrains("all").unwrap().len(), 5);
        assert!(matches!(terrains("planks,lava"), Err(BenchError::Spec(_))));
        assert!(matches!(
            terrains("flat,flat"),
            Err(BenchError::Argument { .. })
        ));
        assert!(is_terrain_file("my.toml") && is_terrain_file("dir/t") && !is_terrain_file("flat"));
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("ramp.toml");
        let planks = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/terrains/planks.toml");
        std::fs::copy(&planks, &f).unwrap();
        let t = terrain(f.to_str().unwrap()).unwrap();
        assert_eq!(t, TerrainSpec::named("planks").unwrap());
        let text = std::fs::read_to_string(&planks).unwrap();
        let bad = text.replace("finish_line_x_m = 0.95", "finish_line_x_m = nan");
        assert_ne!(
            bad, text,
            "the shipped planks file sets finish_line_x_m = 0.95"
        );
        std::fs::write(&f, bad).unwrap();
        match terrain(f.to_str().unwrap()) {
            Err(BenchError::SpecFile { path, source }) => {
                assert_eq!(path, f);
                assert!(source.to_string().contains("finish_line_x_m"), "{source}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn spec_files_are_validated_like_the_shipped_ones() {
        let dir = tempfile::tempdir().unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let robot = dir.path().join("robot.toml");
        let env = dir.path().join("env.toml");
        std::fs::copy(root.join("models/robot/rat.toml"), &robot).unwrap();
        std::fs::copy(root.join("models/env.toml"), &env).unwrap();
        let args = SpecArgs {
            robot: Some(robot.clone()),
            env: Some(env.clone()),
        };
        let specs = args.load().unwrap();
        assert_eq!(specs.robot, RobotSpec::shipped());
        assert_eq!(specs.env, EnvSpec::shipped());
        let text = std::fs::read_to_string(&robot).unwrap();
        let bad = text.replacen("torque_limit_nm = ", "torque_limit_nm = -1.0 #", 1);
        assert_ne!(bad, text);
        std::fs::write(&robot, bad).unwrap();
        match args.load() {
            Err(e @ BenchError::SpecFile { .. }) => {
                let m = e.to_string();
                assert!(
                    m.contains("robot.toml") && m.contains("torque_limit_nm"),
                    "{m}"
                );
                assert_eq!(e.exit_code(), 3);
            }
            other => panic!("{other:?}"),
        }
        std::fs::write(&env, "not toml [").unwrap();
        let e = SpecArgs {
            robot: None,
            env: Some(env.clone()),
        }
        .load()
        .unwrap_err();
        assert!(e.to_string().contains("env.toml"), "{e}");
    }
}
