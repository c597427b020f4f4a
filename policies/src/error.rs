//! Typed errors of the crate. Every variant names what went wrong, where, and the offending value.

use rat_core::error::{BackendError, EnvError, PolicyError, SpecError};
use std::path::PathBuf;
use thiserror::Error;

/// A network shape or buffer does not fit.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum NetworkError {
    /// The layer sizes do not describe a network.
    #[error("invalid network shape: {reason}")]
    Shape {
        /// What is wrong.
        reason: String,
    },
    /// A parameter (or gradient) slice is shorter than the layout needs.
    #[error("parameter slice holds {got} values, the network needs {expected}")]
    ParamLength {
        /// Needed length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// `network.initial_action` lies outside the action space's range.
    #[error(
        "network.initial_action = {value} lies outside the {space} action range [{low}, {high}]"
    )]
    InitialAction {
        /// The configured value.
        value: f64,
        /// The action space's name.
        space: &'static str,
        /// Lower bound of the range.
        low: f64,
        /// Upper bound of the range.
        high: f64,
    },
    /// A helper thread of a sharded minibatch stopped (it panicked).
    #[error("a helper thread of the PPO update failed")]
    ShardFailed,
    /// An input batch has the wrong number of rows (features).
    #[error("input has {got} features per sample, the network takes {expected}")]
    InputShape {
        /// Expected features.
        expected: usize,
        /// Actual features.
        got: usize,
    },
}

/// A saved policy state contradicts itself.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("`{field}`: {reason}")]
pub struct InconsistentState {
    /// The offending field.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

/// The PPO configuration file is missing, malformed or meaningless.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read PPO config {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML for [`PpoConfig`](crate::config::PpoConfig) (unknown or missing
    /// keys, wrong types).
    #[error("malformed PPO config {origin}: {message}")]
    Parse {
        /// File path or `"<string>"`.
        origin: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A value is outside its meaningful range.
    #[error("invalid PPO config: `{field}` = {value}: {reason}")]
    Invalid {
        /// Name of the field (dotted for nested tables).
        field: String,
        /// The value, printed.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
}

impl ConfigError {
    pub(crate) fn invalid(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        ConfigError::Invalid {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// A checkpoint or policy file cannot be written, read, or does not belong to the requested run.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is larger than any checkpoint or policy file (it is read whole).
    #[error("{path} is {bytes} bytes; a checkpoint or policy file has at most {limit} bytes", path = path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size (bytes).
        bytes: u64,
        /// The largest size read (bytes).
        limit: u64,
    },
    /// The file is empty: nothing was ever written to it (not one of this crate's files, or a
    /// write that was cut off before its first byte).
    #[error("{path} is empty (0 bytes): not a {expected} file", path = path.display())]
    Empty {
        /// The file.
        path: PathBuf,
        /// The format expected (`"rat-ppo-checkpoint"`, `"rat-ppo-policy"`).
        expected: &'static str,
    },
    /// The file ends early (a write that was cut off, or a truncated copy).
    #[error("{path} is truncated: its body has {found} bytes, its header announces {expected}")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Bytes announced by the header.
        expected: u64,
        /// Bytes present.
        found: u64,
    },
    /// The body's CRC-32 does not match the header: the file was altered or damaged.
    #[error("{path} is corrupt: CRC-32 of its body is {computed:08x}, the header says {stored}")]
    ChecksumMismatch {
        /// The file.
        path: PathBuf,
        /// The checksum in the header (as written, hex).
        stored: String,
        /// The checksum of the bytes present.
        computed: u32,
    },
    /// The file is not in this crate's format (not JSON, no header line, a damaged header).
    #[error("{path} is not a readable {expected} file: {reason}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// The format expected (`"rat-ppo-checkpoint"`, `"rat-ppo-policy"`).
        expected: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The file is a different kind of file of this crate (e.g. a policy given as checkpoint).
    #[error("{path} is a `{found}` file, expected `{expected}`")]
    WrongFormat {
        /// The file.
        path: PathBuf,
        /// Expected format tag.
        expected: &'static str,
        /// Format tag found.
        found: String,
    },
    /// A format version this build cannot read.
    #[error("{path} has format version {found}; this build reads version {supported}")]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// Version found.
        found: u32,
        /// Version supported.
        supported: u32,
    },
    /// The checksum is right but the content contradicts itself (e.g. a parameter vector of the
    /// wrong length for the architecture it names).
    #[error("{path}: inconsistent content: `{field}`: {reason}")]
    Inconsistent {
        /// The file.
        path: PathBuf,
        /// The field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The checkpoint belongs to another run than the one requested (architecture, observation or
    /// action space, configuration, scene, seed, number of environments, backend).
    #[error(
        "checkpoint does not match this run: `{field}` is {checkpoint} in the checkpoint but {requested} here"
    )]
    Mismatch {
        /// What differs.
        field: String,
        /// The checkpoint's value.
        checkpoint: String,
        /// The requested value.
        requested: String,
    },
    /// A value to be saved is NaN or infinite (JSON cannot carry it, and the run has diverged).
    #[error("cannot save {what}: value {index} is not finite ({value})")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// Index of the first offending value.
        index: usize,
        /// The value.
        value: f64,
    },
}

