//! The [`Recorder`]: a [`StepObserver`] that samples one engine's rollout at a fixed frame rate.

use rat_core::backend::PhysicsBackend;
use rat_core::engine::EngineId;
use rat_core::env::{PhysicsStep, StepObserver};
use rat_core::error::BackendError;
use rat_core::model::RobotModel;
use rat_core::nalgebra::{Isometry3, Point3, Vector3};
use rat_core::rollout::RolloutSummary;
use std::sync::Arc;

/// Something that happened in a run, marked on the page's plots.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayEvent {
    /// Time since the gait start (s).
    pub t_s: f64,
    /// `passed` (the IMU crossed the finish line), `fell` or `diverged`.
    pub kind: &'static str,
    /// Free text shown with it.
    pub text: String,
}

/// One engine's recorded rollout: F frames of B bodies, times from the gait start (the end of
/// settling).
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecording {
    /// The engine.
    pub engine: EngineId,
    /// Time of each frame since the gait start (s): `k / frame_rate_hz`.
    pub frame_times_s: Vec<f64>,
    /// World pose of every body frame, frame-major (F x B; m, body to world).
    pub body_poses: Vec<Isometry3<f64>>,
    /// Frame k's contacts are `contact_points_m[contact_offsets[k]..contact_offsets[k + 1]]`
    /// (F + 1 offsets); `None` when the engine reports no contact points.
    pub contact_offsets: Option<Vec<u32>>,
    /// World points of the robot-terrain contacts (m).
    pub contact_points_m: Vec<Vector3<f64>>,
    /// World height of each foot's end point per frame, LF, RF, LH, RH (m).
    pub foot_heights_m: Vec<[f64; 4]>,
    /// IMU world position per frame (m).
    pub imu_position_m: Vec<Vector3<f64>>,
    /// IMU progress along +x since the gait start per frame (m).
    pub forward_distance_m: Vec<f64>,
    /// Components of each action row.
    pub action_dim: usize,
    /// The policy's actions, one row of `action_dim` per RL step.
    pub actions: Vec<f64>,
    /// Start of each action row's RL step since the gait start (s).
    pub action_times_s: Vec<f64>,
    /// Finish line crossing, fall, divergence.
    pub events: Vec<ReplayEvent>,
    /// The episode's summary (the same as without the recorder).
    pub summary: RolloutSummary,
    /// Wall-clock time of the recorded rollout, settling included (s).
    pub wall_seconds: f64,
    /// CPU time of the recording thread over the rollout (s): the engine's work where it runs
    /// in this thread (all built-in engines in process), robust to a loaded machine.
    pub cpu_seconds: f64,
}

impl RunRecording {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.frame_times_s.len()
    }
}

/// Samples a rollout every `stride` physics steps from the end of settling: every body's pose
/// ([`PhysicsBackend::body_poses`]), the contact points where the engine reports them, the foot
/// heights, the IMU position, the forward distance, and the action of every RL step. It only reads
/// the backend, so the episode is the same as without it.
pub struct Recorder {
    engine: EngineId,
    model: Arc<RobotModel>,
    stride: u64,
    settle: u64,
    dt: f64,
    finish_line_x_m: f64,
    action_dim: usize,
    run: Partial,
    poses: Vec<Isometry3<f64>>,
    contacts: Vec<Vector3<f64>>,
    error: Option<BackendError>,
}

#[derive(Default)]
struct Partial {
    frame_times_s: Vec<f64>,
    body_poses: Vec<Isometry3<f64>>,
    contact_offsets: Vec<u32>,
    contacts_reported: bool,
    contact_points_m: Vec<Vector3<f64>>,
    foot_heights_m: Vec<[f64; 4]>,
    imu_position_m: Vec<Vector3<f64>>,
    forward_distance_m: Vec<f64>,
    actions: Vec<f64>,
    action_times_s: Vec<f64>,
    last_rl_step: u64,
    start_x_m: Option<f64>,
    passed_at_s: Option<f64>,
}

