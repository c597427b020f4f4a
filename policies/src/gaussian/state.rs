//! The serialisable state of a [`GaussianMlp`] and the policy rebuilt from it.

use super::{ActScratch, GaussianMlp, ObsNormalizer, layouts};
use crate::config::NetworkConfig;
use crate::error::InconsistentState;
use crate::rng::{STREAM_ACT, stream};
use rat_core::spec::ActionSpace;
use serde::{Deserialize, Serialize};

/// The serialisable content of a [`GaussianMlp`]: architecture, parameters, normaliser.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyState {
    /// The action space the policy acts in.
    pub action_space: ActionSpace,
    /// Observation dimension (12 or 16).
    pub observation_dim: usize,
    /// Action dimension (4 or 8).
    pub action_dim: usize,
    /// Architecture.
    pub network: NetworkConfig,
    /// Flat parameters: mean network, `log_std`, value network.
    pub params: Vec<f64>,
    /// Observation normaliser.
    pub normalizer: ObsNormalizer,
}

impl GaussianMlp {
    /// Rebuilds a policy from its saved state (deterministic mode off).
    ///
    /// # Errors
    /// [`InconsistentState`] when the parameters, normaliser or dimensions do not fit the
    /// architecture and action space the state names, or a value is not finite.
    pub fn from_state(state: PolicyState) -> Result<GaussianMlp, InconsistentState> {
        let bad = |field: &str, reason: String| InconsistentState {
            field: field.to_string(),
            reason,
        };
        let space = state.action_space;
        if state.observation_dim != space.observation_dim() {
            return Err(bad(
                "observation_dim",
                format!(
                    "{} but the {} action space has {}",
                    state.observation_dim,
                    space.name(),
                    space.observation_dim()
                ),
            ));
        }
        if state.action_dim != space.action_dim() {
            return Err(bad(
                "action_dim",
                format!(
                    "{} but the {} action space has {}",
                    state.action_dim,
                    space.name(),
                    space.action_dim()
                ),
            ));
        }
        let bounded = |e: crate::error::ConfigError| match e {
            crate::error::ConfigError::Invalid {
                field,
                value,
                reason,
            } => bad(&field, format!("value {value}: {reason}")),
            e => bad("network", e.to_string()),
        };
        crate::limits::check_network("network", &state.network).map_err(bounded)?;
        crate::limits::check_obs_norm("normalizer.config", &state.normalizer.config)
            .map_err(bounded)?;
        let (actor, log_std_at, critic) =
            layouts(space, &state.network).map_err(|e| bad("network", e.to_string()))?;
        if state.params.len() != critic.end() {
            return Err(bad(
                "params",
                format!(
                    "{} values, the architecture needs {}",
                    state.params.len(),
                    critic.end()
                ),
            ));
        }
        if let Some(i) = state.params.iter().position(|p| !p.is_finite()) {
            return Err(bad("params", format!("value {i} is not finite")));
        }
        let n = &state.normalizer;
        if n.mean.len() != space.observation_dim() || n.var.len() != space.observation_dim() {
            return Err(bad(
                "normalizer",
                format!(
                    "mean/var of length {}/{}, observations have {}",
                    n.mean.len(),
                    n.var.len(),
                    space.observation_dim()
                ),
            ));
        }
        if !(n.count.is_finite() && n.count > 0.0)
            || n.var.iter().any(|v| !(v.is_finite() && *v >= 0.0))
            || n.mean.iter().any(|m| !m.is_finite())
        {
            return Err(bad(
                "normalizer",
                "count must be positive, means finite, variances finite and non-negative".into(),
            ));
        }
        Ok(GaussianMlp {
            action_space: space,
            network: state.network,
            actor,
            log_std_at,
            critic,
            params: state.params,
            normalizer: state.normalizer,
            deterministic: false,
            sampler: stream(0, STREAM_ACT),
            scratch: ActScratch::default(),
        })
    }

    /// The saved state.
    pub fn to_state(&self) -> PolicyState {
        PolicyState {
            action_space: self.action_space,
            observation_dim: self.observation_dim(),
            action_dim: self.action_dim(),
            network: self.network.clone(),
            params: self.params.clone(),
            normalizer: self.normalizer.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::policy;
    use super::*;

    #[test]
    fn state_round_trip_and_inconsistent_states() {
        let p = policy(ActionSpace::Hierarchical);
        let s = p.to_state();
        let q = GaussianMlp::from_state(s.clone()).unwrap();
        assert_eq!(q.params(), p.params());
        let mut bad = s.clone();
        bad.params.pop();
        assert_eq!(GaussianMlp::from_state(bad).unwrap_err().field, "params");
        let mut bad = s.clone();
        bad.observation_dim = 16;
        assert_eq!(
            GaussianMlp::from_state(bad).unwrap_err().field,
            "observation_dim"
        );
        let mut bad = s.clone();
        bad.normalizer.var[3] = -1.0;
        assert_eq!(
            GaussianMlp::from_state(bad).unwrap_err().field,
            "normalizer"
        );
        let mut bad = s;
        bad.params[7] = f64::NAN;
        assert_eq!(GaussianMlp::from_state(bad).unwrap_err().field, "params");
    }
}
