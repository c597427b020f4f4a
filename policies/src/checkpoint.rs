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

use crate::adam::Adam;
use crate::config::PpoConfig;
use crate::error::CheckpointError;
use crate::gaussian::{GaussianMlp, PolicyState};
use crate::reward_norm::RewardScaler;
use crate::rng::RngState;
use crate::state::{Counters, EnvState, EpisodeRecord, ProgressRow};
use rat_core::spec::{EnvSpec, Scene};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Format tag of checkpoints.
pub const CHECKPOINT_FORMAT: &str = "rat-ppo-checkpoint";
/// Format tag of policy files.
pub const POLICY_FORMAT: &str = "rat-ppo-policy";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// CRC-32 (IEEE 802.3, reflected polynomial `0xEDB88320`) of `bytes`.
///
/// ```
/// assert_eq!(rat_policies::checkpoint::crc32(b"123456789"), 0xCBF4_3926);
/// ```
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c = CRC_TABLE[((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8);
    }
    c ^ 0xFFFF_FFFF
}

/// Writes `bytes` to `path` atomically: temporary file in the same directory, `fsync`, rename,
/// directory `fsync`. The previous content of `path` survives any interruption.
///
/// # Errors
/// [`CheckpointError::Io`] naming the file that failed; the temporary file is removed.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| CheckpointError::Io { path: p, source }
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".into());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
        drop(f);
        std::fs::rename(&tmp, path).map_err(io(path))?;
        // Persist the rename itself. Some filesystems cannot sync a directory; the data is safe then
        // as far as that filesystem allows.
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn encode<T: Serialize>(format: &str, body: &T, pretty: bool) -> Vec<u8> {
    let body = if pretty {
        serde_json::to_vec_pretty(body)
    } else {
        serde_json::to_vec(body)
    }
    .expect("checkpoint types serialise to JSON (finite floats are checked before)");
    let header = format!(
        "{{\"format\":\"{format}\",\"version\":{FORMAT_VERSION},\"crc32\":\"{:08x}\",\"body_bytes\":{},\"body\":\n",
        crc32(&body),
        body.len()
    );
    let mut out = Vec::with_capacity(header.len() + body.len() + 3);
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&body);
    out.extend_from_slice(b"\n}\n");
    out
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    version: u32,
    crc32: String,
    body_bytes: u64,
    #[allow(dead_code)]
    body: Option<()>,
}

fn decode<T: DeserializeOwned>(
    path: &Path,
    bytes: &[u8],
    format: &'static str,
) -> Result<T, CheckpointError> {
    let malformed = |reason: String| CheckpointError::Malformed {
        path: path.to_path_buf(),
        expected: format,
        reason,
    };
    let Some(nl) = bytes.iter().position(|&b| b == b'\n') else {
        if bytes.is_empty() || bytes.starts_with(b"{\"format\"") {
            return Err(CheckpointError::Truncated {
                path: path.to_path_buf(),
                expected: 0,
                found: 0,
            });
        }
        return Err(malformed("no header line".into()));
    };
    let header_text = std::str::from_utf8(&bytes[..nl])
        .map_err(|_| malformed("the header is not UTF-8".into()))?;
    if !header_text.ends_with("\"body\":") {
        return Err(malformed(
            "the header line does not end with `\"body\":`".into(),
        ));
    }
    let header: Header = serde_json::from_str(&format!("{header_text}null}}"))
        .map_err(|e| malformed(format!("header: {e}")))?;
    if header.format != format {
        return Err(CheckpointError::WrongFormat {
            path: path.to_path_buf(),
            expected: format,
            found: header.format,
        });
    }
    if header.version != FORMAT_VERSION {
        return Err(CheckpointError::UnsupportedVersion {
            path: path.to_path_buf(),
            found: header.version,
            supported: FORMAT_VERSION,
        });
    }
    let rest = &bytes[nl + 1..];
    let body = rest.strip_suffix(b"\n}\n").unwrap_or(rest);
    let found = body.len() as u64;
    if found < header.body_bytes {
        return Err(CheckpointError::Truncated {
            path: path.to_path_buf(),
            expected: header.body_bytes,
            found,
        });
    }
    if found > header.body_bytes || body.len() == rest.len() {
        return Err(malformed(format!(
            "{} bytes after the header, expected the {}-byte body and a closing `}}`",
            rest.len(),
            header.body_bytes
        )));
    }
    let computed = crc32(body);
    if u32::from_str_radix(&header.crc32, 16).ok() != Some(computed) {
        return Err(CheckpointError::ChecksumMismatch {
            path: path.to_path_buf(),
            stored: header.crc32,
            computed,
        });
    }
    serde_json::from_slice(body).map_err(|e| CheckpointError::Inconsistent {
        path: path.to_path_buf(),
        field: "body".into(),
        reason: e.to_string(),
    })
}

fn read(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })
}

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

