//! The Gaussian MLP policy of eq. 14 with its value network.
//!
//! `pi(a | s) = N(mu_theta(s), sigma_theta)`: an MLP gives the mean from the normalised observation
//! (12 inputs in the hierarchical space; two hidden layers of 64 with tanh by default), the
//! standard deviation is `exp(log_std)` with `log_std` a state-independent parameter vector (the
//! paper's "separate and independent network layer"), and a separate MLP of the same shape gives the
//! state value for PPO. The Gaussian acts in the normalised space `[-1, 1]` of
//! [`dist`](crate::dist); the env receives the clipped, rescaled action.
//!
//! All parameters sit in one flat vector: mean network, then `log_std`, then value network.
//!
//! ```
//! use rat_policies::GaussianMlp;
//! use rat_policies::config::PpoConfig;
//! use rat_policies::rat_core::policy::Policy;
//! use rat_policies::rat_core::spec::ActionSpace;
//! let c = PpoConfig::sb3();
//! let mut p = GaussianMlp::new(ActionSpace::Hierarchical, &c.network, c.obs_norm, 0).unwrap();
//! p.set_deterministic(true);
//! let mut a = [0.0; 4];
//! p.act(&[0.0; 12], &mut a).unwrap();
//! // Orthogonal init with output gain 0.01 gives a mean near 0: a = (0 + 1) / 2.
//! assert!(a.iter().all(|x| (x - 0.5).abs() < 0.05));
//! ```

use crate::config::{NetworkConfig, ObsNormConfig};
use crate::dist::{log_prob, to_env_action, to_normalized};
use crate::error::{InconsistentState, NetworkError};
use crate::mlp::{MlpLayout, MlpWorkspace};
use crate::normalizer::ObsNormalizer;
use crate::rng::{STREAM_ACT, STREAM_INIT, standard_normal, stream};
use nalgebra::DMatrix;
use rand_chacha::ChaCha8Rng;
use rat_core::error::PolicyError;
use rat_core::policy::{Policy, check_buffers};
use rat_core::spec::ActionSpace;
use serde::{Deserialize, Serialize};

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
pub struct ActOutcome {
    /// Log-probability of the env action under the policy (nats).
    pub log_prob: f64,
    /// The value estimate of the observation.
    pub value: f64,
}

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

/// The Gaussian MLP policy (eq. 14) with a value network.
#[derive(Debug, Clone)]
pub struct GaussianMlp {
    action_space: ActionSpace,
    network: NetworkConfig,
    pub(crate) actor: MlpLayout,
    pub(crate) log_std_at: usize,
    pub(crate) critic: MlpLayout,
    pub(crate) params: Vec<f64>,
    normalizer: ObsNormalizer,
    deterministic: bool,
    sampler: ChaCha8Rng,
    scratch: ActScratch,
}

impl GaussianMlp {
    /// A freshly initialised policy for `action_space`, its networks seeded from stream
    /// [`STREAM_INIT`] of `seed`.
    ///
    /// # Errors
    /// [`NetworkError::Shape`] for a zero hidden width.
    pub fn new(
        action_space: ActionSpace,
        network: &NetworkConfig,
        obs_norm: ObsNormConfig,
        seed: u64,
    ) -> Result<GaussianMlp, NetworkError> {
        let (actor, log_std_at, critic) = layouts(action_space, network)?;
        let mut params = vec![0.0; critic.end()];
        let mut rng = stream(seed, STREAM_INIT);
        if network.ortho_init {
            actor.init_orthogonal(&mut params, std::f64::consts::SQRT_2, 0.01, &mut rng)?;
            critic.init_orthogonal(&mut params, std::f64::consts::SQRT_2, 1.0, &mut rng)?;
        } else {
            for layout in [&actor, &critic] {
                init_uniform_fan_in(layout, &mut params, &mut rng);
            }
        }
        params[log_std_at..log_std_at + action_space.action_dim()].fill(network.log_std_init);
        if let Some(a) = network.initial_action {
            let (low, high) = action_space.action_bounds();
            if !(a.is_finite() && (low..=high).contains(&a)) {
                return Err(NetworkError::InitialAction {
                    value: a,
                    space: action_space.name(),
                    low,
                    high,
                });
            }
            actor
                .output_bias_mut(&mut params)?
                .fill(to_normalized(a, low, high));
        }
        Ok(GaussianMlp {
            action_space,
            network: network.clone(),
            actor,
            log_std_at,
            critic,
            params,
            normalizer: ObsNormalizer::new(action_space.observation_dim(), obs_norm),
            deterministic: false,
            sampler: stream(seed, STREAM_ACT),
            scratch: ActScratch::default(),
        })
    }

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

