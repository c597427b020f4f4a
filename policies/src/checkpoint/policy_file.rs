//! The policy file: a trained policy, the env spec it acts in, and how it was trained.

use super::format::{POLICY_FORMAT, decode, encode, read};
use super::{atomic_write, check_policy};
use crate::config::PpoConfig;
use crate::error::CheckpointError;
use crate::gaussian::{GaussianMlp, PolicyState};
use rat_core::spec::EnvSpec;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Where a policy came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingInfo {
    /// Backend it was trained on.
    pub backend: String,
    /// Terrain name.
    pub terrain: String,
    /// Run seed.
    pub seed: u64,
    /// Parallel environments.
    pub num_envs: usize,
    /// RL steps of training.
    pub rl_steps: u64,
    /// Physics steps of training.
    pub physics_steps: u64,
    /// PPO updates.
    pub updates: u64,
    /// The PPO configuration.
    pub config: PpoConfig,
}

/// A policy file (`policy.json`): the policy and its normaliser, the env spec it acts in, and how
/// it was trained. Loadable on its own for evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyFile {
    /// The env spec the policy was trained in (its action space is the policy's).
    pub env_spec: EnvSpec,
    /// Training provenance.
    pub trained: TrainingInfo,
    /// The policy.
    pub policy: PolicyState,
}

impl PolicyFile {
    /// Saves atomically to `path` (pretty-printed body).
    ///
    /// # Errors
    /// [`CheckpointError::NonFinite`] or [`CheckpointError::Io`].
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), CheckpointError> {
        check_policy(&self.policy)?;
        Ok(atomic_write(
            path.as_ref(),
            &encode(POLICY_FORMAT, self, true),
        )?)
    }

    /// Loads and validates a policy file.
    ///
    /// # Errors
    /// As [`Checkpoint::load`](super::Checkpoint::load).
    pub fn load(path: impl AsRef<Path>) -> Result<PolicyFile, CheckpointError> {
        let path = path.as_ref();
        let f: PolicyFile = decode(path, &read(path)?, POLICY_FORMAT)?;
        let bad = |field: &str, reason: String| CheckpointError::Inconsistent {
            path: path.to_path_buf(),
            field: field.to_string(),
            reason,
        };
        if let Err(e) = f.env_spec.validate() {
            let (field, reason) = super::spec_field("env_spec", e);
            return Err(bad(&field, reason));
        }
        if let Err(e) = f.trained.config.validate() {
            let (field, reason) = super::config_field("trained.config", e);
            return Err(bad(&field, reason));
        }
        if f.policy.action_space != f.env_spec.action_space {
            return Err(bad(
                "policy.action_space",
                "differs from env_spec.action_space".into(),
            ));
        }
        GaussianMlp::from_state(f.policy.clone())
            .map_err(|e| bad(&format!("policy.{}", e.field), e.reason))?;
        Ok(f)
    }

    /// The policy in deterministic (evaluation) mode.
    pub fn to_policy(&self) -> GaussianMlp {
        let mut p =
            GaussianMlp::from_state(self.policy.clone()).expect("validated by PolicyFile::load");
        p.set_deterministic(true);
        p
    }
}
