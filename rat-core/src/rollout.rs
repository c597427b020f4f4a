//! Running a policy for one episode and summarising it.

use crate::backend::PhysicsBackend;
use crate::cluster::ClusterFilter;
use crate::env::{Env, Termination};
use crate::error::{PolicyError, RolloutError};
use crate::policy::Policy;
use nalgebra::Vector3;
use serde::Serialize;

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
    /// `"fell"`, `"diverged: <reason>"` or `None`.
    pub termination: Option<String>,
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
        summary.termination = out.info.termination.as_ref().map(|t| match t {
            Termination::Fell { .. } => "fell".to_string(),
            Termination::Diverged { reason, .. } => format!("diverged: {reason}"),
        });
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
