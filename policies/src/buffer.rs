//! The rollout buffer of Algorithm 1 (its `beta`) and generalised advantage estimation.
//!
//! The buffer holds `n_steps` transitions of each of `num_envs` environments as one [`Segment`] per
//! environment. A segment is both what a worker fills during a collection (the trainer lends each
//! worker its environment's segment and gets it back filled, see [`workers`](crate::workers)) and
//! the buffer's storage for that environment: there is no copy between collection and update. A
//! buffer is filled by one collection, used by one update and then overwritten.
//!
//! Transitions are numbered environment-major: transition `t` of environment `e` has index
//! `e * n_steps + t`, the order in which the update shuffles them and every sum over the buffer
//! runs.
//!
//! # Episode ends
//!
//! A transition that ends its episode in a terminal state (`terminated`: a fall or a divergence)
//! bootstraps nothing: its target is its reward. A transition cut by the time limit (`truncated`) is
//! not terminal, so its target bootstraps with the value of the observation the episode was cut at
//! (`terminal_values`, computed by the policy that acted). In both cases the advantage recursion
//! stops there, since the next transition belongs to a new episode. The last transition of a
//! segment bootstraps with the value of the environment's current observation (`last_value`).

/// One environment's `n_steps` transitions of a collection, and their advantages and returns once
/// computed.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Segment {
    /// Normalised observations the policy saw, `obs_dim` per transition.
    pub(crate) obs: Vec<f64>,
    /// The same observations raw (for the normaliser), `obs_dim` per transition.
    pub(crate) raw_obs: Vec<f64>,
    /// Actions the env received (clipped into the action space), `act_dim` per transition.
    pub(crate) actions: Vec<f64>,
    /// Log-probabilities of `actions` under the acting policy.
    pub(crate) log_probs: Vec<f64>,
    /// Value estimates of `obs` by the acting policy.
    pub(crate) values: Vec<f64>,
    /// Rewards.
    pub(crate) rewards: Vec<f64>,
    /// The transition ended its episode in a terminal state.
    pub(crate) terminated: Vec<bool>,
    /// The transition ended its episode at the time limit.
    pub(crate) truncated: Vec<bool>,
    /// For truncated transitions: the value of the final observation (0 elsewhere).
    pub(crate) terminal_values: Vec<f64>,
    /// The value of the environment's observation after the last transition.
    pub(crate) last_value: f64,
    /// GAE advantages (after [`compute_gae`](Self::compute_gae)).
    pub(crate) advantages: Vec<f64>,
    /// Value targets `advantages + values`.
    pub(crate) returns: Vec<f64>,
}

impl Segment {
    /// A zeroed segment of `n_steps` transitions.
    pub(crate) fn new(n_steps: usize, obs_dim: usize, act_dim: usize) -> Segment {
        Segment {
            obs: vec![0.0; n_steps * obs_dim],
            raw_obs: vec![0.0; n_steps * obs_dim],
            actions: vec![0.0; n_steps * act_dim],
            log_probs: vec![0.0; n_steps],
            values: vec![0.0; n_steps],
            rewards: vec![0.0; n_steps],
            terminated: vec![false; n_steps],
            truncated: vec![false; n_steps],
            terminal_values: vec![0.0; n_steps],
            last_value: 0.0,
            advantages: vec![0.0; n_steps],
            returns: vec![0.0; n_steps],
        }
    }

    /// Number of transitions.
    pub(crate) fn n_steps(&self) -> usize {
        self.log_probs.len()
    }

    /// GAE(`gamma`, `lambda`) (Schulman et al. 2016) backwards in time:
    /// `delta_t = r_t + gamma V_next - V(s_t)`, `A_t = delta_t + gamma lambda c_t A_(t+1)`, with
    /// `V_next` = 0 after a terminal transition, the final observation's value after a truncated one,
    /// `V(s_(t+1))` otherwise, and `c_t` = 0 when the episode ended at `t`. Sets `advantages` and
    /// `returns = advantages + values`.
    pub(crate) fn compute_gae(&mut self, gamma: f64, lambda: f64) {
        let n = self.n_steps();
        let mut next_adv = 0.0;
        for t in (0..n).rev() {
            let (next_value, cont) = if self.terminated[t] {
                (0.0, 0.0)
            } else if self.truncated[t] {
                (self.terminal_values[t], 0.0)
            } else if t + 1 == n {
                (self.last_value, 1.0)
            } else {
                (self.values[t + 1], 1.0)
            };
            let delta = self.rewards[t] + gamma * next_value - self.values[t];
            let adv = delta + gamma * lambda * cont * next_adv;
            self.advantages[t] = adv;
            self.returns[t] = adv + self.values[t];
            next_adv = adv;
        }
    }
}

/// Transitions of one collection, one [`Segment`] per environment.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RolloutBuffer {
    n_steps: usize,
    obs_dim: usize,
    act_dim: usize,
    segments: Vec<Segment>,
}

impl RolloutBuffer {
    /// An empty (zeroed) buffer.
    pub(crate) fn new(
        num_envs: usize,
        n_steps: usize,
        obs_dim: usize,
        act_dim: usize,
    ) -> RolloutBuffer {
        RolloutBuffer {
            n_steps,
            obs_dim,
            act_dim,
            segments: (0..num_envs)
                .map(|_| Segment::new(n_steps, obs_dim, act_dim))
                .collect(),
        }
    }

    /// Number of transitions, `num_envs * n_steps`.
    pub(crate) fn len(&self) -> usize {
        self.segments.len() * self.n_steps
    }

