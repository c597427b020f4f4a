//! The bindings' errors and their Python exception.

use pyo3::PyErr;
use pyo3::exceptions::PyValueError;
use rat_core::error::{EnvError, SpecError};

pyo3::create_exception!(
    _native,
    RatError,
    pyo3::exceptions::PyException,
    "An error of the Rust library (spec, engine, env, policy, training or evaluation); the message names the field, value and range."
);

/// Everything a binding can fail with.
#[derive(Debug, thiserror::Error)]
pub enum BindingError {
    /// A spec did not load or validate.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The env refused a call or its engine failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// An engine could not be found or compiled.
    #[error(transparent)]
    Registry(#[from] rat_core::error::RegistryError),
    /// An engine failed.
    #[error(transparent)]
    Backend(#[from] rat_core::error::BackendError),
    /// Evaluation, transfer or report writing failed.
    #[error(transparent)]
    Eval(#[from] rat_eval::error::EvalError),
    /// A policy file did not load or a policy failed.
    #[error(transparent)]
    Checkpoint(#[from] rat_policies::CheckpointError),
    /// A policy refused an observation.
    #[error(transparent)]
    Policy(#[from] rat_core::error::PolicyError),
    /// Training failed.
    #[error(transparent)]
    Train(#[from] rat_policies::TrainError),
    /// An argument from Python is out of range (`field`, `value`, the accepted range).
    #[error("{field} = {value}: {expected}")]
    Argument {
        /// The argument.
        field: &'static str,
        /// What was passed.
        value: String,
        /// What is accepted.
        expected: String,
    },
    /// JSON (de)serialisation of a result failed.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

impl From<BindingError> for PyErr {
    fn from(e: BindingError) -> PyErr {
        match e {
            BindingError::Argument { .. } => PyValueError::new_err(e.to_string()),
            other => RatError::new_err(other.to_string()),
        }
    }
}

/// Shorthand.
pub type Result<T, E = BindingError> = std::result::Result<T, E>;
