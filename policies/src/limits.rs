//! Bounds of the PPO configuration, the network shapes and the observation normaliser, so that no
//! configuration, checkpoint or policy file makes training or evaluation allocate without bound,
//! run for ever or divide by zero (see [`rat_core::limits`] for the specs' bounds).
//!
//! Every bound is a [`Bound`] with its reason, listed in [`PPO_BOUNDS`]; a violation is a
//! [`ConfigError::Invalid`] naming the field, the value and the allowed range (a policy file or
//! checkpoint reports it as an inconsistent field of the file).

use crate::config::{NetworkConfig, ObsNormConfig, PpoConfig};
use crate::error::ConfigError;
use rat_core::limits::Bound;

/// The most hidden layers of a network.
pub const MAX_HIDDEN_LAYERS: usize = 8;
/// The widest hidden layer.
pub const MAX_HIDDEN_WIDTH: usize = 512;
/// The most parallel environments of a run (each has a worker thread or process and
/// `n_steps` transitions of the buffer).
pub const MAX_ENVS: usize = 64;
/// The largest checkpoint or policy file read, in bytes (1 GiB: a checkpoint of the largest
/// network, 2 x 8 x 512 x 512 parameters with Adam's two moments, is about 250 MB of JSON).
pub const MAX_CHECKPOINT_FILE_BYTES: u64 = 1 << 30;

const fn b(
    field: &'static str,
    low: f64,
    high: f64,
    unit: &'static str,
    reason: &'static str,
) -> Bound {
    Bound {
        field,
        low,
        high,
        unit,
        reason,
    }
}

/// Bounds of the PPO configuration (`models/ppo.toml`, and the configuration inside checkpoints
/// and policy files).
pub const PPO_BOUNDS: &[Bound] = &[
    b(
        "n_steps",
        1.0,
        16_384.0,
        "RL steps per env",
        "the rollout buffer holds n_steps * envs transitions; SB3 uses 2048",
    ),
    b(
        "batch_size",
        1.0,
        1_048_576.0,
        "transitions",
        "at most the largest buffer (16384 steps x 64 envs)",
    ),
    b(
        "n_epochs",
        1.0,
        100.0,
        "passes",
        "the update's time grows with it; SB3 uses 10",
    ),
    b(
        "learning_rate",
        1e-12,
        1.0,
        "",
        "larger Adam steps diverge at once",
    ),
    b(
        "clip_range",
        1e-6,
        10.0,
        "",
        "a ratio clip beyond 10 clips nothing",
    ),
    b("ent_coef", 0.0, 1e3, "", "keeps the loss finite"),
    b("vf_coef", 0.0, 1e3, "", "keeps the loss finite"),
    b(
        "max_grad_norm",
        1e-9,
        1e6,
        "",
        "a gradient norm; larger values clip nothing",
    ),
    b(
        "adam.epsilon",
        1e-300,
        1.0,
        "",
        "added to the root of the second moment",
    ),
    b(
        "*.clip",
        1e-6,
        1e6,
        "",
        "normalised values are clipped to [-clip, clip]; it must be positive",
    ),
    b(
        "*.epsilon",
        1e-300,
        1.0,
        "",
        "added to a variance before its root; it must be positive",
    ),
];

fn bound(field: &str) -> &'static Bound {
    PPO_BOUNDS
        .iter()
        .find(|b| b.field == field)
        .unwrap_or(&PPO_BOUNDS[0])
}

fn check(field: &str, generic: &str, v: f64) -> Result<(), ConfigError> {
    match bound(generic).violation(v) {
        None => Ok(()),
        Some(reason) => Err(ConfigError::invalid(field, v, reason)),
    }
}

