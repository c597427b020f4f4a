//! The locomotion task (dm_control's `Task` to the backend's `Physics`): the reward of eq. 13 as
//! named terms, termination by fall height or divergence with its penalty, and the finish line.

use crate::backend::SensorFrame;
use crate::error::DivergenceReason;
use crate::scene::CompiledScene;
use crate::spec::VelocityFrame;
use nalgebra::Vector3;

/// The named terms of a step's reward. [`total`](Self::total) is the reward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardTerms {
    /// `K_vel V_vel . u_dir` (eq. 13).
    pub forward_velocity: f64,
    /// Fall or divergence penalty on the step that ends the episode, else 0.
    pub termination_penalty: f64,
}

impl RewardTerms {
    /// Sum of the terms: the step's reward.
    pub fn total(&self) -> f64 {
        self.forward_velocity + self.termination_penalty
    }

    /// `(name, value)` pairs.
    pub fn named(&self) -> [(&'static str, f64); 2] {
        [
            ("forward_velocity", self.forward_velocity),
            ("termination_penalty", self.termination_penalty),
        ]
    }
}

/// Why an episode was terminated.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// The IMU came closer to the terrain than the fall height.
    Fell {
        /// IMU height above the terrain under it (m).
        height_m: f64,
    },
    /// The simulation diverged.
    Diverged {
        /// Simulated time (s).
        sim_time_s: f64,
        /// What was detected.
        reason: DivergenceReason,
    },
}

/// What the task makes of the end of an RL step (see [`LocomotionTask::judge`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Judgement {
    /// The reward's terms.
    pub(crate) terms: RewardTerms,
    /// Why the episode ends, if it does.
    pub(crate) termination: Option<Termination>,
    /// IMU height above the terrain under it (m).
    pub(crate) height_above_terrain_m: f64,
}

/// Reward, termination and finish line of walking along a direction over a terrain.
#[derive(Debug, Clone)]
pub(crate) struct LocomotionTask {
    scene: CompiledScene,
    direction: Vector3<f64>,
}

impl LocomotionTask {
    /// The task of `scene`'s env spec (reward, episode) and terrain (heights, finish line).
    pub(crate) fn new(scene: &CompiledScene) -> Self {
        LocomotionTask {
            direction: Vector3::from(scene.env().reward.direction).normalize(),
            scene: scene.clone(),
        }
    }

    /// The IMU velocity of a frame in the spec's [`VelocityFrame`] (m/s): the sample the reward's
    /// cluster mean and the observation's filter see.
    #[inline]
    pub(crate) fn velocity(&self, f: &SensorFrame) -> Vector3<f64> {
        match self.scene.env().reward.velocity_frame {
            VelocityFrame::World => f.imu_velocity_world(),
            VelocityFrame::Body => f.imu_velocity_body,
        }
    }

    /// Whether the IMU is at or beyond the terrain's finish line.
    #[inline]
    pub(crate) fn crossed_finish_line(&self, f: &SensorFrame) -> bool {
        f.imu_position_world.x >= self.scene.terrain().finish_line_x_m
    }

    /// Progress from `start` to `position` along the walking direction (m).
    pub(crate) fn forward_distance(&self, position: Vector3<f64>, start: Vector3<f64>) -> f64 {
        (position - start).dot(&self.direction)
    }

    /// Reward terms and termination at the end of an RL step: `frame` is its last sensor frame,
    /// `true_velocity` the cluster mean of the true IMU velocity (m/s), `diverged` the divergence
    /// that cut the step short, if any (it takes the divergence penalty; otherwise a frame below the
    /// fall height is a fall and takes the fall penalty).
    pub(crate) fn judge(
        &self,
        frame: &SensorFrame,
        true_velocity: Vector3<f64>,
        diverged: Option<Termination>,
    ) -> Judgement {
        let episode = &self.scene.env().episode;
        let pos = frame.imu_position_world;
        let height = pos.z - self.scene.terrain().height_at(pos.x, pos.y);
        let mut terms = RewardTerms {
            forward_velocity: self.scene.env().reward.k_vel * true_velocity.dot(&self.direction),
            termination_penalty: 0.0,
        };
        let mut termination = diverged;
        if termination.is_some() {
            terms.termination_penalty = episode.divergence_penalty;
        } else if height < episode.fall_height_m {
            terms.termination_penalty = episode.fall_penalty;
            termination = Some(Termination::Fell { height_m: height });
        }
        Judgement {
            terms,
            termination,
            height_above_terrain_m: height,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_low_body_is_a_fall_and_a_divergence_takes_precedence() {
        let task = LocomotionTask::new(&CompiledScene::shipped("flat").unwrap());
        let mut f = SensorFrame {
            imu_position_world: Vector3::new(0.2, 0.0, 0.03),
            ..SensorFrame::default()
        };
        // 3 cm above the ground is below the fall height of 4 cm: a fall, with its penalty.
        let j = task.judge(&f, Vector3::new(0.1, 0.0, 0.0), None);
        assert_eq!(j.termination, Some(Termination::Fell { height_m: 0.03 }));
        assert!((j.terms.forward_velocity - 0.4).abs() < 1e-12);
        assert_eq!(j.terms.termination_penalty, -1.0);
        assert_eq!(j.terms.total(), j.terms.forward_velocity - 1.0);
        let diverged = Termination::Diverged {
            sim_time_s: 1.0,
            reason: DivergenceReason::NonFinite {
                quantity: "qpos".into(),
            },
        };
        let j = task.judge(&f, Vector3::zeros(), Some(diverged.clone()));
        assert_eq!(j.termination, Some(diverged));
        f.imu_position_world.z = 0.064;
        let j = task.judge(&f, Vector3::zeros(), None);
        assert_eq!((j.termination, j.terms.total()), (None, 0.0));
        assert!(!task.crossed_finish_line(&f));
        f.imu_position_world.x = 1.0;
        assert!(task.crossed_finish_line(&f));
        assert_eq!(
            task.forward_distance(f.imu_position_world, Vector3::new(0.25, 3.0, 0.0)),
            0.75
        );
    }
}
