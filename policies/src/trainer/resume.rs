//! Whether a checkpoint belongs to the run a [`TrainSetup`] describes, and the generators and
//! policy restored from it.

use super::TrainSetup;
use crate::checkpoint::Checkpoint;
use crate::config::differences;
use crate::error::{CheckpointError, TrainError};
use crate::gaussian::{GaussianMlp, PolicyState};
use crate::rng::RngState;
use rand_chacha::ChaCha8Rng;

/// Checks that `ck` was made by the run `setup` describes (the backend is checked when the
/// workers build theirs).
///
/// # Errors
/// [`CheckpointError::Mismatch`] (as [`TrainError::Checkpoint`]) naming the first field that
/// differs, in this order: seed, number of environments, action space, a config key, the env spec,
/// the terrain, the scene.
pub(super) fn check_matches(ck: &Checkpoint, setup: &TrainSetup) -> Result<(), TrainError> {
    let mismatch = |field: &str, c: String, r: String| {
        TrainError::Checkpoint(CheckpointError::Mismatch {
            field: field.to_string(),
            checkpoint: c,
            requested: r,
        })
    };
    if ck.seed != setup.seed {
        return Err(mismatch(
            "seed",
            ck.seed.to_string(),
            setup.seed.to_string(),
        ));
    }
    if ck.num_envs != setup.num_envs {
        return Err(mismatch(
            "num_envs",
            ck.num_envs.to_string(),
            setup.num_envs.to_string(),
        ));
    }
    if ck.env_spec.action_space != setup.env_spec.action_space {
        return Err(mismatch(
            "action_space",
            ck.env_spec.action_space.name().into(),
            setup.env_spec.action_space.name().into(),
        ));
    }
    if let Some((field, a, b)) = ck.config.differences(&setup.config).into_iter().next() {
        return Err(mismatch(&format!("config.{field}"), a, b));
    }
    let first_difference =
        |prefix: &str, d: Vec<(String, String, String)>, fallback: &str| match d.into_iter().next()
        {
            Some((field, a, b)) => mismatch(&format!("{prefix}.{field}"), a, b),
            None => mismatch(
                prefix,
                format!("the checkpoint's {fallback}"),
                format!("a different {fallback}"),
            ),
        };
    if ck.env_spec != setup.env_spec {
        return Err(first_difference(
            "env_spec",
            differences(&ck.env_spec, &setup.env_spec),
            "env spec",
        ));
    }
    if ck.scene.terrain.name != setup.scene.terrain.name {
        return Err(mismatch(
            "terrain",
            ck.scene.terrain.name.clone(),
            setup.scene.terrain.name.clone(),
        ));
    }
    if ck.scene != setup.scene {
        return Err(first_difference(
            "scene",
            differences(&ck.scene, &setup.scene),
            "scene",
        ));
    }
    Ok(())
}

/// The checkpoint's policy.
///
/// # Errors
/// [`CheckpointError::Inconsistent`] (as [`TrainError::Checkpoint`]) if it does not fit its
/// architecture.
pub(super) fn policy(state: PolicyState) -> Result<GaussianMlp, TrainError> {
    GaussianMlp::from_state(state).map_err(|e| {
        TrainError::Checkpoint(CheckpointError::Inconsistent {
            path: "<checkpoint>".into(),
            field: format!("policy.{}", e.field),
            reason: e.reason,
        })
    })
}

/// The checkpoint's minibatch-shuffling generator.
///
/// # Errors
/// [`CheckpointError::Inconsistent`] (as [`TrainError::Checkpoint`]) for a malformed state.
pub(super) fn shuffle_rng(state: &RngState) -> Result<ChaCha8Rng, TrainError> {
    state.restore().ok_or_else(|| {
        TrainError::Checkpoint(CheckpointError::Inconsistent {
            path: "<checkpoint>".into(),
            field: "shuffle_rng".into(),
            reason: "malformed generator state".into(),
        })
    })
}