/// Checks `c` against [`PPO_BOUNDS`] and the network bounds.
///
/// # Errors
/// [`ConfigError::Invalid`] naming the first field out of range.
pub(crate) fn check_config(c: &PpoConfig) -> Result<(), ConfigError> {
    for (k, v) in [
        ("n_steps", c.n_steps),
        ("batch_size", c.batch_size),
        ("n_epochs", c.n_epochs),
    ] {
        check(k, k, v as f64)?;
    }
    for (k, v) in [
        ("learning_rate", c.learning_rate),
        ("clip_range", c.clip_range),
        ("ent_coef", c.ent_coef),
        ("vf_coef", c.vf_coef),
        ("max_grad_norm", c.max_grad_norm),
        ("adam.epsilon", c.adam.epsilon),
    ] {
        check(k, k, v)?;
    }
    check_obs_norm("obs_norm", &c.obs_norm)?;
    check("reward_norm.clip", "*.clip", c.reward_norm.clip)?;
    check("reward_norm.epsilon", "*.epsilon", c.reward_norm.epsilon)?;
    check_network("network", &c.network)
}

/// Checks the normaliser settings `n` (field prefix `prefix`).
///
/// # Errors
/// [`ConfigError::Invalid`] for a clip or epsilon out of range.
pub(crate) fn check_obs_norm(prefix: &str, n: &ObsNormConfig) -> Result<(), ConfigError> {
    check(&format!("{prefix}.clip"), "*.clip", n.clip)?;
    check(&format!("{prefix}.epsilon"), "*.epsilon", n.epsilon)
}

/// Checks the hidden layers of `n` (field prefix `prefix`): at most [`MAX_HIDDEN_LAYERS`] layers
/// of 1 to [`MAX_HIDDEN_WIDTH`] units, so that a network's parameters, its forward pass and a
/// saved file stay bounded (the largest has about 2 million parameters).
///
/// # Errors
/// [`ConfigError::Invalid`] naming the list.
pub(crate) fn check_network(prefix: &str, n: &NetworkConfig) -> Result<(), ConfigError> {
    for (name, h) in [
        ("policy_hidden", &n.policy_hidden),
        ("value_hidden", &n.value_hidden),
    ] {
        if h.len() > MAX_HIDDEN_LAYERS || h.iter().any(|&w| w == 0 || w > MAX_HIDDEN_WIDTH) {
            return Err(ConfigError::invalid(
                format!("{prefix}.{name}"),
                format!("{h:?}"),
                format!(
                    "allowed: at most {MAX_HIDDEN_LAYERS} hidden layers of 1 to {MAX_HIDDEN_WIDTH} units (parameters, time per step and file size grow with them; the method uses [64, 64])"
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bound_used_exists_and_the_shipped_configs_lie_inside() {
        for k in [
            "n_steps",
            "batch_size",
            "n_epochs",
            "learning_rate",
            "clip_range",
            "ent_coef",
            "vf_coef",
            "max_grad_norm",
            "adam.epsilon",
            "*.clip",
            "*.epsilon",
        ] {
            assert!(PPO_BOUNDS.iter().any(|b| b.field == k), "{k}");
        }
        check_config(&PpoConfig::shipped()).unwrap();
        check_config(&PpoConfig::sb3()).unwrap();
    }

    #[test]
    fn the_issue_s_configurations_are_rejected_with_field_value_and_range() {
        let mut c = PpoConfig::shipped();
        c.n_steps = 100_000_000_000;
        let m = check_config(&c).unwrap_err().to_string();
        assert!(
            m.contains("`n_steps`") && m.contains("100000000000") && m.contains("[1, 16384]"),
            "{m}"
        );
        let mut c = PpoConfig::shipped();
        c.n_epochs = 1_000_000;
        assert!(
            check_config(&c)
                .unwrap_err()
                .to_string()
                .contains("n_epochs")
        );
        let mut c = PpoConfig::shipped();
        c.network.policy_hidden = vec![4096; 16];
        let m = check_config(&c).unwrap_err().to_string();
        assert!(
            m.contains("network.policy_hidden") && m.contains("512"),
            "{m}"
        );
        let mut c = PpoConfig::shipped();
        c.obs_norm.clip = -1.0;
        let m = check_config(&c).unwrap_err().to_string();
        assert!(m.contains("obs_norm.clip") && m.contains("-1"), "{m}");
    }
}
