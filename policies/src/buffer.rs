//! The rollout buffer of Algorithm 1 (its `beta`) and generalised advantage estimation.
//!
//! The buffer holds `n_steps` transitions of each of `num_envs` environments, environment-major
//! (transition `t` of environment `e` at index `e * n_steps + t`). It is filled by one collection,
//! used by one update and then overwritten.
//!
//! # Episode ends
//!
//! A transition that ends its episode in a terminal state (`terminated`: a fall or a divergence)
//! bootstraps nothing: its target is its reward. A transition cut by the time limit (`truncated`) is
//! not terminal, so its target bootstraps with the value of the observation the episode was cut at
//! (`terminal_values`, computed by the policy that acted). In both cases the advantage recursion
//! stops there, since the next transition belongs to a new episode. The last transition of the
//! buffer bootstraps with the value of the environment's current observation (`last_values`).
//!
//! ```
//! use rat_policies::buffer::RolloutBuffer;
//! let mut b = RolloutBuffer::new(1, 2, 1, 1);
//! b.rewards.copy_from_slice(&[1.0, 1.0]);
//! b.values.copy_from_slice(&[0.5, 0.5]);
//! b.terminated[1] = true;
//! b.compute_gae(1.0, 1.0);
//! // Undiscounted: returns are the rewards to go of the episode.
//! assert_eq!(b.returns, vec![2.0, 1.0]);
//! ```

/// Transitions of one collection, and their advantages and returns once computed.
#[derive(Debug, Clone, PartialEq)]
pub struct RolloutBuffer {
    num_envs: usize,
    n_steps: usize,
    obs_dim: usize,
    act_dim: usize,
    /// Normalised observations the policy saw, `obs_dim` per transition.
    pub obs: Vec<f64>,
    /// Actions the envs received (clipped into the action space), `act_dim` per transition.
    pub actions: Vec<f64>,
    /// Log-probabilities of `actions` under the acting policy.
    pub log_probs: Vec<f64>,
    /// Value estimates of `obs` by the acting policy.
    pub values: Vec<f64>,
    /// Rewards.
    pub rewards: Vec<f64>,
    /// The transition ended its episode in a terminal state.
    pub terminated: Vec<bool>,
    /// The transition ended its episode at the time limit.
    pub truncated: Vec<bool>,
    /// For truncated transitions: the value of the final observation (0 elsewhere).
    pub terminal_values: Vec<f64>,
    /// Per environment: the value of its observation after the last transition.
    pub last_values: Vec<f64>,
    /// GAE advantages (after [`compute_gae`](Self::compute_gae)).
    pub advantages: Vec<f64>,
    /// Value targets `advantages + values`.
    pub returns: Vec<f64>,
}

impl RolloutBuffer {
    /// An empty (zeroed) buffer.
    pub fn new(num_envs: usize, n_steps: usize, obs_dim: usize, act_dim: usize) -> RolloutBuffer {
        let n = num_envs * n_steps;
        RolloutBuffer {
            num_envs,
            n_steps,
            obs_dim,
            act_dim,
            obs: vec![0.0; n * obs_dim],
            actions: vec![0.0; n * act_dim],
            log_probs: vec![0.0; n],
            values: vec![0.0; n],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            terminal_values: vec![0.0; n],
            last_values: vec![0.0; num_envs],
            advantages: vec![0.0; n],
            returns: vec![0.0; n],
        }
    }

    /// Number of transitions, `num_envs * n_steps`.
    pub fn len(&self) -> usize {
        self.num_envs * self.n_steps
    }

    /// True for a buffer of no transitions.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Environments.
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Transitions per environment.
    pub fn n_steps(&self) -> usize {
        self.n_steps
    }

    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action dimension.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Index of transition `t` of environment `env`.
    pub fn index(&self, env: usize, t: usize) -> usize {
        env * self.n_steps + t
    }