    /// Evaluation mode: `true` acts with the mean (clipped and rescaled), `false` samples.
    pub fn set_deterministic(&mut self, deterministic: bool) {
        self.deterministic = deterministic;
    }

    /// Whether [`Policy::act`] returns the mean action.
    pub fn is_deterministic(&self) -> bool {
        self.deterministic
    }

    /// Seeds the sampler [`Policy::act`] uses in stochastic mode.
    pub fn set_sampling_seed(&mut self, seed: u64) {
        self.sampler = stream(seed, STREAM_ACT);
    }

    /// The action space.
    pub fn action_space(&self) -> ActionSpace {
        self.action_space
    }

    /// The architecture.
    pub fn network(&self) -> &NetworkConfig {
        &self.network
    }

    /// Observation dimension.
    pub fn observation_dim(&self) -> usize {
        self.action_space.observation_dim()
    }

    /// Action dimension.
    pub fn action_dim(&self) -> usize {
        self.action_space.action_dim()
    }

    /// Number of trainable parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// The flat parameters (mean network, `log_std`, value network).
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// The flat parameters, mutably.
    pub fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    /// The state-independent log standard deviations (normalised action space).
    pub fn log_std(&self) -> &[f64] {
        &self.params[self.log_std_at..self.log_std_at + self.action_dim()]
    }

    /// Mean standard deviation over the action components (normalised action space).
    pub fn mean_std(&self) -> f64 {
        self.log_std().iter().map(|l| l.exp()).sum::<f64>() / self.action_dim() as f64
    }

    /// The observation normaliser.
    pub fn normalizer(&self) -> &ObsNormalizer {
        &self.normalizer
    }

    /// The observation normaliser, mutably (the trainer merges each rollout into it).
    pub fn normalizer_mut(&mut self) -> &mut ObsNormalizer {
        &mut self.normalizer
    }

