//! The checkpoint of a training run: its content, saving, loading and validation.

use super::format::{CHECKPOINT_FORMAT, decode, encode, read};
use super::{atomic_write, check_finite, check_policy};
use crate::adam::Adam;
use crate::config::PpoConfig;
use crate::error::CheckpointError;
use crate::gaussian::{GaussianMlp, PolicyState};
use crate::reward_norm::RewardScaler;
use crate::rng::RngState;
use crate::state::{Counters, EnvState, EpisodeRecord, ProgressRow};
use rat_core::spec::{EnvSpec, Scene};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A training run's complete state at an update boundary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// Backend name (`PhysicsBackend::name`).
    pub backend: String,
    /// Run seed.
    pub seed: u64,
    /// Number of parallel environments.
    pub num_envs: usize,
    /// Robot and terrain.
    pub scene: Scene,
    /// The env spec (action space included).
    pub env_spec: EnvSpec,
    /// PPO configuration.
    pub config: PpoConfig,
    /// Policy, value network and normaliser.
    pub policy: PolicyState,
    /// Optimiser state.
    pub adam: Adam,
    /// The minibatch-shuffling generator.
    pub shuffle_rng: RngState,
    /// Every environment's state.
    pub envs: Vec<EnvState>,
    /// Counters.
    pub counters: Counters,
    /// The last (up to) 100 finished episodes, oldest first.
    pub recent_episodes: Vec<EpisodeRecord>,
    /// One row per update so far.
    pub history: Vec<ProgressRow>,
    /// Wall-clock time of training so far, over all sessions (s).
    pub wall_seconds: f64,
    /// Reward scaling state, when `config.reward_norm` is enabled (absent in older checkpoints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward_scaler: Option<RewardScaler>,
}

impl Checkpoint {
    /// The checkpoint with its wall-clock fields (run time, per-update timings) zeroed: the only
    /// fields two runs with the same seed, envs, config and backend may differ in. Compare
    /// `a.without_wall_clock() == b.without_wall_clock()` to check bit-identical training.
    pub fn without_wall_clock(mut self) -> Checkpoint {
        self.wall_seconds = 0.0;
        for r in &mut self.history {
            r.wall_seconds = 0.0;
            r.collect_seconds = 0.0;
            r.update_seconds = 0.0;
        }
        self
    }

