use super::gait::GaitSpec;
use super::{check_non_negative, check_positive, parse_toml, read_file};
use crate::error::SpecError;
use serde::{Deserialize, Serialize};
use std::path::Path;

const WHAT: &str = "env";

/// Everything of the method that is not robot or terrain: gait, foot curves, reward, episode.
///
/// ```
/// let env = rat_core::spec::EnvSpec::shipped();
/// assert_eq!(env.gait.name, "trot");
/// assert_eq!(env.reward.k_vel, 4.0);
/// assert_eq!(env.episode.max_rl_steps, 200);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvSpec {
    /// Which action space the env exposes.
    pub action_space: ActionSpace,
    /// Gait timing and phase offsets.
    pub gait: GaitSpec,
    /// The predefined foot curves (eq. 2-7).
    pub curves: CurvesSpec,
    /// Reward (eq. 13).
    pub reward: RewardSpec,
    /// Episode length, settling, termination.
    pub episode: EpisodeSpec,
    /// Which action the observation carries (default: the paper's).
    #[serde(default, skip_serializing_if = "ObservedAction::is_current")]
    pub observed_action: ObservedAction,
}

/// The action part of the observation: the paper and the authors' code differ
/// (`docs/authors-model.md`, section 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObservedAction {
    /// Eq. 12: the action `a_t` just applied.
    #[default]
    Current,
    /// The authors' code: the action before it, `a_{t-1}`; before the first step the upper bound
    /// of the action space (`a = 1`, the cluster the authors' reset runs).
    Previous,
}

impl ObservedAction {
    fn is_current(&self) -> bool {
        *self == ObservedAction::Current
    }
}

/// The action space of the env.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSpace {
    /// The paper's: 4 radius ratios `a_t` in `[0, 1]`, one RL step = one time cluster of `n_step`
    /// physics steps; observation of eq. 12 (12 numbers).
    Hierarchical,
    /// The paper's baseline: 8 motor signals in `[-1, 1]` (scaled to the command range) every
    /// physics step, no time cluster; observation of 16 numbers (previous signals, phase index,
    /// reward, velocity, gyro of that step).
    Joint,
}

impl ActionSpace {
    /// `"hierarchical"` or `"joint"`.
    pub fn name(self) -> &'static str {
        match self {
            ActionSpace::Hierarchical => "hierarchical",
            ActionSpace::Joint => "joint",
        }
    }

    /// Action dimension (4 or 8).
    pub fn action_dim(self) -> usize {
        match self {
            ActionSpace::Hierarchical => 4,
            ActionSpace::Joint => 8,
        }
    }

    /// Observation dimension (12 or 16).
    pub fn observation_dim(self) -> usize {
        match self {
            ActionSpace::Hierarchical => 12,
            ActionSpace::Joint => 16,
        }
    }

    /// Bounds of every action component.
    pub fn action_bounds(self) -> (f64, f64) {
        match self {
            ActionSpace::Hierarchical => (0.0, 1.0),
            ActionSpace::Joint => (-1.0, 1.0),
        }
    }
}

impl std::fmt::Display for ActionSpace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ActionSpace {
    type Err = SpecError;
    /// `"hierarchical"` or `"joint"`; anything else is [`SpecError::UnknownActionSpace`].
    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s {
            "hierarchical" => Ok(ActionSpace::Hierarchical),
            "joint" => Ok(ActionSpace::Joint),
            _ => Err(SpecError::UnknownActionSpace {
                name: s.to_string(),
            }),
        }
    }
}

/// The predefined closed foot curves of front and hind legs and the radius scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurvesSpec {
    /// Fore legs.
    pub front: CurveSpec,
    /// Hind legs.
    pub hind: CurveSpec,
    /// Multiplier on the action's scaling of the curve (`rho = radius_scale * a_t * B(theta)` in
    /// the polar timing); 1 reproduces the curve at `a_t = 1`. The authors' code uses 1: its
    /// `0.98 a B(theta)` sits in the polar form `getinirho`, which no version of their controller
    /// calls (`docs/authors-model.md`, sections 11 and 13).
    pub radius_scale: f64,
    /// How the gait phase moves the foot along the curve (default: eq. 7's polar timing).
    #[serde(default, skip_serializing_if = "CurveTiming::is_polar")]
    pub timing: CurveTiming,
    /// The point the curve's tilt turns about (default: the centre).
    #[serde(default, skip_serializing_if = "TiltPivot::is_centre")]
    pub tilt_about: TiltPivot,
}

