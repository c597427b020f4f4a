//! Acting: the trainer's sampled actions with their log-probabilities and values, the
//! deterministic action, and the [`Policy`] implementation.

use super::GaussianMlp;
use crate::dist::{log_prob, to_env_action};
use crate::error::NetworkError;
use crate::mlp::MlpWorkspace;
use crate::rng::standard_normal;
use nalgebra::DMatrix;
use rand_chacha::ChaCha8Rng;
use rat_core::error::PolicyError;
use rat_core::policy::{Policy, check_buffers};
use rat_core::spec::ActionSpace;

/// Scratch space for acting on one observation (reused between calls).
#[derive(Debug, Clone, Default)]
pub struct ActScratch {
    obs: DMatrix<f64>,
    actor: MlpWorkspace,
    critic: MlpWorkspace,
    mean: Vec<f64>,
}

/// What one stochastic action of the trainer produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ActOutcome {
    /// Log-probability of the env action under the policy (nats).
    pub(crate) log_prob: f64,
    /// The value estimate of the observation.
    pub(crate) value: f64,
}

impl GaussianMlp {
    fn forward_one(
        &self,
        norm_obs: &[f64],
        scratch: &mut ActScratch,
        want_value: bool,
    ) -> Result<Option<f64>, NetworkError> {
        let d = self.observation_dim();
        if scratch.obs.shape() != (d, 1) {
            scratch.obs = DMatrix::zeros(d, 1);
        }
        scratch.obs.as_mut_slice().copy_from_slice(norm_obs);
        let mean = self
            .actor
            .forward(&self.params, &scratch.obs.as_view(), &mut scratch.actor)?;
        scratch.mean.clear();
        scratch.mean.extend_from_slice(mean.as_slice());
        if want_value {
            let v =
                self.critic
                    .forward(&self.params, &scratch.obs.as_view(), &mut scratch.critic)?;
            Ok(Some(v[(0, 0)]))
        } else {
            Ok(None)
        }
    }

    /// The value estimate of a raw (unnormalised) observation.
    ///
    /// # Errors
    /// [`PolicyError::ObservationLength`] for a wrongly sized observation.
    pub fn value(&self, raw_obs: &[f64], scratch: &mut ActScratch) -> Result<f64, PolicyError> {
        self.check_obs(raw_obs)?;
        let mut norm = [0.0; rat_core::env::MAX_OBSERVATION];
        let norm = &mut norm[..raw_obs.len()];
        self.normalizer.normalize(raw_obs, norm);
        let d = self.observation_dim();
        if scratch.obs.shape() != (d, 1) {
            scratch.obs = DMatrix::zeros(d, 1);
        }
        scratch.obs.as_mut_slice().copy_from_slice(norm);
        let v = self
            .critic
            .forward(&self.params, &scratch.obs.as_view(), &mut scratch.critic)
            .map_err(|_| self.obs_len_error(raw_obs.len()))?;
        Ok(v[(0, 0)])
    }

    /// The trainer's action: normalises `raw_obs` into `norm_obs`, samples `u ~ N(mu, sigma)` with
    /// `rng`, writes the env action (clipped and rescaled) into `action`, and returns its
    /// log-probability (see [`dist`](crate::dist)) and the value estimate.
    ///
    /// # Errors
    /// [`PolicyError`] for wrongly sized buffers or a non-finite output.
    pub(crate) fn sample(
        &self,
        raw_obs: &[f64],
        rng: &mut ChaCha8Rng,
        scratch: &mut ActScratch,
        norm_obs: &mut [f64],
        action: &mut [f64],
    ) -> Result<ActOutcome, PolicyError> {
        check_buffers(self.name(), self.action_space, raw_obs, action)?;
        if norm_obs.len() != raw_obs.len() {
            return Err(self.obs_len_error(norm_obs.len()));
        }
        self.normalizer.normalize(raw_obs, norm_obs);
        let value = self
            .forward_one(norm_obs, scratch, true)
            .map_err(|_| self.obs_len_error(raw_obs.len()))?
            .unwrap_or(f64::NAN);
        let (low, high) = self.action_bounds();
        let log_std = self.log_std();
        for (j, a) in action.iter_mut().enumerate() {
            let u = scratch.mean[j] + log_std[j].exp() * standard_normal(rng);
            *a = to_env_action(u, low, high);
        }
        let lp = log_prob(action, &scratch.mean, log_std, low, high, None, None);
        if let Some(index) = action.iter().position(|a| !a.is_finite()) {
            return Err(PolicyError::NonFinite {
                policy: self.name().to_string(),
                index,
            });
        }
        if !(lp.is_finite() && value.is_finite()) {
            return Err(PolicyError::NonFinite {
                policy: self.name().to_string(),
                index: 0,
            });
        }
        Ok(ActOutcome {
            log_prob: lp,
            value,
        })
    }