    /// Saves atomically to `path`.
    ///
    /// # Errors
    /// [`CheckpointError::NonFinite`] if a value cannot be saved, [`CheckpointError::Io`].
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), CheckpointError> {
        check_policy(&self.policy)?;
        check_finite("Adam first moments", &self.adam.m)?;
        check_finite("Adam second moments", &self.adam.v)?;
        for e in &self.envs {
            check_finite("environment observation", &e.observation)?;
            check_finite("environment actions", &e.actions)?;
            check_finite("episode return", &[e.episode_return])?;
        }
        check_finite("wall seconds", &[self.wall_seconds])?;
        if let Some(r) = &self.reward_scaler {
            check_finite("reward scaler returns", &r.returns)?;
            check_finite("reward scaler statistics", &[r.mean, r.var, r.count])?;
        }
        Ok(atomic_write(
            path.as_ref(),
            &encode(CHECKPOINT_FORMAT, self, false),
        )?)
    }

    /// Loads and validates a checkpoint.
    ///
    /// # Errors
    /// [`CheckpointError`]: `Io`, `Truncated`, `ChecksumMismatch`, `Malformed`, `WrongFormat`,
    /// `UnsupportedVersion`, or `Inconsistent` when the content contradicts itself.
    pub fn load(path: impl AsRef<Path>) -> Result<Checkpoint, CheckpointError> {
        let path = path.as_ref();
        let c: Checkpoint = decode(path, &read(path)?, CHECKPOINT_FORMAT)?;
        c.validate(path)?;
        Ok(c)
    }

    fn validate(&self, path: &Path) -> Result<(), CheckpointError> {
        let bad = |field: &str, reason: String| CheckpointError::Inconsistent {
            path: path.to_path_buf(),
            field: field.to_string(),
            reason,
        };
        if let Err(e) = self.config.validate() {
            let (field, reason) = super::config_field("config", e);
            return Err(bad(&field, reason));
        }
        if let Err(e) = self.env_spec.validate() {
            let (field, reason) = super::spec_field("env_spec", e);
            return Err(bad(&field, reason));
        }
        if self.policy.action_space != self.env_spec.action_space {
            return Err(bad(
                "policy.action_space",
                format!(
                    "{} but the env spec says {}",
                    self.policy.action_space.name(),
                    self.env_spec.action_space.name()
                ),
            ));
        }
        if self.policy.network != self.config.network {
            return Err(bad("policy.network", "differs from config.network".into()));
        }
        let n = self.policy.params.len();
        GaussianMlp::from_state(self.policy.clone())
            .map_err(|e| bad(&format!("policy.{}", e.field), e.reason))?;
        if self.adam.m.len() != n || self.adam.v.len() != n {
            return Err(bad(
                "adam",
                format!(
                    "moments of length {}/{} for {n} parameters",
                    self.adam.m.len(),
                    self.adam.v.len()
                ),
            ));
        }
        if self.adam.config != self.config.adam {
            return Err(bad("adam.config", "differs from config.adam".into()));
        }
        if self.shuffle_rng.restore().is_none() {
            return Err(bad("shuffle_rng", "malformed generator state".into()));
        }
        if self.num_envs == 0
            || self.num_envs > crate::limits::MAX_ENVS
            || self.envs.len() != self.num_envs
        {
            return Err(bad(
                "envs",
                format!(
                    "{} environment states for num_envs = {} (at most {})",
                    self.envs.len(),
                    self.num_envs,
                    crate::limits::MAX_ENVS
                ),
            ));
        }
        let (od, ad) = (
            self.env_spec.action_space.observation_dim(),
            self.env_spec.action_space.action_dim(),
        );
        for (k, e) in self.envs.iter().enumerate() {
            if e.observation.len() != od {
                return Err(bad(
                    &format!("envs[{k}].observation"),
                    format!("{} values, observations have {od}", e.observation.len()),
                ));
            }
            if e.actions.len() % ad != 0 || (e.actions.len() / ad) as u64 != e.episode_length {
                return Err(bad(
                    &format!("envs[{k}].actions"),
                    format!(
                        "{} values for {} steps of {ad} actions",
                        e.actions.len(),
                        e.episode_length
                    ),
                ));
            }
            if e.rng.restore().is_none() {
                return Err(bad(
                    &format!("envs[{k}].rng"),
                    "malformed generator state".into(),
                ));
            }
        }
        match (&self.reward_scaler, self.config.reward_norm.enabled) {
            (None, false) => {}
            (Some(r), true) => {
                if r.returns.len() != self.num_envs {
                    return Err(bad(
                        "reward_scaler.returns",
                        format!(
                            "{} returns for num_envs = {}",
                            r.returns.len(),
                            self.num_envs
                        ),
                    ));
                }
                if r.config != self.config.reward_norm || r.gamma != self.config.gamma {
                    return Err(bad(
                        "reward_scaler",
                        "settings differ from config.reward_norm / config.gamma".into(),
                    ));
                }
                if !(r.var >= 0.0 && r.count > 0.0) {
                    return Err(bad(
                        "reward_scaler",
                        format!(
                            "variance {} and count {} must be >= 0 and > 0",
                            r.var, r.count
                        ),
                    ));
                }
            }
            (None, true) => {
                return Err(bad(
                    "reward_scaler",
                    "missing while config.reward_norm is enabled".into(),
                ));
            }
            (Some(_), false) => {
                return Err(bad(
                    "reward_scaler",
                    "present while config.reward_norm is disabled".into(),
                ));
            }
        }
        if let Some(last) = self.history.last().filter(|l| {
            l.rl_steps != self.counters.rl_steps || l.update + 1 != self.counters.updates
        }) {
            return Err(bad(
                "history",
                format!(
                    "last row at {} RL steps (update {}), counters at {} (updates {})",
                    last.rl_steps, last.update, self.counters.rl_steps, self.counters.updates
                ),
            ));
        }
        Ok(())
    }
}
