//! Running a policy for one episode and summarising it.

use crate::backend::PhysicsBackend;
use crate::cluster::ClusterFilter;
use crate::env::{Env, Observation, Termination};
use crate::error::{DivergenceReason, PolicyError, RolloutError};
use crate::policy::Policy;
use nalgebra::Vector3;
use serde::{Serialize, Serializer};
use std::fmt;

/// Why an episode ended in a terminal state, as a [`RolloutSummary`] records it.
///
/// Serialised (and displayed) as `"fell"` or `"diverged: <reason>"`, the strings the JSON outputs
/// of the CLI have always carried.
#[derive(Debug, Clone, PartialEq)]
pub enum EpisodeEnd {
    /// The IMU came closer to the terrain than the fall height.
    Fell,
    /// The simulation diverged.
    Diverged(DivergenceReason),
}

impl EpisodeEnd {
    /// The reason of an env [`Termination`] (its figures, height and time, left out).
    pub fn of(termination: &Termination) -> EpisodeEnd {
        match termination {
            Termination::Fell { .. } => EpisodeEnd::Fell,
            Termination::Diverged { reason, .. } => EpisodeEnd::Diverged(reason.clone()),
        }
    }

    /// Whether the episode ended in a fall.
    pub fn is_fall(&self) -> bool {
        matches!(self, EpisodeEnd::Fell)
    }

    /// Whether the simulation diverged.
    pub fn is_divergence(&self) -> bool {
        matches!(self, EpisodeEnd::Diverged(_))
    }
}

impl fmt::Display for EpisodeEnd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EpisodeEnd::Fell => f.write_str("fell"),
            EpisodeEnd::Diverged(reason) => write!(f, "diverged: {reason}"),
        }
    }
}

impl Serialize for EpisodeEnd {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// The filtered IMU signals of an observation: the mean velocity (m/s) and gyro (rad/s) over the
/// last RL step's timing pool (eq. 10-11), noise and latency included, as the policy sees them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilteredImu {
    /// Filtered IMU velocity (m/s), in the env spec's velocity frame.
    pub velocity_mps: Vector3<f64>,
    /// Filtered gyro in the body frame (rad/s).
    pub gyro_radps: Vector3<f64>,
}

impl FilteredImu {
    /// Velocity then gyro, six numbers.
    pub fn to_array(&self) -> [f64; 6] {
        let (v, g) = (self.velocity_mps, self.gyro_radps);
        [v.x, v.y, v.z, g.x, g.y, g.z]
    }
}

impl Observation {
    /// The filtered IMU signals, the last six numbers of every observation layout (velocity 3,
    /// gyro 3; see [`Observation`]).
    pub fn filtered_imu(&self) -> FilteredImu {
        let o = self.as_slice();
        let n = o.len();
        FilteredImu {
            velocity_mps: Vector3::new(o[n - 6], o[n - 5], o[n - 4]),
            gyro_radps: Vector3::new(o[n - 3], o[n - 2], o[n - 1]),
        }
    }
}

/// What an episode did. Distances and speeds count from the end of settling (the gait start).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RolloutSummary {
    /// Reset seed.
    pub seed: u64,
    /// RL steps taken.
    pub rl_steps: u64,
    /// Physics steps since reset, settling included.
    pub physics_steps: u64,
    /// Simulated seconds of walking (settling excluded).
    pub sim_seconds: f64,
    /// Forward progress along the walking direction (m).
    pub distance_m: f64,
    /// `distance_m / sim_seconds` (m/s).
    pub mean_speed_mps: f64,
    /// Furthest forward position reached (m).
    pub max_distance_m: f64,
    /// The IMU crossed the terrain's finish line.
    pub passed: bool,
    /// Ended in a terminal state.
    pub terminated: bool,
    /// Hit the time limit.
    pub truncated: bool,
    /// Why the episode terminated (`None` if it did not); serialised as `"fell"` or
    /// `"diverged: <reason>"`.
    pub termination: Option<EpisodeEnd>,
    /// Sum of rewards.
    pub episode_return: f64,
    /// Positive mechanical work of the servos (J).
    pub mechanical_energy_j: f64,
    /// Cost of transport `E / (m g d)` (dimensionless; `None` without forward progress).
    pub cost_of_transport: Option<f64>,
    /// Action components clipped into the action space before the env saw them.
    pub clipped_action_components: u64,
    /// Motor signals clipped to the command range (eq. 1).
    pub clipped_motor_signals: u64,
    /// IMU position after every RL step (m), the start first.
    #[serde(skip)]
    pub trajectory: Vec<Vector3<f64>>,
}

/// Runs `policy` on `env` from `reset(seed)` until the episode ends or `max_rl_steps` (if given).
///
/// The policy's action is clipped into the action space (counted in the summary); the env then
/// receives a valid action, as in training.
///
/// # Errors
/// [`RolloutError`] when the env or policy fails, or their action spaces differ.
pub fn rollout<B: PhysicsBackend, F: ClusterFilter + Default, P: Policy + ?Sized>(
    env: &mut Env<B, F>,
    policy: &mut P,
    seed: u64,
    max_rl_steps: Option<u64>,
) -> Result<RolloutSummary, RolloutError> {
    rollout_observed(env, policy, seed, max_rl_steps, |_| {})
}

