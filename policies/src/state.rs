//! The records of a training run: what the trainer counts and reports, what each environment
//! carries from one collection to the next, and the finished episodes. The trainer and the workers
//! produce them; a [`Checkpoint`](crate::checkpoint::Checkpoint) saves them.

use crate::rng::RngState;
use serde::{Deserialize, Serialize};

/// Progress counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Counters {
    /// RL steps (transitions) collected, over all environments.
    pub rl_steps: u64,
    /// Physics steps simulated, settling after resets included.
    pub physics_steps: u64,
    /// PPO updates done.
    pub updates: u64,
    /// Episodes finished.
    pub episodes: u64,
}

/// One row of `progress.csv`: the state after an update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProgressRow {
    /// Update number (0-based).
    pub update: u64,
    /// RL steps so far.
    pub rl_steps: u64,
    /// Physics steps so far.
    pub physics_steps: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Wall-clock time of training so far (s).
    pub wall_seconds: f64,
    /// Mean return of the last (up to) 100 finished episodes; `None` before the first.
    pub mean_return: Option<f64>,
    /// Standard deviation of those returns.
    pub std_return: Option<f64>,
    /// Mean forward distance of those episodes (m).
    pub mean_distance_m: Option<f64>,
    /// Mean length of those episodes (RL steps).
    pub mean_episode_length: Option<f64>,
    /// Fraction of those episodes that crossed the finish line.
    pub pass_rate: Option<f64>,
    /// Mean standard deviation of the policy (normalised action space), after the update.
    pub policy_std: f64,
    /// Mean clipped-surrogate loss of the update.
    pub policy_loss: f64,
    /// Mean value loss.
    pub value_loss: f64,
    /// Mean entropy loss (minus the entropy, nats).
    pub entropy_loss: f64,
    /// Approximate KL divergence (last epoch).
    pub approx_kl: f64,
    /// Fraction of clipped ratios.
    pub clip_fraction: f64,
    /// Explained variance of the returns by the values (`None` for constant returns).
    pub explained_variance: Option<f64>,
    /// Mean gradient norm before clipping.
    pub grad_norm: f64,
    /// Wall-clock time of this update's collection (s).
    pub collect_seconds: f64,
    /// Wall-clock time of this update's optimisation (s).
    pub update_seconds: f64,
}

impl ProgressRow {
    /// The CSV header of [`to_csv`](Self::to_csv).
    pub const CSV_HEADER: &'static str = "update,rl_steps,physics_steps,episodes,wall_seconds,mean_return,std_return,mean_distance_m,mean_episode_length,pass_rate,policy_std,policy_loss,value_loss,entropy_loss,approx_kl,clip_fraction,explained_variance,grad_norm,collect_seconds,update_seconds";

    /// The row as CSV (empty fields for `None`).
    pub fn to_csv(&self) -> String {
        let o = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
        format!(
            "{},{},{},{},{:.3},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.4},{:.4}",
            self.update,
            self.rl_steps,
            self.physics_steps,
            self.episodes,
            self.wall_seconds,
            o(self.mean_return),
            o(self.std_return),
            o(self.mean_distance_m),
            o(self.mean_episode_length),
            o(self.pass_rate),
            self.policy_std,
            self.policy_loss,
            self.value_loss,
            self.entropy_loss,
            self.approx_kl,
            self.clip_fraction,
            o(self.explained_variance),
            self.grad_norm,
            self.collect_seconds,
            self.update_seconds
        )
    }
}

/// The resumable state of one environment between collections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvState {
    /// Episode number (0-based) of the episode in progress.
    pub episode: u64,
    /// Env actions since that episode's reset, `action_dim` values per step.
    pub actions: Vec<f64>,
    /// The current (raw) observation.
    pub observation: Vec<f64>,
    /// Sum of the episode's rewards so far.
    pub episode_return: f64,
    /// RL steps of the episode so far.
    pub episode_length: u64,
    /// The environment's action-noise generator.
    pub rng: RngState,
}

/// A finished episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeRecord {
    /// Environment index.
    pub env: usize,
    /// Episode number in that environment.
    pub episode: u64,
    /// Sum of rewards.
    pub episode_return: f64,
    /// RL steps.
    pub length: u64,
    /// Forward distance from the gait start (m).
    pub distance_m: f64,
    /// The finish line was crossed.
    pub passed: bool,
    /// Ended in a terminal state (fall, divergence) rather than at the time limit.
    pub terminated: bool,
}
