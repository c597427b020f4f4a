//! The PPO configuration: hyperparameters with the names of the PPO paper and Stable-Baselines3,
//! network sizes and the optimiser, loaded from `models/ppo.toml`.
//!
//! The shipped file departs from Stable-Baselines3's defaults (as the paper's authors trained) in
//! three settings, chosen by tuning runs on MuJoCo planks (the comments of `models/ppo.toml` and
//! `reports/paper/README.md` give the figures): `n_steps` 512 (SB3: 2048), initial log-std -0.7
//! (SB3: 0) and `network.initial_action` 1 (SB3: absent, network output 0), which starts the
//! hierarchical policy at the open-loop trot. Everything else is SB3's: `batch_size` 64,
//! `n_epochs` 10, `learning_rate` 3e-4, `gamma` 0.99, `gae_lambda` 0.95, `clip_range` 0.2,
//! `ent_coef` 0, `vf_coef` 0.5, `max_grad_norm` 0.5, two hidden layers of 64 with tanh for the
//! policy and the value networks, orthogonal initialisation, Adam with `eps` 1e-5.
//! [`PpoConfig::sb3`] is SB3's defaults exactly (`models/ppo-sb3.toml`).
//!
//! ```
//! let c = rat_policies::config::PpoConfig::shipped();
//! assert_eq!((c.n_steps, c.batch_size, c.n_epochs), (512, 64, 10));
//! assert_eq!(c.network.policy_hidden, vec![64, 64]);
//! assert_eq!(rat_policies::config::PpoConfig::sb3().n_steps, 2048);
//! ```

use crate::error::ConfigError;
use rat_core::randomization::DomainRandomization;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// PPO hyperparameters (Schulman et al. 2017; names as in Stable-Baselines3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    /// Transitions collected per environment before each update (the buffer holds
    /// `n_steps * num_envs`).
    pub n_steps: usize,
    /// Minibatch size of the gradient steps.
    pub batch_size: usize,
    /// Passes over the buffer per update.
    pub n_epochs: usize,
    /// Adam step size (constant).
    pub learning_rate: f64,
    /// Discount factor, in `[0, 1]`.
    pub gamma: f64,
    /// GAE's `lambda`, in `[0, 1]`.
    pub gae_lambda: f64,
    /// PPO's `epsilon`: the probability ratio is clipped to `[1 - clip_range, 1 + clip_range]`.
    pub clip_range: f64,
    /// Weight of the entropy bonus in the loss.
    pub ent_coef: f64,
    /// Weight of the value loss in the loss.
    pub vf_coef: f64,
    /// The gradient is rescaled when its L2 norm exceeds this.
    pub max_grad_norm: f64,
    /// Normalise the advantages of each minibatch to zero mean and unit standard deviation.
    pub normalize_advantage: bool,
    /// Network architecture and initialisation.
    pub network: NetworkConfig,
    /// Adam's constants.
    pub adam: AdamConfig,
    /// Running observation normalisation.
    pub obs_norm: ObsNormConfig,
    /// Running reward scaling (off when the table is absent).
    #[serde(default)]
    pub reward_norm: RewardNormConfig,
    /// Domain randomisation: every episode of every environment samples a perturbed robot,
    /// terrain friction and IMU from these ranges (seeded by the episode seed) and rebuilds its
    /// backend. The default (and an absent `[randomization]` table) perturbs nothing.
    #[serde(default, skip_serializing_if = "DomainRandomization::is_identity")]
    pub randomization: DomainRandomization,
}

/// Architecture of the Gaussian MLP policy (eq. 14) and its value network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    /// Hidden widths of the mean network (`[64, 64]`).
    pub policy_hidden: Vec<usize>,
    /// Hidden widths of the separate value network (`[64, 64]`).
    pub value_hidden: Vec<usize>,
    /// Hidden activation (`tanh`).
    pub activation: Activation,
    /// Initial value of every component of the state-independent log standard deviation (in the
    /// normalised action space `[-1, 1]`, so 0 means a standard deviation of half the range).
    pub log_std_init: f64,
    /// Orthogonal initialisation (gains `sqrt 2` hidden, 0.01 policy output, 1 value output) as SB3;
    /// `false` uses PyTorch's default uniform `+-1/sqrt(fan_in)`.
    pub ortho_init: bool,
    /// The env action the untrained policy's mean gives, in the env's action units, on every
    /// component: the policy output layer's biases are set to its image in the normalised space.
    /// Absent (the default, SB3's and the authors' convention): biases 0, i.e. network output 0,
    /// `a = 0.5` in the hierarchical space (half the predefined curve's polar radius) and motor
    /// signals at the middle of the command range in the joint space. In the hierarchical space
    /// `1.0` starts at the predefined curve itself (the open-loop trot of `a_t = 1`), so exploration
    /// begins around the trot; it must lie in the action space's range (`[0, 1]` hierarchical,
    /// `[-1, 1]` joint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_action: Option<f64>,
}

