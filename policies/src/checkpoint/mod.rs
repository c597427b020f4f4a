//! Checkpoints and policy files: atomic, checksummed JSON.
//!
//! # File format
//!
//! Both kinds of file are one JSON object laid out as
//!
//! ```text
//! {"format":"rat-ppo-checkpoint","version":1,"crc32":"89abcdef","body_bytes":123456,"body":
//! <body: the JSON of the content, exactly body_bytes bytes>
//! }
//! ```
//!
//! The first line is a header: the format tag (`rat-ppo-checkpoint` or `rat-ppo-policy`), the format
//! version, the CRC-32 (IEEE) of the body's bytes and their number. A reader checks, in this order,
//! that the header parses, the tag and version, the length (a shorter body is
//! [`CheckpointError::Truncated`]) and the checksum ([`CheckpointError::ChecksumMismatch`]: any flipped
//! byte of the body is caught, whether or not the JSON still parses), then decodes the body and
//! checks that it is consistent with itself. Every failure is a typed [`CheckpointError`], never a
//! panic. The whole file stays valid JSON for `jq` and friends.
//!
//! Floating-point numbers are written in their shortest round-trip form and read back exactly
//! (`serde_json`'s `float_roundtrip`), so a loaded checkpoint continues bit for bit.
//!
//! # Atomic writes
//!
//! [`atomic_write`] writes a temporary file in the target's directory, flushes it to disk (`fsync`),
//! renames it over the target and syncs the directory: at every instant the target is either the
//! complete old file or the complete new one, so a run killed while saving keeps its previous
//! checkpoint.
//!
//! # What a checkpoint holds
//!
//! The run's identity (backend, scene, env spec, PPO config, seed, number of environments), the
//! policy with its normaliser, Adam's moments and step count, the shuffling generator, every
//! environment's [`EnvState`] (its episode in progress, as actions to replay, and its noise
//! generator), the counters, the last 100 finished episodes, the progress history and the wall-clock
//! time. Everything but the wall-clock time is restored exactly.
//!
//! # Files
//!
//! `format.rs` (header, checksum, encoding), `run.rs`
//! ([`Checkpoint`]), `policy_file.rs` ([`PolicyFile`]).

mod format;
mod policy_file;
mod run;

pub use crate::adam::Adam;
pub use crate::reward_norm::RewardScaler;
pub use crate::state::{EnvState, EpisodeRecord};
pub use format::{CHECKPOINT_FORMAT, FORMAT_VERSION, POLICY_FORMAT};
pub use policy_file::{PolicyFile, TrainingInfo};
pub use run::Checkpoint;

use crate::error::CheckpointError;
use crate::gaussian::PolicyState;
use rat_core::io::atomic_write;

fn check_finite(what: &'static str, values: &[f64]) -> Result<(), CheckpointError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(CheckpointError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// The field and reason of an invalid env spec inside a file, as `(prefix.field, "value: reason")`.
fn spec_field(prefix: &str, e: rat_core::error::SpecError) -> (String, String) {
    match e {
        rat_core::error::SpecError::Invalid {
            field,
            value,
            reason,
            ..
        } => (
            format!("{prefix}.{field}"),
            format!("value {value}: {reason}"),
        ),
        e => (prefix.to_string(), e.to_string()),
    }
}

/// The field and reason of an invalid PPO configuration inside a file.
fn config_field(prefix: &str, e: crate::error::ConfigError) -> (String, String) {
    match e {
        crate::error::ConfigError::Invalid {
            field,
            value,
            reason,
        } => (
            format!("{prefix}.{field}"),
            format!("value {value}: {reason}"),
        ),
        e => (prefix.to_string(), e.to_string()),
    }
}

fn check_policy(p: &PolicyState) -> Result<(), CheckpointError> {
    check_finite("policy parameters", &p.params)?;
    check_finite("normaliser mean", &p.normalizer.mean)?;
    check_finite("normaliser variance", &p.normalizer.var)?;
    check_finite("normaliser count", &[p.normalizer.count])
}