    /// The deterministic action (mean, clipped and rescaled) for a raw observation.
    ///
    /// # Errors
    /// [`PolicyError`] for wrongly sized buffers or a non-finite output.
    pub fn mean_action(
        &self,
        raw_obs: &[f64],
        scratch: &mut ActScratch,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        check_buffers(self.name(), self.action_space, raw_obs, action)?;
        let mut norm = [0.0; rat_core::env::MAX_OBSERVATION];
        let norm = &mut norm[..raw_obs.len()];
        self.normalizer.normalize(raw_obs, norm);
        self.forward_one(norm, scratch, false)
            .map_err(|_| self.obs_len_error(raw_obs.len()))?;
        let (low, high) = self.action_bounds();
        for (j, a) in action.iter_mut().enumerate() {
            *a = to_env_action(scratch.mean[j], low, high);
            if !a.is_finite() {
                return Err(PolicyError::NonFinite {
                    policy: self.name().to_string(),
                    index: j,
                });
            }
        }
        Ok(())
    }

    fn check_obs(&self, raw_obs: &[f64]) -> Result<(), PolicyError> {
        if raw_obs.len() != self.observation_dim() {
            return Err(self.obs_len_error(raw_obs.len()));
        }
        Ok(())
    }

    fn obs_len_error(&self, got: usize) -> PolicyError {
        PolicyError::ObservationLength {
            policy: self.name().to_string(),
            expected: self.observation_dim(),
            got,
        }
    }
}

impl Policy for GaussianMlp {
    fn name(&self) -> &str {
        "gaussian_mlp"
    }

    fn action_space(&self) -> ActionSpace {
        self.action_space
    }

    fn act(&mut self, observation: &[f64], action: &mut [f64]) -> Result<(), PolicyError> {
        let mut scratch = std::mem::take(&mut self.scratch);
        let out = if self.deterministic {
            self.mean_action(observation, &mut scratch, action)
        } else {
            let mut rng = self.sampler.clone();
            let mut norm = [0.0; rat_core::env::MAX_OBSERVATION];
            let n = observation.len().min(norm.len());
            let r = self
                .sample(observation, &mut rng, &mut scratch, &mut norm[..n], action)
                .map(|_| ());
            self.sampler = rng;
            r
        };
        self.scratch = scratch;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::policy;
    use super::*;
    use crate::rng::stream;

    #[test]
    fn sampled_actions_stay_in_the_action_space_and_hit_the_bounds() {
        let p = policy(ActionSpace::Hierarchical);
        let mut rng = stream(1, 99);
        let mut s = ActScratch::default();
        let (mut norm, mut a) = ([0.0; 12], [0.0; 4]);
        let mut at_bounds = 0;
        for _ in 0..500 {
            let out = p
                .sample(&[0.1; 12], &mut rng, &mut s, &mut norm, &mut a)
                .unwrap();
            assert!(a.iter().all(|x| (0.0..=1.0).contains(x)));
            at_bounds += a.iter().filter(|&&x| x == 0.0 || x == 1.0).count();
            let again = log_prob(&a, &s.mean, p.log_std(), 0.0, 1.0, None, None);
            assert_eq!(out.log_prob, again);
        }
        // sigma = 1 around mean 0: about 32 % of the components are clipped.
        assert!((500..800).contains(&at_bounds), "{at_bounds}");
    }
}