/// How the gait phase `theta` places the foot on the curve (the paper and the authors' code
/// differ, `docs/authors-model.md` section 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurveTiming {
    /// Eq. 4 and 7 of the paper: `theta` is the polar angle about the centre, the target is
    /// `C + a B(theta) (-cos theta, sin theta)`: the stance foot moves at 0.04 m/s mid-stance and
    /// up to 0.59 m/s near the ends. The rigid twin's setting (its figures depend on it).
    #[default]
    Polar,
    /// The authors' code (`RL_forPath.py`): `theta` is the parametric angle of the two
    /// half-ellipses, the target is `C + a (-Rx cos theta, R sin theta)` with `R` the swing height
    /// for `theta in [0, pi)` and the stance depth otherwise: a sinusoidal stance at most 0.25 m/s.
    Parametric,
}

impl CurveTiming {
    fn is_polar(&self) -> bool {
        *self == CurveTiming::Polar
    }
}

impl TiltPivot {
    fn is_centre(&self) -> bool {
        *self == TiltPivot::Centre
    }
}

/// The point a foot curve's tilt turns about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TiltPivot {
    /// The curve's centre (the rigid twin's setting).
    #[default]
    Centre,
    /// The hip (the leg frame's origin), as the authors' code turns the target: the centre moves
    /// too (front (+1.6, -45.0) mm, hind (-4.4, -49.8) mm).
    Hip,
}

/// One predefined closed foot curve around a motion centre, in the leg plane (m, degrees).
///
/// Two half-ellipses about the centre: semi-axis `half_length_m` along the walking direction,
/// `swing_height_m` up (swing, phase `[0, pi)`) and `stance_depth_m` down (stance, `[pi, 2 pi)`).
/// The curve is then tilted by `tilt_deg` about the centre or the hip ([`CurvesSpec::tilt_about`];
/// positive rotates about the body's `+y`, lowering the front end).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurveSpec {
    /// Motion centre `(x, z)` relative to the hip (m).
    pub centre_m: [f64; 2],
    /// Horizontal semi-axis (m): half the step length.
    pub half_length_m: f64,
    /// Upper semi-axis (m): foot clearance in swing.
    pub swing_height_m: f64,
    /// Lower semi-axis (m): how far stance pushes below the centre.
    pub stance_depth_m: f64,
    /// Tilt (degrees, about `+y`).
    pub tilt_deg: f64,
}

impl CurvesSpec {
    /// The authors' curves: semi-axes 0.03 m / 0.01 m up / 0.005 m down, centres `(0, -0.045)` m
    /// front and `(0, -0.050)` m hind, tilts -2 deg front and +5 deg hind.
    pub fn authors() -> CurvesSpec {
        CurvesSpec {
            front: CurveSpec {
                centre_m: [0.0, -0.045],
                half_length_m: 0.03,
                swing_height_m: 0.01,
                stance_depth_m: 0.005,
                tilt_deg: -2.0,
            },
            hind: CurveSpec {
                centre_m: [0.0, -0.050],
                half_length_m: 0.03,
                swing_height_m: 0.01,
                stance_depth_m: 0.005,
                tilt_deg: 5.0,
            },
            radius_scale: 1.0,
            timing: CurveTiming::Polar,
            tilt_about: TiltPivot::Centre,
        }
    }

    /// The figures of the paper's text: 9 cm step length, 1.5 cm clearance (other values as
    /// [`authors`](Self::authors)). Parts of this curve exceed the hind motors' range and are clipped.
    pub fn paper_text() -> CurvesSpec {
        let mut c = Self::authors();
        for k in [&mut c.front, &mut c.hind] {
            k.half_length_m = 0.045;
            k.swing_height_m = 0.015;
        }
        c
    }

    /// The curve of a leg kind.
    pub fn of(&self, kind: crate::leg::LegKind) -> &CurveSpec {
        match kind {
            crate::leg::LegKind::Front => &self.front,
            crate::leg::LegKind::Hind => &self.hind,
        }
    }
}

/// Which frame the filtered velocity of the observation and reward is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VelocityFrame {
    /// World frame, as the authors' `framelinvel` sensor (default).
    World,
    /// The IMU's body frame, what a real IMU-based estimate gives.
    Body,
}

/// Reward of eq. 13: `r = K_vel V_vel . u_dir`, `V_vel` the cluster-mean velocity.
///
/// The printed eq. 13 multiplies `V_gyro`; the text and the authors' code use the velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardSpec {
    /// Weight `K_vel` (s/m): 4 in the authors' code.
    pub k_vel: f64,
    /// Unit walking direction `u_dir` (normalised when compiled).
    pub direction: [f64; 3],
    /// Frame of `V_vel`.
    pub velocity_frame: VelocityFrame,
}