impl From<rat_core::io::WriteError> for CheckpointError {
    fn from(e: rat_core::io::WriteError) -> Self {
        CheckpointError::Io {
            path: e.path,
            source: e.source,
        }
    }
}

/// Errors of the PPO trainer.
#[derive(Debug, Error)]
pub enum TrainError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The scene or env spec is invalid.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A network shape is invalid.
    #[error(transparent)]
    Network(#[from] NetworkError),
    /// Building the backend of a worker failed.
    #[error("environment {env}: cannot build the backend: {source}")]
    Backend {
        /// Environment index.
        env: usize,
        /// The backend's error.
        #[source]
        source: BackendError,
    },
    /// An environment failed while stepping or resetting (a diverged simulation, a PyBullet
    /// worker process that died).
    #[error("environment {env}, episode {episode}: {source}")]
    Env {
        /// Environment index.
        env: usize,
        /// The environment's episode number (0-based) when it failed.
        episode: u64,
        /// The env's error.
        #[source]
        source: EnvError,
    },
    /// The policy failed (e.g. produced a non-finite action).
    #[error("environment {env}: {source}")]
    Policy {
        /// Environment index.
        env: usize,
        /// The policy's error.
        #[source]
        source: PolicyError,
    },
    /// A worker thread stopped unexpectedly (it panicked or its channel closed).
    #[error("environment {env}: worker thread died: {message}")]
    WorkerDied {
        /// Environment index.
        env: usize,
        /// The panic message, if any.
        message: String,
    },
    /// Training diverged: a loss or gradient became NaN or infinite.
    #[error(
        "update {update}: {quantity} is not finite ({value}); lower learning_rate or check the rewards"
    )]
    NonFinite {
        /// Update number (0-based).
        update: u64,
        /// Which quantity.
        quantity: &'static str,
        /// The value.
        value: f64,
    },
    /// Replaying an environment's current episode on resume did not reproduce the saved
    /// observation: the backend is not deterministic, or it differs from the one that was saved.
    #[error(
        "environment {env}: replaying {steps} steps of episode {episode} gave observation {got:?}, the checkpoint saved {expected:?}; the backend is not deterministic or not the one the checkpoint was made with"
    )]
    ReplayMismatch {
        /// Environment index.
        env: usize,
        /// Episode number.
        episode: u64,
        /// Steps replayed.
        steps: u64,
        /// Saved observation.
        expected: Vec<f64>,
        /// Replayed observation.
        got: Vec<f64>,
    },
    /// A checkpoint problem.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
}
