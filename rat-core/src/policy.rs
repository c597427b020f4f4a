//! The policy trait: maps an observation to an action.

use crate::error::PolicyError;
use crate::spec::ActionSpace;

/// A control policy for the [`Env`](crate::env::Env).
pub trait Policy: Send {
    /// Display name.
    fn name(&self) -> &str;

    /// The action space the policy acts in.
    fn action_space(&self) -> ActionSpace;

    /// Called at the start of every episode (clears recurrent or open-loop state).
    fn reset(&mut self) {}

    /// Writes the action for `observation` into `action` (length
    /// [`ActionSpace::action_dim`]). The caller clips the action into the action space.
    ///
    /// # Errors
    /// [`PolicyError`] for wrongly sized buffers or a non-finite output.
    fn act(&mut self, observation: &[f64], action: &mut [f64]) -> Result<(), PolicyError>;
}

impl<P: Policy + ?Sized> Policy for Box<P> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn action_space(&self) -> ActionSpace {
        (**self).action_space()
    }
    fn reset(&mut self) {
        (**self).reset()
    }
    fn act(&mut self, observation: &[f64], action: &mut [f64]) -> Result<(), PolicyError> {
        (**self).act(observation, action)
    }
}

/// Checks the buffer sizes a policy receives.
///
/// # Errors
/// [`PolicyError::ObservationLength`] or [`PolicyError::ActionLength`].
pub fn check_buffers(
    policy: &str,
    space: ActionSpace,
    observation: &[f64],
    action: &[f64],
) -> Result<(), PolicyError> {
    if observation.len() != space.observation_dim() {
        return Err(PolicyError::ObservationLength {
            policy: policy.to_string(),
            expected: space.observation_dim(),
            got: observation.len(),
        });
    }
    if action.len() != space.action_dim() {
        return Err(PolicyError::ActionLength {
            policy: policy.to_string(),
            expected: space.action_dim(),
            got: action.len(),
        });
    }
    Ok(())
}