/// Episode structure and termination.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeSpec {
    /// RL steps until `truncated` (200). In the joint action space the episode lasts the same
    /// simulated time: `max_rl_steps * n_step` physics steps.
    pub max_rl_steps: u32,
    /// Physics steps holding the standing pose before the gait starts (500).
    pub settle_steps: u32,
    /// `terminated` when the IMU is less than this high above the terrain under it (m).
    pub fall_height_m: f64,
    /// Reward term added on the step that falls (-1).
    pub fall_penalty: f64,
    /// Reward term added on a step whose simulation diverged.
    pub divergence_penalty: f64,
    /// Seeded initial-state noise.
    pub init_noise: InitNoiseSpec,
    /// IMU noise and latency seen by the observation (the reward uses the true velocity).
    #[serde(default)]
    pub imu: ImuNoiseSpec,
}

/// Largest IMU latency the env supports (physics steps).
pub const MAX_IMU_LATENCY_STEPS: u32 = 64;

/// Gaussian IMU noise and a fixed latency, drawn from the reset seed (all zero by default).
///
/// The observation's filtered velocity and gyro see each physics-step sample `latency_steps` late
/// with white noise added; the reward keeps using the true cluster-mean velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuNoiseSpec {
    /// Standard deviation of the velocity noise per sample and axis (m/s).
    pub velocity_std_mps: f64,
    /// Standard deviation of the gyro noise per sample and axis (rad/s).
    pub gyro_std_radps: f64,
    /// Delay of every sample (physics steps, at most [`MAX_IMU_LATENCY_STEPS`]).
    pub latency_steps: u32,
}

impl ImuNoiseSpec {
    /// Checks the fields.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] for negative or non-finite deviations or a latency above the maximum.
    pub(crate) fn validate(&self) -> Result<(), SpecError> {
        check_non_negative(WHAT, "episode.imu.velocity_std_mps", self.velocity_std_mps)?;
        check_non_negative(WHAT, "episode.imu.gyro_std_radps", self.gyro_std_radps)?;
        if self.latency_steps > MAX_IMU_LATENCY_STEPS {
            return Err(SpecError::invalid(
                WHAT,
                "episode.imu.latency_steps",
                self.latency_steps,
                format!("at most {MAX_IMU_LATENCY_STEPS} physics steps"),
            ));
        }
        Ok(())
    }
}

/// Uniform initial-state noise drawn from the reset seed (all zero by default).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitNoiseSpec {
    /// Half-width of the start position noise in `x` and `y` (m).
    pub position_xy_m: f64,
    /// Half-width of the start yaw noise (rad).
    pub yaw_rad: f64,
    /// Half-width of the noise on each initial joint angle (rad).
    pub joint_rad: f64,
}

impl InitNoiseSpec {
    /// The noise of multi-episode evaluations (transfer report, `rat-bench report --episodes`):
    /// up to 2 mm of position, 0.02 rad of yaw and 0.01 rad per joint. Small enough to leave the
    /// gait unchanged, large enough to show how much an outcome depends on the exact start.
    pub const fn evaluation() -> Self {
        InitNoiseSpec {
            position_xy_m: 0.002,
            yaw_rad: 0.02,
            joint_rad: 0.01,
        }
    }
}

/// The shipped env spec, `models/env.toml`.
const SHIPPED_ENV: &str = include_str!("../../../models/env.toml");

/// The faithful twin's env spec, `models/env-faithful.toml`.
const SHIPPED_ENV_FAITHFUL: &str = include_str!("../../../models/env-faithful.toml");

impl EnvSpec {
    /// The faithful twin's spec (`models/env-faithful.toml`): [`shipped`](Self::shipped) with the
    /// authors' parametric curve timing and the tilt about the hip.
    ///
    /// ```
    /// use rat_core::spec::{CurveTiming, EnvSpec, TiltPivot};
    /// let env = EnvSpec::faithful();
    /// assert_eq!(env.curves.timing, CurveTiming::Parametric);
    /// assert_eq!(env.curves.tilt_about, TiltPivot::Hip);
    /// ```
    pub fn faithful() -> EnvSpec {
        EnvSpec::from_toml_str(SHIPPED_ENV_FAITHFUL, "models/env-faithful.toml")
            .expect("the embedded faithful env spec is validated by the crate's tests")
    }

    /// The shipped spec (`models/env.toml`): the authors' setup.
    pub fn shipped() -> EnvSpec {
        EnvSpec::from_toml_str(SHIPPED_ENV, "models/env.toml")
            .expect("the embedded env spec is validated by the crate's tests")
    }

