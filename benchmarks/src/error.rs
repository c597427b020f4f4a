//! Errors of the CLI, each with an exit code a script can act on.

use rat_core::error::{BackendError, EnvError, RolloutError, SpecError};
use rat_policies::error::{CheckpointError, ConfigError, TrainError};
use std::path::PathBuf;
use thiserror::Error;

/// A CLI failure.
#[derive(Debug, Error)]
pub enum BenchError {
    /// A backend name nobody knows.
    #[error("unknown backend `{name}`; backends compiled into this build: {}", if compiled.is_empty() { "(none)".to_string() } else { compiled.join(", ") })]
    UnknownBackend {
        /// The name given.
        name: String,
        /// Backends compiled in.
        compiled: Vec<String>,
    },
    /// A known backend that this build does not include.
    #[error("backend `{name}` is not compiled into this build (compiled: {}); rebuild with `--features {name}`{}", if compiled.is_empty() { "(none)".to_string() } else { compiled.join(", ") }, if name == "rapier" { "" } else { " after running scripts/setup-venv.sh" })]
    NotCompiled {
        /// The backend.
        name: String,
        /// Backends compiled in.
        compiled: Vec<String>,
    },
    /// A spec or configuration problem.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The backend failed.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// The env failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A rollout failed.
    #[error(transparent)]
    Rollout(#[from] RolloutError),
    /// A policy argument that is neither a known policy nor a readable policy file.
    #[error("unknown policy `{0}`: use `trot` or the path of a policy file")]
    UnknownPolicy(String),
    /// Bad command-line value.
    #[error("invalid argument {arg}: {message}")]
    Argument {
        /// Which argument.
        arg: &'static str,
        /// What is wrong.
        message: String,
    },
    /// File I/O.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The PPO configuration file is unreadable or invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A checkpoint or policy file is unreadable, corrupt, or belongs to another run.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Training failed.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// `train` without `--resume` into a directory that already holds a run.
    #[error(
        "{dir} already holds a training run ({checkpoint} exists): pass --resume to continue it, or choose another --out"
    )]
    RunExists {
        /// The output directory.
        dir: PathBuf,
        /// Its checkpoint.
        checkpoint: PathBuf,
    },
    /// `train --resume` into a directory without a checkpoint.
    #[error(
        "nothing to resume: {checkpoint} does not exist; run without --resume to start training in {dir}"
    )]
    NothingToResume {
        /// The output directory.
        dir: PathBuf,
        /// The missing checkpoint.
        checkpoint: PathBuf,
    },
    /// A `progress.csv` lacks a column or holds a malformed value.
    #[error("{path}, line {line}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The training curve could not be drawn.
    #[error("cannot draw {path}: {message}")]
    Plot {
        /// The SVG file.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
}

impl BenchError {
    /// Process exit code: 2 usage, 3 spec/config/policy/checkpoint, 4 backend unavailable, 5 runtime
    /// failure.
    pub fn exit_code(&self) -> i32 {
        match self {
            BenchError::UnknownBackend { .. }
            | BenchError::Argument { .. }
            | BenchError::RunExists { .. }
            | BenchError::NothingToResume { .. } => 2,
            BenchError::Config(_)
            | BenchError::Checkpoint(_)
            | BenchError::Plot { .. }
            | BenchError::Csv { .. } => 3,
            BenchError::Train(t) => match t {
                TrainError::Config(_)
                | TrainError::Spec(_)
                | TrainError::Network(_)
                | TrainError::Checkpoint(_) => 3,
                TrainError::Backend {
                    source:
                        BackendError::MissingDependency { .. } | BackendError::VersionMismatch { .. },
                    ..
                } => 4,
                _ => 5,
            },
            BenchError::NotCompiled { .. } => 4,
            BenchError::Spec(_) | BenchError::UnknownPolicy(_) | BenchError::Io { .. } => 3,
            BenchError::Backend(
                BackendError::MissingDependency { .. } | BackendError::VersionMismatch { .. },
            ) => 4,
            BenchError::Backend(_) | BenchError::Env(_) | BenchError::Rollout(_) => 5,
        }
    }
}