/// Hidden-layer activation function (the output layer is always linear).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// `tanh(z)`, the SB3 default for PPO's `MlpPolicy`.
    Tanh,
    /// `max(z, 0)`.
    Relu,
}

impl Activation {
    /// `"tanh"` or `"relu"`.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Tanh => "tanh",
            Activation::Relu => "relu",
        }
    }
}

/// Adam's constants (Kingma & Ba 2015).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamConfig {
    /// Decay of the first-moment estimate (0.9).
    pub beta1: f64,
    /// Decay of the second-moment estimate (0.999).
    pub beta2: f64,
    /// Added to the root of the second moment (SB3 uses 1e-5 for PPO).
    pub epsilon: f64,
}

/// Running observation normalisation (as SB3's `VecNormalize` for observations).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsNormConfig {
    /// Normalise observations by running mean and variance.
    pub enabled: bool,
    /// Normalised observations are clipped to `[-clip, clip]`.
    pub clip: f64,
    /// Added to the variance before the square root.
    pub epsilon: f64,
}

/// Running reward scaling, as SB3's `VecNormalize(norm_reward=True)`: every reward PPO learns from
/// is divided by the running standard deviation of the discounted return
/// `R_t = gamma R_(t-1) + r_t` (reset at episode ends) and clipped to `[-clip, clip]`. Rewards are
/// not shifted. Only the buffer's rewards change (so the value network learns scaled returns);
/// the reported episode returns stay in the env's units. Off by default (SB3's PPO without
/// `VecNormalize`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardNormConfig {
    /// Scale the rewards.
    pub enabled: bool,
    /// Scaled rewards are clipped to `[-clip, clip]` (SB3: 10).
    pub clip: f64,
    /// Added to the variance before the square root (SB3: 1e-8).
    pub epsilon: f64,
}

impl Default for RewardNormConfig {
    fn default() -> Self {
        RewardNormConfig {
            enabled: false,
            clip: 10.0,
            epsilon: 1e-8,
        }
    }
}

/// The shipped configuration, `models/ppo.toml`.
const SHIPPED: &str = include_str!("../../models/ppo.toml");

/// Stable-Baselines3's PPO defaults, `models/ppo-sb3.toml`.
const SB3: &str = include_str!("../../models/ppo-sb3.toml");

impl PpoConfig {
    /// The shipped configuration (`models/ppo.toml`): SB3's PPO defaults except `n_steps` 512,
    /// `log_std_init` -0.7 and `network.initial_action` 1 (see the module docs).
    pub fn shipped() -> PpoConfig {
        PpoConfig::from_toml_str(SHIPPED, "models/ppo.toml")
            .expect("the shipped PPO config is validated by the crate's tests")
    }

    /// The configuration for training in `space`: unchanged in the hierarchical space; in the
    /// joint space without `network.initial_action` (the shipped value, 1, is the open-loop trot's
    /// radius ratio and would put every motor signal at the end of its range), so the joint-space
    /// policy starts at network output 0, the middle of the command range.
    pub fn for_action_space(mut self, space: rat_core::spec::ActionSpace) -> PpoConfig {
        if space == rat_core::spec::ActionSpace::Joint {
            self.network.initial_action = None;
        }
        self
    }

    /// Stable-Baselines3's PPO defaults exactly (`models/ppo-sb3.toml`), as the paper's authors
    /// trained.
    pub fn sb3() -> PpoConfig {
        PpoConfig::from_toml_str(SB3, "models/ppo-sb3.toml")
            .expect("the SB3 PPO config is validated by the crate's tests")
    }