    /// Action bounds of the env.
    pub fn action_bounds(&self) -> (f64, f64) {
        self.action_space.action_bounds()
    }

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
    pub fn sample(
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

fn layouts(
    space: ActionSpace,
    network: &NetworkConfig,
) -> Result<(MlpLayout, usize, MlpLayout), NetworkError> {
    let (obs, act) = (space.observation_dim(), space.action_dim());
    let sizes: Vec<usize> = std::iter::once(obs)
        .chain(network.policy_hidden.iter().copied())
        .chain(std::iter::once(act))
        .collect();
    let actor = MlpLayout::new(&sizes, network.activation, 0)?;
    let log_std_at = actor.end();
    let sizes: Vec<usize> = std::iter::once(obs)
        .chain(network.value_hidden.iter().copied())
        .chain(std::iter::once(1))
        .collect();
    let critic = MlpLayout::new(&sizes, network.activation, log_std_at + act)?;
    Ok((actor, log_std_at, critic))
}

/// PyTorch's default `nn.Linear` initialisation: weights and biases uniform in `+-1/sqrt(fan_in)`.
fn init_uniform_fan_in(layout: &MlpLayout, params: &mut [f64], rng: &mut ChaCha8Rng) {
    let mut o = layout.offset();
    for w in layout.sizes().windows(2) {
        let bound = 1.0 / (w[0] as f64).sqrt();
        for p in &mut params[o..o + w[0] * w[1] + w[1]] {
            *p = (crate::rng::uniform_open0(rng) * 2.0 - 1.0) * bound;
        }
        o += w[0] * w[1] + w[1];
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
    use super::*;
    use crate::config::PpoConfig;

    fn policy(space: ActionSpace) -> GaussianMlp {
        let c = PpoConfig::sb3();
        GaussianMlp::new(space, &c.network, c.obs_norm, 5).unwrap()
    }

    #[test]
    fn shapes_follow_the_action_space() {
        let p = policy(ActionSpace::Hierarchical);
        assert_eq!((p.observation_dim(), p.action_dim()), (12, 4));
        // 12*64+64 + 64*64+64 + 64*4+4 (mean) + 4 (log std) + 12*64+64 + 64*64+64 + 64+1 (value)
        assert_eq!(p.num_params(), 5252 + 4 + 5057);
        assert_eq!(p.log_std(), &[0.0; 4]);
        let j = policy(ActionSpace::Joint);
        assert_eq!((j.observation_dim(), j.action_dim()), (16, 8));
    }

    #[test]
    fn initial_action_sets_the_untrained_mean() {
        let c = PpoConfig::sb3();
        let obs: Vec<f64> = (0..12).map(|i| (i as f64 * 0.7).cos()).collect();
        let mut a = [0.0; 4];
        for (target, ortho) in [(1.0, true), (0.8, true), (0.25, false)] {
            let mut net = c.network.clone();
            net.initial_action = Some(target);
            net.ortho_init = ortho;
            let mut p = GaussianMlp::new(ActionSpace::Hierarchical, &net, c.obs_norm, 3).unwrap();
            p.set_deterministic(true);
            p.act(&obs, &mut a).unwrap();
            // Orthogonal init: output weights of gain 0.01 leave the mean within a few hundredths.
            let tol = if ortho { 0.05 } else { 0.5 };
            assert!(
                a.iter().all(|x| (x - target).abs() < tol),
                "{target}: {a:?}"
            );
            if ortho {
                // Only the output biases differ from the default initialisation.
                let base =
                    GaussianMlp::new(ActionSpace::Hierarchical, &c.network, c.obs_norm, 3).unwrap();
                let differ = p
                    .params()
                    .iter()
                    .zip(base.params())
                    .filter(|(x, y)| x != y)
                    .count();
                assert_eq!(differ, 4);
            }
        }
        // In the joint space the value is a normalised motor signal in [-1, 1].
        let mut net = c.network.clone();
        net.initial_action = Some(-0.5);
        let mut j = GaussianMlp::new(ActionSpace::Joint, &net, c.obs_norm, 3).unwrap();
        j.set_deterministic(true);
        let mut aj = [0.0; 8];
        j.act(&[0.1; 16], &mut aj).unwrap();
        assert!(aj.iter().all(|x| (x + 0.5).abs() < 0.05), "{aj:?}");
        // Outside the hierarchical range [0, 1]: a typed error.
        assert!(matches!(
            GaussianMlp::new(ActionSpace::Hierarchical, &net, c.obs_norm, 3),
            Err(NetworkError::InitialAction { value, .. }) if value == -0.5
        ));
    }

    #[test]
    fn deterministic_mode_acts_with_the_mean_and_stochastic_mode_explores() {
        let mut p = policy(ActionSpace::Joint);
        let obs: Vec<f64> = (0..16).map(|i| (i as f64 * 0.3).sin()).collect();
        p.set_deterministic(true);
        let (mut a, mut b) = ([0.0; 8], [0.0; 8]);
        p.act(&obs, &mut a).unwrap();
        p.act(&obs, &mut b).unwrap();
        assert_eq!(a, b);
        p.set_deterministic(false);
        p.act(&obs, &mut b).unwrap();
        assert_ne!(a, b);
        assert!(b.iter().all(|x| (-1.0..=1.0).contains(x)));
    }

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

    #[test]
    fn wrong_buffers_are_typed_errors() {
        let mut p = policy(ActionSpace::Hierarchical);
        assert!(matches!(
            p.act(&[0.0; 16], &mut [0.0; 4]),
            Err(PolicyError::ObservationLength {
                expected: 12,
                got: 16,
                ..
            })
        ));
        assert!(matches!(
            p.act(&[0.0; 12], &mut [0.0; 8]),
            Err(PolicyError::ActionLength { .. })
        ));
    }
}