impl Recorder {
    /// A recorder of `engine`'s run of `model`: a frame every `stride` physics steps of `dt_s`
    /// after `settle_steps` of settling, the finish line at `finish_line_x_m` (m), actions of
    /// `action_dim` components.
    pub fn new(
        engine: EngineId,
        model: Arc<RobotModel>,
        stride: u64,
        settle_steps: u64,
        dt_s: f64,
        finish_line_x_m: f64,
        action_dim: usize,
    ) -> Recorder {
        Recorder {
            engine,
            model,
            stride: stride.max(1),
            settle: settle_steps,
            dt: dt_s,
            finish_line_x_m,
            action_dim,
            run: Partial::default(),
            poses: vec![],
            contacts: vec![],
            error: None,
        }
    }

    /// The recording, with the rollout's `summary`, wall and thread CPU time (s).
    ///
    /// # Errors
    /// The first [`BackendError`] the backend returned while being read (the frames after it
    /// were not recorded).
    pub fn finish(
        self,
        summary: RolloutSummary,
        wall_seconds: f64,
        cpu_seconds: f64,
    ) -> Result<RunRecording, BackendError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let r = self.run;
        let mut events = vec![];
        if let Some(t) = r.passed_at_s {
            events.push(ReplayEvent {
                t_s: t,
                kind: "passed",
                text: "crossed the finish line".into(),
            });
        }
        if let Some(end) = &summary.termination {
            events.push(ReplayEvent {
                t_s: summary.sim_seconds,
                kind: if end.is_fall() { "fell" } else { "diverged" },
                text: end.to_string(),
            });
        }
        Ok(RunRecording {
            engine: self.engine,
            frame_times_s: r.frame_times_s,
            body_poses: r.body_poses,
            contact_offsets: r.contacts_reported.then_some(r.contact_offsets),
            contact_points_m: r.contact_points_m,
            foot_heights_m: r.foot_heights_m,
            imu_position_m: r.imu_position_m,
            forward_distance_m: r.forward_distance_m,
            action_dim: self.action_dim,
            actions: r.actions,
            action_times_s: r.action_times_s,
            events,
            summary,
            wall_seconds,
            cpu_seconds,
        })
    }

    fn frame<B: PhysicsBackend + ?Sized>(
        &mut self,
        step: &PhysicsStep<'_>,
        t: f64,
        backend: &mut B,
    ) -> Result<(), BackendError> {
        backend.body_poses(&self.model, &mut self.poses)?;
        let reported = backend.contact_points(&mut self.contacts)?;
        let r = &mut self.run;
        if r.frame_times_s.is_empty() {
            r.contact_offsets.push(0);
            r.contacts_reported = reported;
        }
        let imu = step.sensors.imu_position_world;
        let start = *r.start_x_m.get_or_insert(imu.x);
        r.frame_times_s.push(t);
        r.body_poses.extend_from_slice(&self.poses);
        if reported {
            r.contact_points_m.extend_from_slice(&self.contacts);
        }
        r.contact_offsets.push(r.contact_points_m.len() as u32);
        let feet = self.model.feet.map(|f| {
            self.poses
                .get(f.body)
                .map_or(f64::NAN, |p| (p * Point3::from(f.tip)).z)
        });
        r.foot_heights_m.push(feet);
        r.imu_position_m.push(imu);
        r.forward_distance_m.push(imu.x - start);
        Ok(())
    }
}

impl<B: PhysicsBackend + ?Sized> StepObserver<B> for Recorder {
    fn on_reset(&mut self, _: u64, _: &rat_core::backend::InitialState) {
        self.run = Partial::default();
        self.error = None;
    }

    fn on_physics_step(&mut self, step: &PhysicsStep<'_>, backend: &mut B) {
        if self.error.is_some() || step.physics_step < self.settle {
            return;
        }
        let gait_step = step.physics_step - self.settle;
        let t = gait_step as f64 * self.dt;
        if step.rl_step > self.run.last_rl_step {
            self.run.last_rl_step = step.rl_step;
            self.run
                .actions
                .extend_from_slice(&step.action[..self.action_dim]);
            self.run.action_times_s.push(t - self.dt);
        }
        if self.run.passed_at_s.is_none()
            && step.rl_step > 0
            && step.sensors.imu_position_world.x >= self.finish_line_x_m
        {
            self.run.passed_at_s = Some(t);
        }
        if gait_step.is_multiple_of(self.stride)
            && let Err(e) = self.frame(step, t, backend)
        {
            self.error = Some(e);
        }
    }
}
