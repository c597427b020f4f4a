//! Errors of evaluations and reports.

use rat_core::error::{
    BackendError, EnvError, KinematicsError, RegistryError, RolloutError, SpecError,
};
use rat_core::io::WriteError;
use rat_policies::error::CheckpointError;
use std::path::PathBuf;
use thiserror::Error;

/// An evaluation or a report that could not be made.
#[derive(Debug, Error)]
pub enum EvalError {
    /// A spec (robot, terrain, env) is invalid.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// An engine that is unknown, not compiled in, or failed to compile a scene.
    #[error(transparent)]
    Registry(#[from] RegistryError),
    /// An engine failed.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// The env failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A rollout failed (env, policy, or mismatched action spaces).
    #[error(transparent)]
    Rollout(#[from] RolloutError),
    /// The leg kinematics could not map an action (the predefined curve of a gait figure).
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// A policy file is unreadable, corrupt, or inconsistent.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// A report file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A file or directory could not be read or created.
    #[error("{path}: {source}", path = path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The authors' reference data file (`models/reference/authors-open-loop.json`) is malformed or
    /// lacks the published model's run.
    #[error("{path}: {message}", path = path.display())]
    Reference {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A policy argument that is neither `trot` nor an existing policy file or training directory.
    #[error(
        "policy `{name}` not found: no file or directory of that name (use `trot`, the path of a policy file, or a training directory)"
    )]
    UnknownPolicy {
        /// The argument given.
        name: String,
    },
    /// A training directory without `policy.json` and without `snapshots/*.json`.
    #[error(
        "{dir} is a directory but not a training run: it holds no policy.json and no snapshots/*.json",
        dir = dir.display()
    )]
    EmptyRunDirectory {
        /// The directory.
        dir: PathBuf,
    },
    /// An evaluation setting out of its range (no episode, no engine, no terrain).
    #[error("invalid evaluation setting `{field}` = {value}: {reason}")]
    Config {
        /// The setting.
        field: &'static str,
        /// Its value, printed.
        value: String,
        /// What is allowed.
        reason: &'static str,
    },
    /// A `progress.csv` lacks a column or holds a malformed value.
    #[error("{path}, line {line}: {message}", path = path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A chart could not be drawn.
    #[error("cannot draw {path}: {message}", path = path.display())]
    Plot {
        /// The SVG file.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
    /// An episode of an evaluation or transfer failed (its engine, env or policy; a PyBullet
    /// worker process that died or stopped answering, for one): which policy, engine, terrain and
    /// episode.
    #[error("{policy} on {engine}, terrain {terrain}, episode with seed {seed}: {source}")]
    Episode {
        /// The policy's label.
        policy: String,
        /// The engine.
        engine: rat_core::engine::EngineId,
        /// The terrain's name.
        terrain: String,
        /// The episode's reset seed.
        seed: u64,
        /// What failed.
        #[source]
        source: Box<EvalError>,
    },
    /// A job of the parallel runner panicked (a bug; the other jobs were stopped).
    #[error("evaluation job {job} panicked: {message}")]
    JobPanicked {
        /// Index of the job in its list.
        job: usize,
        /// The panic message.
        message: String,
    },
}

impl EvalError {
    /// Whether the error says an engine's library is missing or of the wrong version (the
    /// engine is unavailable on this machine, as opposed to failing while it runs).
    pub fn is_engine_unavailable(&self) -> bool {
        let backend = match self {
            EvalError::Episode { source, .. } => return source.is_engine_unavailable(),
            EvalError::Backend(b) => b,
            EvalError::Registry(RegistryError::Backend(b)) => b.as_ref(),
            EvalError::Registry(RegistryError::NotCompiled { .. }) => return true,
            EvalError::Env(EnvError::Backend(b)) => b,
            EvalError::Rollout(RolloutError::Env(EnvError::Backend(b))) => b,
            _ => return false,
        };
        matches!(
            backend,
            BackendError::MissingDependency { .. } | BackendError::VersionMismatch { .. }
        )
    }
}