    /// Parses and validates TOML text.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] for malformed TOML, unknown or missing keys, wrong types;
    /// [`ConfigError::Invalid`] for out-of-range values.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<PpoConfig, ConfigError> {
        let c: PpoConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Loads a file.
    ///
    /// # Errors
    /// [`ConfigError::Io`] if unreadable, otherwise as [`from_toml_str`](Self::from_toml_str).
    pub fn load(path: impl AsRef<Path>) -> Result<PpoConfig, ConfigError> {
        let path = path.as_ref();
        let limit = rat_core::limits::MAX_SPEC_FILE_BYTES;
        if let Some(bytes) = rat_core::limits::file_size_over(path, limit) {
            return Err(ConfigError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::new(
                    std::io::ErrorKind::FileTooLarge,
                    format!("{bytes} bytes; a PPO config has at most {limit}"),
                ),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        PpoConfig::from_toml_str(&text, &path.display().to_string())
    }

    /// Serialises to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("the PPO config serialises to TOML")
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the first offending field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, v) in [
            ("n_steps", self.n_steps),
            ("batch_size", self.batch_size),
            ("n_epochs", self.n_epochs),
        ] {
            if v == 0 {
                return Err(ConfigError::invalid(name, v, "must be at least 1"));
            }
        }
        positive("learning_rate", self.learning_rate)?;
        unit_interval("gamma", self.gamma)?;
        unit_interval("gae_lambda", self.gae_lambda)?;
        positive("clip_range", self.clip_range)?;
        non_negative("ent_coef", self.ent_coef)?;
        non_negative("vf_coef", self.vf_coef)?;
        positive("max_grad_norm", self.max_grad_norm)?;
        for (name, h) in [
            ("network.policy_hidden", &self.network.policy_hidden),
            ("network.value_hidden", &self.network.value_hidden),
        ] {
            if h.contains(&0) {
                return Err(ConfigError::invalid(
                    name,
                    format!("{h:?}"),
                    "hidden widths must be at least 1",
                ));
            }
            if h.len() > 16 || h.iter().any(|&w| w > 4096) {
                return Err(ConfigError::invalid(
                    name,
                    format!("{h:?}"),
                    "at most 16 hidden layers of at most 4096 units",
                ));
            }
        }
        if let Some(a) = self.network.initial_action
            && !(a.is_finite() && (-1.0..=1.0).contains(&a))
        {
            return Err(ConfigError::invalid(
                "network.initial_action",
                a,
                "must lie in the action range ([0, 1] hierarchical, [-1, 1] joint)",
            ));
        }
        let l = self.network.log_std_init;
        if !(l.is_finite() && (-20.0..=2.0).contains(&l)) {
            return Err(ConfigError::invalid(
                "network.log_std_init",
                l,
                "must lie in [-20, 2]",
            ));
        }
        for (name, b) in [
            ("adam.beta1", self.adam.beta1),
            ("adam.beta2", self.adam.beta2),
        ] {
            if !(b.is_finite() && (0.0..1.0).contains(&b)) {
                return Err(ConfigError::invalid(name, b, "must lie in [0, 1)"));
            }
        }
        positive("adam.epsilon", self.adam.epsilon)?;
        positive("obs_norm.clip", self.obs_norm.clip)?;
        positive("obs_norm.epsilon", self.obs_norm.epsilon)?;
        positive("reward_norm.clip", self.reward_norm.clip)?;
        positive("reward_norm.epsilon", self.reward_norm.epsilon)?;
        crate::limits::check_config(self)?;
        self.randomization.validate().map_err(|e| match e {
            rat_core::error::SpecError::Invalid {
                field,
                value,
                reason,
                ..
            } => ConfigError::Invalid {
                field,
                value,
                reason,
            },
            e => ConfigError::invalid(
                "randomization",
                format!("{:?}", self.randomization),
                e.to_string(),
            ),
        })?;
        Ok(())
    }

    /// The fields of `self` that differ from `other`, as `(name, self value, other value)`, for
    /// error messages.
    pub fn differences(&self, other: &PpoConfig) -> Vec<(String, String, String)> {
        differences(self, other)
    }
}

/// The fields of two serialisable values that differ, as `(dotted name, value in a, value in b)`,
/// compared through their TOML form (empty if either cannot be expressed in TOML).
pub(crate) fn differences<T: Serialize>(a: &T, b: &T) -> Vec<(String, String, String)> {
    let a = toml::Table::try_from(a).unwrap_or_default();
    let b = toml::Table::try_from(b).unwrap_or_default();
    let mut out = vec![];
    diff_tables("", &a, &b, &mut out);
    out
}

fn diff_tables(
    prefix: &str,
    a: &toml::Table,
    b: &toml::Table,
    out: &mut Vec<(String, String, String)>,
) {
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    for k in keys {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (a.get(k), b.get(k)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                diff_tables(&name, x, y, out)
            }
            (x, y) if x != y => out.push((
                name,
                x.map(|v| v.to_string())
                    .unwrap_or_else(|| "(absent)".into()),
                y.map(|v| v.to_string())
                    .unwrap_or_else(|| "(absent)".into()),
            )),
            _ => {}
        }
    }
}

fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            field,
            v,
            "must be positive and finite",
        ))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            field,
            v,
            "must be non-negative and finite",
        ))
    }
}

fn unit_interval(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::invalid(field, v, "must lie in [0, 1]"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sb3_config_is_sb3_defaults() {
        let c = PpoConfig::sb3();
        assert_eq!(c.n_steps, 2048);
        assert_eq!(c.batch_size, 64);
        assert_eq!(c.n_epochs, 10);
        assert_eq!(c.learning_rate, 3e-4);
        assert_eq!(c.gamma, 0.99);
        assert_eq!(c.gae_lambda, 0.95);
        assert_eq!(c.clip_range, 0.2);
        assert_eq!(c.ent_coef, 0.0);
        assert_eq!(c.vf_coef, 0.5);
        assert_eq!(c.max_grad_norm, 0.5);
        assert!(c.normalize_advantage);
        assert_eq!(c.network.value_hidden, vec![64, 64]);
        assert_eq!(c.network.activation, Activation::Tanh);
        assert_eq!(c.network.log_std_init, 0.0);
        assert_eq!(c.network.initial_action, None);
        assert!(!c.reward_norm.enabled);
        assert_eq!(c.adam.epsilon, 1e-5);
        assert_eq!(PpoConfig::from_toml_str(&c.to_toml(), "rt").unwrap(), c);
    }

    #[test]
    fn shipped_config_departs_from_sb3_in_three_fields() {
        let c = PpoConfig::shipped();
        let d = PpoConfig::sb3().differences(&c);
        let names: Vec<&str> = d.iter().map(|x| x.0.as_str()).collect();
        assert_eq!(
            names,
            ["n_steps", "network.initial_action", "network.log_std_init"]
        );
        assert_eq!(c.n_steps, 512);
        assert_eq!(c.network.log_std_init, -0.7);
        assert_eq!(c.network.initial_action, Some(1.0));
        assert_eq!(PpoConfig::from_toml_str(&c.to_toml(), "rt").unwrap(), c);
    }

    #[test]
    fn malformed_files_are_typed_errors() {
        let good = PpoConfig::sb3().to_toml();
        let unknown = format!("{good}\nlearning_rat = 1.0\n");
        assert!(matches!(
            PpoConfig::from_toml_str(&unknown, "x"),
            Err(ConfigError::Parse { .. })
        ));
        let missing = good.replace("n_epochs = 10\n", "");
        assert!(
            matches!(PpoConfig::from_toml_str(&missing, "x"), Err(ConfigError::Parse { message, .. }) if message.contains("n_epochs"))
        );
        let wrong_type = good.replace("n_epochs = 10", "n_epochs = \"ten\"");
        assert!(matches!(
            PpoConfig::from_toml_str(&wrong_type, "x"),
            Err(ConfigError::Parse { .. })
        ));
        let bad = good.replace("gamma = 0.99", "gamma = 1.5");
        assert!(
            matches!(PpoConfig::from_toml_str(&bad, "x"), Err(ConfigError::Invalid { field, .. }) if field == "gamma")
        );
        let bad = good.replace("[network]\n", "[network]\ninitial_action = 1.5\n");
        assert!(
            matches!(PpoConfig::from_toml_str(&bad, "x"), Err(ConfigError::Invalid { field, .. }) if field == "network.initial_action")
        );
        let ok = good.replace("[network]\n", "[network]\ninitial_action = 1.0\n");
        let c = PpoConfig::from_toml_str(&ok, "x").unwrap();
        assert_eq!(c.network.initial_action, Some(1.0));
        assert_eq!(PpoConfig::from_toml_str(&c.to_toml(), "rt").unwrap(), c);
        let bad = good.replace("batch_size = 64", "batch_size = 0");
        assert!(
            matches!(PpoConfig::from_toml_str(&bad, "x"), Err(ConfigError::Invalid { field, .. }) if field == "batch_size")
        );
        assert!(matches!(
            PpoConfig::from_toml_str("not toml [", "x"),
            Err(ConfigError::Parse { .. })
        ));
        assert!(matches!(
            PpoConfig::load("/nonexistent/ppo.toml"),
            Err(ConfigError::Io { .. })
        ));
    }

    #[test]
    fn differences_name_the_fields() {
        let a = PpoConfig::shipped();
        let mut b = a.clone();
        b.n_epochs = 3;
        b.network.policy_hidden = vec![32];
        let d = a.differences(&b);
        let names: Vec<&str> = d.iter().map(|x| x.0.as_str()).collect();
        assert_eq!(names, ["n_epochs", "network.policy_hidden"]);
        assert!(a.differences(&a).is_empty());
    }
}
