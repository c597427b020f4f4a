//! Errors of the CLI, each with an exit code a script can act on.

use rat_core::error::{BackendError, RegistryError, SpecError};
use rat_core::io::WriteError;
use rat_eval::EvalError;
use rat_policies::error::{CheckpointError, ConfigError, TrainError};
use std::path::PathBuf;
use thiserror::Error;

/// A CLI failure.
#[derive(Debug, Error)]
pub enum BenchError {
    /// An evaluation or report failed (engine, env, policy, files).
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// An engine that is unknown or not compiled into this build.
    #[error(transparent)]
    Registry(#[from] RegistryError),
    /// A spec or configuration problem.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A spec file given on the command line (`--robot`, `--env`, `--terrain`) is invalid.
    #[error("{path}: {source}", path = path.display())]
    SpecFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the field.
        #[source]
        source: SpecError,
    },
    /// The backend failed.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// Bad command-line value.
    #[error("invalid argument {arg}: {message}")]
    Argument {
        /// Which argument.
        arg: &'static str,
        /// What is wrong.
        message: String,
    },
    /// File I/O.
    #[error("{path}: {source}", path = path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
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
        "{dir} already holds a training run ({checkpoint} exists): pass --resume to continue it, or choose another --out",
        dir = dir.display(),
        checkpoint = checkpoint.display()
    )]
    RunExists {
        /// The output directory.
        dir: PathBuf,
        /// Its checkpoint.
        checkpoint: PathBuf,
    },
    /// `train --resume` into a directory without a checkpoint.
    #[error(
        "nothing to resume: {checkpoint} does not exist; run without --resume to start training in {dir}",
        dir = dir.display(),
        checkpoint = checkpoint.display()
    )]
    NothingToResume {
        /// The output directory.
        dir: PathBuf,
        /// The missing checkpoint.
        checkpoint: PathBuf,
    },
}

fn unavailable(b: &BackendError) -> bool {
    matches!(
        b,
        BackendError::MissingDependency { .. } | BackendError::VersionMismatch { .. }
    )
}

fn registry_code(r: &RegistryError) -> i32 {
    match r {
        RegistryError::Unknown { .. } | RegistryError::Repeated { .. } | RegistryError::Empty => 2,
        RegistryError::NotCompiled { .. } => 4,
        RegistryError::Duplicate { .. } => 5,
        RegistryError::Backend(b) if unavailable(b) => 4,
        RegistryError::Backend(_) => 5,
    }
}

impl BenchError {
    /// Process exit code: 2 usage, 3 spec/config/policy/checkpoint/file, 4 engine unavailable
    /// (not compiled in, or its library missing), 5 runtime failure.
    pub fn exit_code(&self) -> i32 {
        match self {
            BenchError::Argument { .. }
            | BenchError::RunExists { .. }
            | BenchError::NothingToResume { .. } => 2,
            BenchError::Registry(r) => registry_code(r),
            BenchError::Config(_)
            | BenchError::Checkpoint(_)
            | BenchError::Spec(_)
            | BenchError::SpecFile { .. }
            | BenchError::Io { .. }
            | BenchError::Write(_) => 3,
            BenchError::Train(t) => match t {
                TrainError::Config(_)
                | TrainError::Spec(_)
                | TrainError::Network(_)
                | TrainError::Checkpoint(_) => 3,
                TrainError::Backend { source, .. } if unavailable(source) => 4,
                _ => 5,
            },
            BenchError::Backend(b) if unavailable(b) => 4,
            BenchError::Backend(_) => 5,
            BenchError::Eval(e) => match e {
                EvalError::Config { .. } => 2,
                EvalError::Registry(r) => registry_code(r),
                EvalError::Spec(_)
                | EvalError::Checkpoint(_)
                | EvalError::Write(_)
                | EvalError::Io { .. }
                | EvalError::UnknownPolicy { .. }
                | EvalError::EmptyRunDirectory { .. }
                | EvalError::Csv { .. }
                | EvalError::Plot { .. } => 3,
                e if e.is_engine_unavailable() => 4,
                _ => 5,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_kind_of_failure() {
        let registry = rat_eval::registry::builtin();
        let unknown = BenchError::from(registry.parse("bullet").unwrap_err());
        assert_eq!(unknown.exit_code(), 2);
        let missing = BenchError::Backend(BackendError::MissingDependency {
            backend: "pybullet".into(),
            what: "pybullet".into(),
            install: "scripts/setup-venv.sh".into(),
        });
        assert_eq!(missing.exit_code(), 4);
        let e = BenchError::Eval(EvalError::UnknownPolicy { name: "x".into() });
        assert_eq!(e.exit_code(), 3);
        let e = BenchError::Eval(EvalError::Config {
            field: "episodes",
            value: "0".into(),
            reason: "at least one",
        });
        assert_eq!(e.exit_code(), 2);
    }
}