    /// GAE(`gamma`, `lambda`) (Schulman et al. 2016) per environment, backwards in time:
    /// `delta_t = r_t + gamma V_next - V(s_t)`, `A_t = delta_t + gamma lambda c_t A_(t+1)`, with
    /// `V_next` = 0 after a terminal transition, the final observation's value after a truncated one,
    /// `V(s_(t+1))` otherwise, and `c_t` = 0 when the episode ended at `t`. Sets `advantages` and
    /// `returns = advantages + values`.
    pub fn compute_gae(&mut self, gamma: f64, lambda: f64) {
        for e in 0..self.num_envs {
            let mut next_adv = 0.0;
            for t in (0..self.n_steps).rev() {
                let i = self.index(e, t);
                let (next_value, cont) = if self.terminated[i] {
                    (0.0, 0.0)
                } else if self.truncated[i] {
                    (self.terminal_values[i], 0.0)
                } else if t + 1 == self.n_steps {
                    (self.last_values[e], 1.0)
                } else {
                    (self.values[i + 1], 1.0)
                };
                let delta = self.rewards[i] + gamma * next_value - self.values[i];
                let adv = delta + gamma * lambda * cont * next_adv;
                self.advantages[i] = adv;
                self.returns[i] = adv + self.values[i];
                next_adv = adv;
            }
        }
    }

    /// `1 - Var(returns - values) / Var(returns)` over the buffer (NaN when the returns are
    /// constant): how much of the return's variance the value estimates explain.
    pub fn explained_variance(&self) -> f64 {
        let n = self.len() as f64;
        let var = |xs: &mut dyn Iterator<Item = f64>| {
            let v: Vec<f64> = xs.collect();
            let m = v.iter().sum::<f64>() / n;
            v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n
        };
        let vr = var(&mut self.returns.iter().copied());
        let vd = var(&mut self.returns.iter().zip(&self.values).map(|(r, v)| r - v));
        if vr == 0.0 { f64::NAN } else { 1.0 - vd / vr }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_matches_a_hand_computation() {
        // One env, 3 steps, no episode end: gamma 0.9, lambda 0.8.
        let mut b = RolloutBuffer::new(1, 3, 1, 1);
        b.rewards.copy_from_slice(&[1.0, 2.0, 3.0]);
        b.values.copy_from_slice(&[0.5, 1.0, 1.5]);
        b.last_values[0] = 2.0;
        b.compute_gae(0.9, 0.8);
        let d2 = 3.0 + 0.9 * 2.0 - 1.5; // 3.3
        let d1 = 2.0 + 0.9 * 1.5 - 1.0; // 2.35
        let d0 = 1.0 + 0.9 * 1.0 - 0.5; // 1.4
        let a2 = d2;
        let a1 = d1 + 0.72 * a2;
        let a0 = d0 + 0.72 * a1;
        for (got, want) in b.advantages.iter().zip([a0, a1, a2]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert!((b.returns[0] - (a0 + 0.5)).abs() < 1e-12);
    }

    #[test]
    fn termination_bootstraps_nothing_and_truncation_bootstraps_the_final_value() {
        let mut b = RolloutBuffer::new(2, 2, 1, 1);
        // Env 0: terminal at t = 0. Env 1: truncated at t = 0 with final value 10.
        for e in 0..2 {
            let i = b.index(e, 0);
            b.rewards[i] = 1.0;
            b.values[i] = 0.25;
            b.values[i + 1] = 100.0; // first value of the next episode: must not leak back
            b.rewards[i + 1] = 0.0;
        }
        b.terminated[0] = true;
        b.truncated[2] = true;
        b.terminal_values[2] = 10.0;
        b.last_values.copy_from_slice(&[100.0, 100.0]);
        b.compute_gae(0.5, 1.0);
        assert_eq!(b.advantages[0], 1.0 - 0.25);
        assert_eq!(b.returns[0], 1.0);
        assert_eq!(b.advantages[2], 1.0 + 0.5 * 10.0 - 0.25);
        assert_eq!(b.returns[2], 6.0);
        // The second transitions bootstrap from last_values.
        assert_eq!(b.advantages[1], 0.0 + 0.5 * 100.0 - 100.0);
    }

    #[test]
    fn explained_variance_of_perfect_and_useless_values() {
        let mut b = RolloutBuffer::new(1, 4, 1, 1);
        b.returns.copy_from_slice(&[1.0, 2.0, 3.0, 4.0]);
        b.values.copy_from_slice(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(b.explained_variance(), 1.0);
        b.values.fill(2.5);
        assert_eq!(b.explained_variance(), 0.0);
    }
}
