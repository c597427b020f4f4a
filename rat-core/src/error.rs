//! Typed errors of the crate. Every variant names what went wrong, where, and the offending value.

use crate::leg::Leg;
use crate::spec::ActionSpace;
use std::path::PathBuf;
use thiserror::Error;

/// A specification file or value is missing, malformed or physically meaningless.
#[derive(Debug, Error)]
pub enum SpecError {
    /// The file could not be read.
    #[error("cannot read spec file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML for this spec type.
    #[error("malformed {what} spec in {origin}: {message}")]
    Parse {
        /// Which kind of spec (`"robot"`, `"terrain"`, ...).
        what: &'static str,
        /// File path or `"<string>"`.
        origin: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A field has a value outside its meaningful range.
    #[error("invalid {what} spec: field `{field}` = {value}: {reason}")]
    Invalid {
        /// Which kind of spec.
        what: &'static str,
        /// Dotted path of the field.
        field: String,
        /// The value, printed.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// A terrain name that is not shipped.
    #[error("unknown terrain `{name}`; known terrains: {}", known.join(", "))]
    UnknownTerrain {
        /// The requested name.
        name: String,
        /// The shipped terrain names.
        known: Vec<String>,
    },
    /// An action space name that does not exist.
    #[error("unknown action space `{name}`; use `hierarchical` or `joint`")]
    UnknownActionSpace {
        /// The requested name.
        name: String,
    },
    /// A file larger than any spec or configuration (read whole, so its size is bounded).
    #[error("{path} is {bytes} bytes; a spec or configuration file has at most {limit} bytes", path = path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size (bytes).
        bytes: u64,
        /// The largest size read (bytes).
        limit: u64,
    },
    /// A gait preset name that does not exist.
    #[error("unknown gait `{name}`; known gaits: {}", known.join(", "))]
    UnknownGait {
        /// The requested name.
        name: String,
        /// The known preset names.
        known: Vec<String>,
    },
}

impl SpecError {
    pub(crate) fn invalid(
        what: &'static str,
        field: impl Into<String>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        SpecError::Invalid {
            what,
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// Inverse kinematics could not place a foot at the requested point.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum KinematicsError {
    /// The target lies outside the annulus the two links can reach.
    #[error(
        "foot target ({x_m:.5}, {z_m:.5}) m of leg {leg} is unreachable: distance {distance_m:.5} m from the hip, reach [{min_reach_m:.5}, {max_reach_m:.5}] m"
    )]
    Unreachable {
        /// The leg.
        leg: Leg,
        /// Target, forward coordinate in the leg plane relative to the hip (m).
        x_m: f64,
        /// Target, upward coordinate in the leg plane relative to the hip (m).
        z_m: f64,
        /// Distance of the target from the hip axis (m).
        distance_m: f64,
        /// Smallest reachable distance `|l1 - l_a|` (m).
        min_reach_m: f64,
        /// Largest reachable distance `l1 + l_a` (m).
        max_reach_m: f64,
    },
    /// The target has a NaN or infinite coordinate.
    #[error("foot target ({x_m}, {z_m}) m of leg {leg} is not finite")]
    NonFinite {
        /// The leg.
        leg: Leg,
        /// Forward coordinate (m).
        x_m: f64,
        /// Upward coordinate (m).
        z_m: f64,
    },
}

/// The gait timing does not give a whole, positive number of physics steps per time cluster.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum TimingError {
    /// Eq. 9 gives a fractional or non-positive `n_step`.
    #[error(
        "eq. 9 gives n_step = 1/(f T0 N_div) = {n_step_exact} for f = {frequency_hz} Hz, T0 = {timestep_s} s, N_div = {n_div}: not a positive whole number"
    )]
    NotWhole {
        /// Gait frequency (Hz).
        frequency_hz: f64,
        /// Physics timestep (s).
        timestep_s: f64,
        /// Number of cycle divisions.
        n_div: u32,
        /// The exact value of eq. 9.
        n_step_exact: f64,
    },
    /// A parameter that must be positive and finite is not.
    #[error("gait timing parameter `{field}` = {value} must be positive and finite")]
    NonPositive {
        /// Which parameter.
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

/// Why a simulation was declared diverged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DivergenceReason {
    /// A state or sensor value became NaN or infinite.
    #[error("non-finite value in {quantity}")]
    NonFinite {
        /// Which quantity (e.g. `"qpos"`, `"imu_velocity"`).
        quantity: String,
    },
    /// The engine itself reported an instability (e.g. MuJoCo's bad QACC warning).
    #[error("engine warning: {message}")]
    EngineWarning {
        /// The engine's message.
        message: String,
    },
    /// Bodies penetrate or move far beyond what the robot can physically do.
    #[error("{quantity} = {value} exceeds the limit {limit}")]
    OutOfBounds {
        /// Which quantity (e.g. `"body speed (m/s)"`, `"penetration depth (m)"`).
        quantity: String,
        /// The observed value.
        value: f64,
        /// The limit it exceeded.
        limit: f64,
    },
}

