//! The Gaussian MLP policy of eq. 14 with its value network.
//!
//! `pi(a | s) = N(mu_theta(s), sigma_theta)`: an MLP gives the mean from the normalised observation
//! (12 inputs in the hierarchical space; two hidden layers of 64 with tanh by default), the
//! standard deviation is `exp(log_std)` with `log_std` a state-independent parameter vector (the
//! paper's "separate and independent network layer"), and a separate MLP of the same shape gives the
//! state value for PPO. The Gaussian acts in a normalised space where `[-1, 1]` spans the env's
//! action range (the crate docs' *action convention*); the env receives the clipped, rescaled
//! action.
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

mod act;
mod state;

pub use crate::normalizer::ObsNormalizer;
pub use act::ActScratch;
pub use state::PolicyState;

use crate::config::{NetworkConfig, ObsNormConfig};
use crate::dist::to_normalized;
use crate::error::NetworkError;
use crate::mlp::MlpLayout;
use crate::rng::{STREAM_ACT, STREAM_INIT, stream};
use rand_chacha::ChaCha8Rng;
use rat_core::spec::ActionSpace;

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
    /// 0 of `seed` (see [`rng`](crate::rng)).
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

    /// Evaluation mode: `true` acts with the mean (clipped and rescaled), `false` samples.
    pub fn set_deterministic(&mut self, deterministic: bool) {
        self.deterministic = deterministic;
    }

    /// Whether [`Policy::act`](rat_core::policy::Policy::act) returns the mean action.
    pub fn is_deterministic(&self) -> bool {
        self.deterministic
    }

    /// Seeds the sampler [`Policy::act`](rat_core::policy::Policy::act) uses in stochastic mode.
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
    pub(crate) fn normalizer_mut(&mut self) -> &mut ObsNormalizer {
        &mut self.normalizer
    }

    /// Action bounds of the env.
    pub(crate) fn action_bounds(&self) -> (f64, f64) {
        self.action_space.action_bounds()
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PpoConfig;
    use rat_core::error::PolicyError;
    use rat_core::policy::Policy;

    pub(super) fn policy(space: ActionSpace) -> GaussianMlp {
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
