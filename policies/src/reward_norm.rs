//! Running reward scaling ([`RewardNormConfig`]), as SB3's `VecNormalize(norm_reward=True)`.
//!
//! Each environment keeps its discounted return `R_t = gamma R_(t-1) + r_t`, reset to 0 after the
//! step that ends an episode. After a collection the trainer hands the buffer's rewards to
//! [`RewardScaler::scale`]: the returns of every transition (environment 0 first, oldest step
//! first) are merged into a running variance (Chan's parallel formula, starting from variance 1 and
//! a count of `1e-4` as SB3's `RunningMeanStd`), then every reward of the buffer is divided by
//! `sqrt(var + epsilon)` and clipped to `[-clip, clip]`. SB3 updates its statistics step by step
//! across the K environments and scales each step's rewards with the statistics of that moment;
//! here a whole collection is merged first and scaled with one factor, so that a buffer is scaled
//! consistently and the result does not depend on how the workers interleave.

use crate::buffer::RolloutBuffer;
use crate::config::RewardNormConfig;
use crate::error::NetworkError;
use serde::{Deserialize, Serialize};

/// The running statistics and per-environment returns of reward scaling (saved in a
/// [`Checkpoint`](crate::checkpoint::Checkpoint) when `reward_norm` is enabled).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardScaler {
    /// The settings.
    pub config: RewardNormConfig,
    /// Discount of the running return (the PPO `gamma`).
    pub gamma: f64,
    /// Each environment's discounted return so far in its episode.
    pub returns: Vec<f64>,
    /// Running mean of the returns (only the variance is used for scaling).
    pub mean: f64,
    /// Running (population) variance of the returns.
    pub var: f64,
    /// Number of returns merged (starts at `1e-4`).
    pub count: f64,
}

impl RewardScaler {
    /// A scaler for `num_envs` environments with no data yet.
    pub(crate) fn new(config: RewardNormConfig, gamma: f64, num_envs: usize) -> RewardScaler {
        RewardScaler {
            config,
            gamma,
            returns: vec![0.0; num_envs],
            mean: 0.0,
            var: 1.0,
            count: crate::normalizer::INITIAL_COUNT,
        }
    }

    /// The current scale factor `1 / sqrt(var + epsilon)`.
    pub(crate) fn factor(&self) -> f64 {
        1.0 / (self.var + self.config.epsilon).sqrt()
    }