/// Errors of a [`PhysicsBackend`](crate::backend::PhysicsBackend).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BackendError {
    /// The simulation blew up; the episode must end.
    #[error("{backend} simulation diverged at t = {sim_time_s:.4} s: {reason}")]
    Diverged {
        /// Backend name.
        backend: String,
        /// Simulated time of the failure (s).
        sim_time_s: f64,
        /// What was detected.
        reason: DivergenceReason,
    },
    /// An engine library or package is not installed.
    #[error("{backend}: {what} is missing; install it with: {install}")]
    MissingDependency {
        /// Backend name.
        backend: String,
        /// What is missing (library, Python package).
        what: String,
        /// The command that installs it.
        install: String,
    },
    /// The installed engine is not the version this crate binds.
    #[error(
        "{backend}: found {found}, but this build needs {expected}; install it with: {install}"
    )]
    VersionMismatch {
        /// Backend name.
        backend: String,
        /// Version required.
        expected: String,
        /// Version found.
        found: String,
        /// The command that installs the right version.
        install: String,
    },
    /// The engine refused the compiled scene (a model its own compiler rejects, a loader that
    /// fails). Specs never get here: they are validated when the
    /// [`CompiledScene`](crate::scene::CompiledScene) is built, with [`SpecError`].
    #[error("{backend}: cannot build the model: {message}")]
    Build {
        /// Backend name.
        backend: String,
        /// The engine's or compiler's message.
        message: String,
    },
    /// The robot uses a part this engine does not implement yet (e.g. the faithful twin's tendons
    /// on an engine whose port of them has not landed).
    #[error(
        "{backend} does not support {part} yet; run this robot on an engine that does (mujoco)"
    )]
    Unsupported {
        /// Backend name.
        backend: String,
        /// The unsupported part of the robot, e.g. `"the faithful twin's leg tendons"`.
        part: String,
    },
    /// A setting or option of the backend itself (not of the specs) lies outside its range.
    #[error("{backend}: invalid setting `{field}` = {value}: {reason}")]
    Invalid {
        /// Backend name.
        backend: String,
        /// Dotted name of the setting (e.g. `"divergence.max_penetration_m"`).
        field: String,
        /// The rejected value, printed.
        value: String,
        /// The allowed range (e.g. `"must be at least 1"`).
        reason: String,
    },
    /// The engine failed in a way that is not a divergence.
    #[error("{backend}: engine error: {message}")]
    Engine {
        /// Backend name.
        backend: String,
        /// The engine's message.
        message: String,
    },
    /// A snapshot could not be taken or restored.
    #[error("{backend}: snapshot error: {message}")]
    Snapshot {
        /// Backend name.
        backend: String,
        /// What failed.
        message: String,
    },
}

impl BackendError {
    /// A [`BackendError::Invalid`] for the setting `field` of `backend`.
    pub fn invalid(
        backend: &str,
        field: impl Into<String>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> BackendError {
        BackendError::Invalid {
            backend: backend.to_string(),
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// Errors of the [`Env`](crate::env::Env) loop.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EnvError {
    /// The action has the wrong number of components.
    #[error("action has {got} components, the {space} action space needs {expected}")]
    ActionLength {
        /// Expected length.
        expected: usize,
        /// Received length.
        got: usize,
        /// The env's action space.
        space: ActionSpace,
    },
    /// An action component is NaN or infinite.
    #[error("action component {index} is not finite ({value})")]
    ActionNotFinite {
        /// Component index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An action component lies outside the action space.
    #[error("action component {index} = {value} lies outside [{low}, {high}]")]
    ActionOutOfRange {
        /// Component index.
        index: usize,
        /// The value.
        value: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// `step` was called before `reset` or after the episode ended.
    #[error("the episode has ended (or never started): call reset before step")]
    NeedsReset,
    /// A foot target could not be reached.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// The backend failed (other than a divergence, which ends the episode instead).
    #[error(transparent)]
    Backend(#[from] BackendError),
}

/// Errors of a [`Policy`](crate::policy::Policy).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PolicyError {
    /// The observation has the wrong length for this policy.
    #[error("policy `{policy}` takes {expected} observation values, got {got}")]
    ObservationLength {
        /// Policy name.
        policy: String,
        /// Expected length.
        expected: usize,
        /// Received length.
        got: usize,
    },
    /// The action buffer has the wrong length.
    #[error("policy `{policy}` writes {expected} action values, the buffer holds {got}")]
    ActionLength {
        /// Policy name.
        policy: String,
        /// Expected length.
        expected: usize,
        /// Buffer length.
        got: usize,
    },
    /// The policy produced a NaN or infinite action.
    #[error("policy `{policy}` produced a non-finite action component {index}")]
    NonFinite {
        /// Policy name.
        policy: String,
        /// Component.
        index: usize,
    },
}

/// Errors of a [`rollout`](crate::rollout::rollout).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RolloutError {
    /// The env failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The policy failed.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// Policy and env disagree on the action space.
    #[error("policy `{policy}` acts in the {policy_space} action space, the env in {env_space}")]
    ActionSpace {
        /// Policy name.
        policy: String,
        /// The policy's space.
        policy_space: ActionSpace,
        /// The env's space.
        env_space: ActionSpace,
    },
}

/// Errors of an engine [`Registry`](crate::engine::Registry).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RegistryError {
    /// No engine of that name is known.
    #[error("unknown engine `{name}`; this build has: {}", available.join(", "))]
    Unknown {
        /// The requested name.
        name: String,
        /// The engines this build can run.
        available: Vec<String>,
    },
    /// A known engine this build does not include.
    #[error("engine `{name}` is not compiled into this build (build with --features {feature}); this build has: {}", available.join(", "))]
    NotCompiled {
        /// The engine's name.
        name: String,
        /// The cargo feature that includes it.
        feature: &'static str,
        /// The engines this build can run.
        available: Vec<String>,
    },
    /// Two engines registered under one id.
    #[error("engine `{name}` is registered twice")]
    Duplicate {
        /// The engine's name.
        name: String,
    },
    /// A list names an engine twice.
    #[error("engine `{name}` is listed twice")]
    Repeated {
        /// The engine's name.
        name: String,
    },
    /// A list of engines is empty.
    #[error("the list of engines is empty")]
    Empty,
    /// The engine failed to compile a scene.
    #[error(transparent)]
    Backend(Box<BackendError>),
}