fn check_policy(p: &PolicyState) -> Result<(), CheckpointError> {
    check_finite("policy parameters", &p.params)?;
    check_finite("normaliser mean", &p.normalizer.mean)?;
    check_finite("normaliser variance", &p.normalizer.var)?;
    check_finite("normaliser count", &[p.normalizer.count])
}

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
        atomic_write(path.as_ref(), &encode(CHECKPOINT_FORMAT, self, false))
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
        self.config
            .validate()
            .map_err(|e| bad("config", e.to_string()))?;
        self.env_spec
            .validate()
            .map_err(|e| bad("env_spec", e.to_string()))?;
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
        if self.num_envs == 0 || self.envs.len() != self.num_envs {
            return Err(bad(
                "envs",
                format!(
                    "{} environment states for num_envs = {}",
                    self.envs.len(),
                    self.num_envs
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
        atomic_write(path.as_ref(), &encode(POLICY_FORMAT, self, true))
    }

    /// Loads and validates a policy file.
    ///
    /// # Errors
    /// As [`Checkpoint::load`].
    pub fn load(path: impl AsRef<Path>) -> Result<PolicyFile, CheckpointError> {
        let path = path.as_ref();
        let f: PolicyFile = decode(path, &read(path)?, POLICY_FORMAT)?;
        let bad = |field: &str, reason: String| CheckpointError::Inconsistent {
            path: path.to_path_buf(),
            field: field.to_string(),
            reason,
        };
        f.env_spec
            .validate()
            .map_err(|e| bad("env_spec", e.to_string()))?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use tempfile::tempdir;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Demo {
        x: Vec<f64>,
        name: String,
    }

    fn demo() -> Demo {
        Demo {
            x: vec![
                0.1,
                1.0 / 3.0,
                -2.5e-300,
                123_456_789.123_456_79,
                f64::MIN_POSITIVE,
            ],
            name: "demo".into(),
        }
    }

    #[test]
    fn crc32_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn round_trip_is_bit_exact_and_valid_json() {
        let dir = tempdir().unwrap();
        let p = dir.path().join("d.json");
        atomic_write(&p, &encode("demo", &demo(), false)).unwrap();
        let back: Demo = decode(&p, &std::fs::read(&p).unwrap(), "demo").unwrap();
        assert_eq!(back, demo());
        for (a, b) in back.x.iter().zip(&demo().x) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
        assert_eq!(v["format"], "demo");
        assert_eq!(v["body"]["name"], "demo");
        // No temporary file is left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn truncation_and_every_flipped_body_byte_are_typed_errors() {
        let dir = tempdir().unwrap();
        let p = dir.path().join("d.json");
        let bytes = encode("demo", &demo(), true);
        for cut in [0, 5, bytes.len() / 3, bytes.len() - 10, bytes.len() - 1] {
            let r = decode::<Demo>(&p, &bytes[..cut], "demo");
            assert!(
                matches!(
                    r,
                    Err(CheckpointError::Truncated { .. }) | Err(CheckpointError::Malformed { .. })
                ),
                "cut {cut}: {r:?}"
            );
        }
        assert!(matches!(
            decode::<Demo>(&p, &bytes[..bytes.len() - 20], "demo"),
            Err(CheckpointError::Truncated { .. })
        ));
        let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
        for i in nl + 1..bytes.len() - 3 {
            let mut b = bytes.clone();
            b[i] ^= 0x04;
            let r = decode::<Demo>(&p, &b, "demo");
            assert!(
                matches!(r, Err(CheckpointError::ChecksumMismatch { .. })),
                "byte {i}: {r:?}"
            );
        }
        // Damaged headers.
        for i in 0..nl {
            let mut b = bytes.clone();
            b[i] ^= 0x01;
            assert!(decode::<Demo>(&p, &b, "demo").is_err(), "header byte {i}");
        }
    }

    #[test]
    fn wrong_format_version_and_garbage() {
        let p = Path::new("x.json");
        let bytes = encode("other", &demo(), false);
        assert!(
            matches!(decode::<Demo>(p, &bytes, "demo"), Err(CheckpointError::WrongFormat { found, .. }) if found == "other")
        );
        let v2 = String::from_utf8(encode("demo", &demo(), false))
            .unwrap()
            .replacen("\"version\":1", "\"version\":2", 1);
        assert!(matches!(
            decode::<Demo>(p, v2.as_bytes(), "demo"),
            Err(CheckpointError::UnsupportedVersion { found: 2, .. })
        ));
        assert!(matches!(
            decode::<Demo>(p, b"hello\nworld", "demo"),
            Err(CheckpointError::Malformed { .. })
        ));
        assert!(matches!(
            decode::<Demo>(p, &[0xff, 0xfe, b'\n'], "demo"),
            Err(CheckpointError::Malformed { .. })
        ));
        // Right checksum, wrong content type.
        let wrong = encode("demo", &vec![1, 2, 3], false);
        assert!(matches!(
            decode::<Demo>(p, &wrong, "demo"),
            Err(CheckpointError::Inconsistent { .. })
        ));
    }

    #[test]
    fn atomic_write_keeps_the_old_file_when_it_cannot_finish() {
        let dir = tempdir().unwrap();
        let p = dir.path().join("c.json");
        atomic_write(&p, b"old").unwrap();
        // A stale temporary file from a killed writer does not disturb the target.
        std::fs::write(
            dir.path()
                .join(format!(".c.json.tmp-{}", std::process::id() + 1)),
            b"partial",
        )
        .unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        // Renaming over a directory fails: the old file is intact, no temporary file is left.
        let blocked = dir.path().join("sub");
        std::fs::create_dir(&blocked).unwrap();
        std::fs::write(blocked.join("keep"), b"x").unwrap();
        assert!(matches!(
            atomic_write(&blocked, b"new"),
            Err(CheckpointError::Io { .. })
        ));
        assert!(
            !dir.path()
                .join(format!(".sub.tmp-{}", std::process::id()))
                .exists()
        );
        atomic_write(&p, b"new").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
    }
}