/// [`rollout`], calling `observe` with every step's result (observation, reward, info) as it
/// happens: for recording IMU signals or anything else per RL step.
///
/// # Errors
/// As [`rollout`].
pub fn rollout_observed<B: PhysicsBackend, F: ClusterFilter + Default, P: Policy + ?Sized>(
    env: &mut Env<B, F>,
    policy: &mut P,
    seed: u64,
    max_rl_steps: Option<u64>,
    mut observe: impl FnMut(&crate::env::StepResult),
) -> Result<RolloutSummary, RolloutError> {
    let space = env.action_space();
    if policy.action_space() != space {
        return Err(RolloutError::ActionSpace {
            policy: policy.name().to_string(),
            policy_space: policy.action_space(),
            env_space: space,
        });
    }
    let (mut obs, info) = env.reset(seed)?;
    policy.reset();
    let start = info.start_position_m;
    let start_time = info.sim_time_s;
    let (low, high) = space.action_bounds();
    let mut action = vec![0.0; space.action_dim()];
    let mut summary = RolloutSummary {
        seed,
        rl_steps: 0,
        physics_steps: info.physics_steps,
        sim_seconds: 0.0,
        distance_m: 0.0,
        mean_speed_mps: 0.0,
        max_distance_m: 0.0,
        passed: false,
        terminated: false,
        truncated: false,
        termination: None,
        episode_return: 0.0,
        mechanical_energy_j: 0.0,
        cost_of_transport: None,
        clipped_action_components: 0,
        clipped_motor_signals: 0,
        trajectory: vec![start],
    };
    let limit = max_rl_steps.unwrap_or(u64::MAX);
    while summary.rl_steps < limit {
        policy.act(&obs, &mut action)?;
        for (index, a) in action.iter_mut().enumerate() {
            if !a.is_finite() {
                return Err(PolicyError::NonFinite {
                    policy: policy.name().to_string(),
                    index,
                }
                .into());
            }
            let c = a.clamp(low, high);
            summary.clipped_action_components += u64::from(c != *a);
            *a = c;
        }
        let out = env.step(&action)?;
        observe(&out);
        summary.rl_steps += 1;
        summary.episode_return += out.reward;
        summary.physics_steps = out.info.physics_steps;
        summary.sim_seconds = out.info.sim_time_s - start_time;
        summary.distance_m = out.info.forward_distance_m;
        summary.max_distance_m = summary.max_distance_m.max(out.info.forward_distance_m);
        summary.passed = out.info.passed;
        summary.mechanical_energy_j += out.info.mechanical_energy_j;
        summary.clipped_motor_signals += u64::from(out.info.clipped_motor_signals);
        summary.trajectory.push(out.info.body_position_m);
        summary.terminated = out.terminated;
        summary.truncated = out.truncated;
        summary.termination = out.info.termination.as_ref().map(EpisodeEnd::of);
        obs = out.observation;
        if out.terminated || out.truncated {
            break;
        }
    }
    if summary.sim_seconds > 0.0 {
        summary.mean_speed_mps = summary.distance_m / summary.sim_seconds;
    }
    let weight = env.model().total_mass_kg() * env.model().gravity_mps2;
    if summary.distance_m > 1e-6 && weight > 0.0 {
        summary.cost_of_transport =
            Some(summary.mechanical_energy_j / (weight * summary.distance_m));
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::testing_glide::Glide;
    use crate::scene::CompiledScene;

    #[test]
    fn episode_ends_serialise_as_the_strings_of_the_json_outputs() {
        let fell = serde_json::to_string(&Some(EpisodeEnd::Fell)).unwrap();
        assert_eq!(fell, "\"fell\"");
        let d = EpisodeEnd::Diverged(DivergenceReason::NonFinite {
            quantity: "qpos".into(),
        });
        assert_eq!(
            serde_json::to_string(&d).unwrap(),
            "\"diverged: non-finite value in qpos\""
        );
        assert_eq!(serde_json::to_string(&None::<EpisodeEnd>).unwrap(), "null");
        assert!(EpisodeEnd::Fell.is_fall() && !EpisodeEnd::Fell.is_divergence());
        assert!(d.is_divergence() && !d.is_fall());
        assert_eq!(
            EpisodeEnd::of(&Termination::Fell { height_m: 0.01 }),
            EpisodeEnd::Fell
        );
    }

    #[test]
    fn the_filtered_imu_is_the_tail_of_the_observation() {
        let scene = CompiledScene::shipped("flat").unwrap();
        let mut env = Env::new(Glide::new(scene.timestep_s(), 0.1), &scene);
        env.reset(0).unwrap();
        let out = env.step(&[1.0; 4]).unwrap();
        let o = out.observation.as_slice();
        let imu = out.observation.filtered_imu();
        assert_eq!(imu.to_array().as_slice(), &o[o.len() - 6..]);
        // The body glides at 0.1 m/s along x: the filtered velocity says so.
        assert!((imu.velocity_mps.x - 0.1).abs() < 1e-12, "{imu:?}");
        assert_eq!(imu.gyro_radps, Vector3::zeros());
    }
}
