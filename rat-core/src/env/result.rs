//! What [`Env::reset`](super::Env::reset) and [`Env::step`](super::Env::step) return.

use super::observation::ImuSample;
use super::task::{RewardTerms, Termination};
use crate::backend::{InitialState, SensorFrame};
use nalgebra::Vector3;
use std::ops::Deref;

/// Largest observation (joint action space).
pub const MAX_OBSERVATION: usize = 16;

/// An observation vector (12 numbers in the hierarchical space, 16 in the joint space).
///
/// Hierarchical layout (eq. 12): `a_t` (4), phase index `i_C`, reward `r`, filtered velocity (3,
/// m/s), filtered gyro (3, rad/s). Joint layout: the 8 motor signals applied (normalised to
/// `[-1, 1]`), phase index, reward, velocity (3), gyro (3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    values: [f64; MAX_OBSERVATION],
    len: usize,
}

impl Observation {
    pub(super) fn new(len: usize) -> Self {
        Observation {
            values: [0.0; MAX_OBSERVATION],
            len,
        }
    }

    /// The numbers.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }

    /// The action part, to be written by the action adapter.
    pub(super) fn action_part_mut(&mut self, action_dim: usize) -> &mut [f64] {
        &mut self.values[..action_dim]
    }

    /// Writes phase index, reward, velocity and gyro after the action part of `action_dim` values.
    pub(super) fn fill_tail(&mut self, action_dim: usize, phase: u32, reward: f64, imu: ImuSample) {
        let n = action_dim;
        self.values[n] = f64::from(phase);
        self.values[n + 1] = reward;
        self.values[n + 2..n + 5].copy_from_slice(imu.velocity.as_slice());
        self.values[n + 5..n + 8].copy_from_slice(imu.gyro.as_slice());
    }
}

impl Deref for Observation {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        self.as_slice()
    }
}

/// Everything a step reports besides observation and reward.
#[derive(Debug, Clone, PartialEq)]
pub struct StepInfo {
    /// Named reward terms summing to the reward.
    pub reward_terms: RewardTerms,
    /// RL steps since reset (this one included).
    pub rl_step: u64,
    /// Simulated time since reset, settling included (s).
    pub sim_time_s: f64,
    /// Physics steps since reset, settling included.
    pub physics_steps: u64,
    /// Progress along the walking direction since the gait started (m).
    pub forward_distance_m: f64,
    /// IMU position in the world (m).
    pub body_position_m: Vector3<f64>,
    /// IMU height above the terrain under it (m).
    pub height_above_terrain_m: f64,
    /// True once the IMU has crossed the terrain's finish line.
    pub passed: bool,
    /// Why the episode ended, if it did.
    pub termination: Option<Termination>,
    /// Motor signals clipped to the command range during this step (eq. 1).
    pub clipped_motor_signals: u32,
    /// Positive mechanical work of the servos during this step, `sum |tau qdot| dt` (J).
    pub mechanical_energy_j: f64,
    /// The last sensor frame of the step.
    pub sensors: SensorFrame,
}

/// Result of [`Env::step`](super::Env::step) (Gymnasium's five-tuple).
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult {
    /// Observation after the step.
    pub observation: Observation,
    /// Reward of the step.
    pub reward: f64,
    /// The episode ended in a terminal state (fall, divergence).
    pub terminated: bool,
    /// The episode hit its time limit.
    pub truncated: bool,
    /// Details.
    pub info: StepInfo,
}

/// Information from [`Env::reset`](super::Env::reset).
#[derive(Debug, Clone, PartialEq)]
pub struct ResetInfo {
    /// The seed used.
    pub seed: u64,
    /// The initial state given to the backend.
    pub initial_state: InitialState,
    /// Simulated time after settling (s).
    pub sim_time_s: f64,
    /// Physics steps of settling.
    pub physics_steps: u64,
    /// IMU position after settling: the start of the walk (m).
    pub start_position_m: Vector3<f64>,
}