    /// Parses and validates from TOML text.
    ///
    /// # Errors
    /// [`SpecError::Parse`] or [`SpecError::Invalid`].
    pub fn from_toml_str(text: &str, origin: &str) -> Result<EnvSpec, SpecError> {
        let e: EnvSpec = parse_toml(WHAT, origin, text)?;
        e.validate()?;
        Ok(e)
    }

    /// Loads a file.
    ///
    /// # Errors
    /// [`SpecError::Io`] if unreadable, otherwise as [`from_toml_str`](Self::from_toml_str).
    pub fn load(path: impl AsRef<Path>) -> Result<EnvSpec, SpecError> {
        let path = path.as_ref();
        EnvSpec::from_toml_str(&read_file(path)?, &path.display().to_string())
    }

    /// Serialises to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("env spec serialises to TOML")
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] naming the first offending field.
    pub fn validate(&self) -> Result<(), SpecError> {
        self.gait.validate()?;
        for (name, c) in [("front", &self.curves.front), ("hind", &self.curves.hind)] {
            let f = format!("curves.{name}");
            for (k, v) in [
                ("half_length_m", c.half_length_m),
                ("swing_height_m", c.swing_height_m),
                ("stance_depth_m", c.stance_depth_m),
            ] {
                check_positive(WHAT, &format!("{f}.{k}"), v)?;
            }
            if !(c.centre_m.iter().all(|v| v.is_finite()) && c.tilt_deg.is_finite()) {
                return Err(SpecError::invalid(
                    WHAT,
                    f,
                    format!("{c:?}"),
                    "centre and tilt must be finite",
                ));
            }
        }
        check_positive(WHAT, "curves.radius_scale", self.curves.radius_scale)?;
        if !self.reward.k_vel.is_finite() {
            return Err(SpecError::invalid(
                WHAT,
                "reward.k_vel",
                self.reward.k_vel,
                "must be finite",
            ));
        }
        let n = self
            .reward
            .direction
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt();
        if !(n.is_finite() && n > 1e-9) {
            return Err(SpecError::invalid(
                WHAT,
                "reward.direction",
                format!("{:?}", self.reward.direction),
                "must be a non-zero finite vector",
            ));
        }
        if self.episode.max_rl_steps == 0 {
            return Err(SpecError::invalid(
                WHAT,
                "episode.max_rl_steps",
                0,
                "must be at least 1",
            ));
        }
        check_non_negative(WHAT, "episode.fall_height_m", self.episode.fall_height_m)?;
        for (k, v) in [
            ("episode.fall_penalty", self.episode.fall_penalty),
            (
                "episode.divergence_penalty",
                self.episode.divergence_penalty,
            ),
        ] {
            if !v.is_finite() {
                return Err(SpecError::invalid(WHAT, k, v, "must be finite"));
            }
        }
        let n = &self.episode.init_noise;
        check_non_negative(WHAT, "episode.init_noise.position_xy_m", n.position_xy_m)?;
        check_non_negative(WHAT, "episode.init_noise.yaw_rad", n.yaw_rad)?;
        check_non_negative(WHAT, "episode.init_noise.joint_rad", n.joint_rad)?;
        self.episode.imu.validate()?;
        crate::limits::check_env(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_env_is_the_authors_setup() {
        let e = EnvSpec::shipped();
        assert_eq!(e.curves, CurvesSpec::authors());
        assert_eq!(e.gait, GaitSpec::trot());
        assert_eq!(e.episode.settle_steps, 500);
        assert_eq!(e.episode.fall_height_m, 0.04);
        assert_eq!(e.episode.fall_penalty, -1.0);
        assert_eq!(e.action_space, ActionSpace::Hierarchical);
        let back = EnvSpec::from_toml_str(&e.to_toml(), "rt").unwrap();
        assert_eq!(back, e);
    }

    #[test]
    fn bad_direction_is_rejected() {
        let mut e = EnvSpec::shipped();
        e.reward.direction = [0.0; 3];
        assert!(matches!(e.validate(), Err(SpecError::Invalid { .. })));
        let mut e = EnvSpec::shipped();
        e.gait.phase_offsets[2] = 1.5;
        assert!(e.validate().is_err());
    }

    #[test]
    fn action_spaces_parse_and_print_their_names() {
        for space in [ActionSpace::Hierarchical, ActionSpace::Joint] {
            assert_eq!(space.to_string().parse::<ActionSpace>().unwrap(), space);
        }
        let e = "torque".parse::<ActionSpace>().unwrap_err();
        assert!(matches!(&e, SpecError::UnknownActionSpace { name } if name == "torque"));
        assert_eq!(
            e.to_string(),
            "unknown action space `torque`; use `hierarchical` or `joint`"
        );
    }
}
