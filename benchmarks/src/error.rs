//! Errors of the CLI, each with an exit code a script can act on.

use rat_core::error::{BackendError, EnvError, RolloutError, SpecError};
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
}

impl BenchError {
    /// Process exit code: 2 usage, 3 spec/config/policy, 4 backend unavailable, 5 runtime failure.
    pub fn exit_code(&self) -> i32 {
        match self {
            BenchError::UnknownBackend { .. } | BenchError::Argument { .. } => 2,
            BenchError::NotCompiled { .. } => 4,
            BenchError::Spec(_) | BenchError::UnknownPolicy(_) | BenchError::Io { .. } => 3,
            BenchError::Backend(
                BackendError::MissingDependency { .. } | BackendError::VersionMismatch { .. },
            ) => 4,
            BenchError::Backend(_) | BenchError::Env(_) | BenchError::Rollout(_) => 5,
        }
    }
}