    /// True for a buffer of no transitions.
    pub(crate) fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Environments.
    pub(crate) fn num_envs(&self) -> usize {
        self.segments.len()
    }

    /// Transitions per environment.
    pub(crate) fn n_steps(&self) -> usize {
        self.n_steps
    }

    /// Observation dimension.
    pub(crate) fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action dimension.
    pub(crate) fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// The segments, in environment order.
    pub(crate) fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The segments, mutably (a collection fills them).
    pub(crate) fn segments_mut(&mut self) -> &mut [Segment] {
        &mut self.segments
    }

    /// A zeroed segment of this buffer's shape.
    pub(crate) fn empty_segment(&self) -> Segment {
        Segment::new(self.n_steps, self.obs_dim, self.act_dim)
    }

    /// The segment and time step of transition `index` (environment-major numbering).
    pub(crate) fn transition(&self, index: usize) -> (&Segment, usize) {
        (&self.segments[index / self.n_steps], index % self.n_steps)
    }

    /// [`Segment::compute_gae`] for every environment.
    pub(crate) fn compute_gae(&mut self, gamma: f64, lambda: f64) {
        for s in &mut self.segments {
            s.compute_gae(gamma, lambda);
        }
    }

    /// `1 - Var(returns - values) / Var(returns)` over the buffer (NaN when the returns are
    /// constant): how much of the return's variance the value estimates explain.
    pub(crate) fn explained_variance(&self) -> f64 {
        let n = self.len() as f64;
        let var = |xs: &mut dyn Iterator<Item = f64>| {
            let v: Vec<f64> = xs.collect();
            let m = v.iter().sum::<f64>() / n;
            v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n
        };
        let vr = var(&mut self.segments.iter().flat_map(|s| s.returns.iter().copied()));
        let vd = var(&mut self
            .segments
            .iter()
            .flat_map(|s| s.returns.iter().zip(&s.values).map(|(r, v)| r - v)));
        if vr == 0.0 { f64::NAN } else { 1.0 - vd / vr }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undiscounted_returns_are_the_rewards_to_go() {
        let mut b = RolloutBuffer::new(1, 2, 1, 1);
        let s = &mut b.segments_mut()[0];
        s.rewards.copy_from_slice(&[1.0, 1.0]);
        s.values.copy_from_slice(&[0.5, 0.5]);
        s.terminated[1] = true;
        b.compute_gae(1.0, 1.0);
        assert_eq!(b.segments()[0].returns, vec![2.0, 1.0]);
    }

    #[test]
    fn gae_matches_a_hand_computation() {
        // One env, 3 steps, no episode end: gamma 0.9, lambda 0.8.
        let mut b = RolloutBuffer::new(1, 3, 1, 1);
        let s = &mut b.segments_mut()[0];
        s.rewards.copy_from_slice(&[1.0, 2.0, 3.0]);
        s.values.copy_from_slice(&[0.5, 1.0, 1.5]);
        s.last_value = 2.0;
        b.compute_gae(0.9, 0.8);
        let d2 = 3.0 + 0.9 * 2.0 - 1.5; // 3.3
        let d1 = 2.0 + 0.9 * 1.5 - 1.0; // 2.35
        let d0 = 1.0 + 0.9 * 1.0 - 0.5; // 1.4
        let a2 = d2;
        let a1 = d1 + 0.72 * a2;
        let a0 = d0 + 0.72 * a1;
        let s = &b.segments()[0];
        for (got, want) in s.advantages.iter().zip([a0, a1, a2]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert!((s.returns[0] - (a0 + 0.5)).abs() < 1e-12);
    }

    #[test]
    fn termination_bootstraps_nothing_and_truncation_bootstraps_the_final_value() {
        let mut b = RolloutBuffer::new(2, 2, 1, 1);
        // Env 0: terminal at t = 0. Env 1: truncated at t = 0 with final value 10.
        for s in b.segments_mut() {
            s.rewards[0] = 1.0;
            s.values[0] = 0.25;
            s.values[1] = 100.0; // first value of the next episode: must not leak back
            s.rewards[1] = 0.0;
            s.last_value = 100.0;
        }
        b.segments_mut()[0].terminated[0] = true;
        b.segments_mut()[1].truncated[0] = true;
        b.segments_mut()[1].terminal_values[0] = 10.0;
        b.compute_gae(0.5, 1.0);
        let (e0, e1) = (&b.segments()[0], &b.segments()[1]);
        assert_eq!(e0.advantages[0], 1.0 - 0.25);
        assert_eq!(e0.returns[0], 1.0);
        assert_eq!(e1.advantages[0], 1.0 + 0.5 * 10.0 - 0.25);
        assert_eq!(e1.returns[0], 6.0);
        // The second transitions bootstrap from the last values.
        assert_eq!(e0.advantages[1], 0.0 + 0.5 * 100.0 - 100.0);
        // Environment-major numbering.
        assert_eq!(b.transition(3), (e1, 1));
    }

    #[test]
    fn explained_variance_of_perfect_and_useless_values() {
        let mut b = RolloutBuffer::new(2, 2, 1, 1);
        for (k, s) in b.segments_mut().iter_mut().enumerate() {
            let x = [1.0 + 2.0 * k as f64, 2.0 + 2.0 * k as f64];
            s.returns.copy_from_slice(&x);
            s.values.copy_from_slice(&x);
        }
        assert_eq!(b.explained_variance(), 1.0);
        for s in b.segments_mut() {
            s.values.fill(2.5);
        }
        assert_eq!(b.explained_variance(), 0.0);
    }
}