    /// Updates the statistics with the rewards of `buffer`, whose environments must be this
    /// scaler's (`returns.len()`), then scales the buffer's rewards in place. A transition that
    /// ended its episode (terminated or truncated) restarts its environment's return.
    ///
    /// # Errors
    /// [`NetworkError::InputShape`] if the buffer has another number of environments.
    pub(crate) fn scale(&mut self, buffer: &mut RolloutBuffer) -> Result<(), NetworkError> {
        let k = self.returns.len();
        if buffer.num_envs() != k {
            return Err(NetworkError::InputShape {
                expected: k,
                got: buffer.num_envs(),
            });
        }
        if buffer.is_empty() {
            return Ok(());
        }
        let mut rets = Vec::with_capacity(buffer.len());
        for (s, ret_e) in buffer.segments().iter().zip(&mut self.returns) {
            let mut ret = *ret_e;
            for t in 0..s.n_steps() {
                ret = ret * self.gamma + s.rewards[t];
                rets.push(ret);
                if s.terminated[t] || s.truncated[t] {
                    ret = 0.0;
                }
            }
            *ret_e = ret;
        }
        let n = rets.len() as f64;
        let bmean = rets.iter().sum::<f64>() / n;
        let bvar = rets.iter().map(|r| (r - bmean) * (r - bmean)).sum::<f64>() / n;
        let total = self.count + n;
        let delta = bmean - self.mean;
        let m2 = self.var * self.count + bvar * n + delta * delta * self.count * n / total;
        self.mean += delta * n / total;
        self.var = m2 / total;
        self.count = total;
        let (f, c) = (self.factor(), self.config.clip);
        for r in buffer
            .segments_mut()
            .iter_mut()
            .flat_map(|s| &mut s.rewards)
        {
            *r = (*r * f).clamp(-c, c);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> RewardNormConfig {
        RewardNormConfig {
            enabled: true,
            clip: 10.0,
            epsilon: 1e-8,
        }
    }

    /// A buffer of `rewards.len() / n_steps` environments, environment-major; `ends[i]`:
    /// transition `i` is terminal (`'x'`), at the time limit (`'t'`) or neither (`'.'`).
    fn buffer(n_steps: usize, rewards: &[f64], ends: &str) -> RolloutBuffer {
        let mut b = RolloutBuffer::new(rewards.len() / n_steps, n_steps, 1, 1);
        let ends: Vec<char> = ends.chars().collect();
        for (e, s) in b.segments_mut().iter_mut().enumerate() {
            for t in 0..n_steps {
                let i = e * n_steps + t;
                s.rewards[t] = rewards[i];
                s.terminated[t] = ends[i] == 'x';
                s.truncated[t] = ends[i] == 't';
            }
        }
        b
    }

    fn rewards(b: &RolloutBuffer) -> Vec<f64> {
        b.segments()
            .iter()
            .flat_map(|s| s.rewards.iter().copied())
            .collect()
    }

    #[test]
    fn returns_are_discounted_per_environment_and_reset_at_episode_ends() {
        let mut s = RewardScaler::new(cfg(), 0.5, 2);
        // env 0: 1, 1 (done), 1; env 1: 2, 2, 2.
        let mut b = buffer(3, &[1.0, 1.0, 1.0, 2.0, 2.0, 2.0], ".x....");
        s.scale(&mut b).unwrap();
        // Returns: env 0: 1, 1.5, 1 (reset after the done); env 1: 2, 3, 3.5.
        assert_eq!(s.returns, vec![1.0, 3.5]);
        let rets = [1.0, 1.5, 1.0, 2.0, 3.0, 3.5];
        let m = rets.iter().sum::<f64>() / 6.0;
        let v = rets.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / 6.0;
        // Merged with the prior (variance 1, count 1e-4): all but the batch's own variance.
        assert!((s.var - v).abs() < 1e-3, "{} vs {v}", s.var);
        assert!((rewards(&b)[0] - 1.0 / (s.var + 1e-8).sqrt()).abs() < 1e-12);
        // The next buffer continues env 1's return; a time limit restarts it too.
        let mut b2 = buffer(3, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0], "......");
        s.scale(&mut b2).unwrap();
        assert_eq!(s.returns[1], ((3.5 * 0.5 + 1.0) * 0.5) * 0.5);
        let mut b3 = buffer(3, &[0.0, 0.0, 0.0, 1.0, 0.0, 2.0], "....t.");
        s.scale(&mut b3).unwrap();
        assert_eq!(s.returns[1], 2.0);
    }

    #[test]
    fn without_discount_the_rewards_end_with_unit_standard_deviation() {
        let mut s = RewardScaler::new(cfg(), 0.0, 1);
        let mut b = buffer(4, &[2.0, -2.0, 2.0, -2.0], "....");
        s.scale(&mut b).unwrap();
        let r = rewards(&b);
        assert!((r[0] - 1.0).abs() < 1e-3 && (r[1] + 1.0).abs() < 1e-3);
    }

    #[test]
    fn scaled_rewards_are_clipped_and_shapes_checked() {
        let mut s = RewardScaler::new(RewardNormConfig { clip: 0.5, ..cfg() }, 0.99, 1);
        let mut b = buffer(2, &[100.0, 100.0], "..");
        s.scale(&mut b).unwrap();
        assert_eq!(rewards(&b), vec![0.5, 0.5]);
        assert!(s.scale(&mut buffer(1, &[0.0, 0.0], "..")).is_err());
    }
}
