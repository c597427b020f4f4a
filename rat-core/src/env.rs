//! The Gymnasium-style environment: `reset(seed)`, `step(action)`.
//!
//! In the hierarchical action space (the paper's) one `step` is one time cluster: `n_step` physics
//! steps with the action held, the IMU's velocity and gyro mean-filtered over the cluster (eq. 10-11),
//! the state of eq. 12 and the reward of eq. 13. In the joint action space one `step` is one physics
//! step driven by 8 raw motor signals (the paper's baseline).
//!
//! A divergence of the simulation ends the episode (`terminated`, with
//! [`Termination::Diverged`] and its reason in the info) instead of failing the call.
//!
//! ```
//! use rat_core::env::Env;
//! # use rat_core::backend::*; use rat_core::error::BackendError; use rat_core::leg::NUM_JOINTS;
//! # use rat_core::spec::*;
//! # // A trivial stand-in backend: the body glides forward at 0.1 m/s.
//! # struct Glide { t: f64 }
//! # impl PhysicsBackend for Glide {
//! #   type Snapshot = f64;
//! #   fn name(&self) -> &'static str { "glide" }
//! #   fn reset(&mut self, _: &InitialState) -> Result<(), BackendError> { self.t = 0.0; Ok(()) }
//! #   fn set_joint_targets(&mut self, _: &[f64; NUM_JOINTS]) {}
//! #   fn step(&mut self) -> Result<(), BackendError> { self.t += 0.002; Ok(()) }
//! #   fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
//! #     let mut f = SensorFrame::default();
//! #     f.sim_time_s = self.t;
//! #     f.imu_velocity_body.x = 0.1;
//! #     f.imu_position_world = rat_core::nalgebra::Vector3::new(0.1 * self.t, 0.0, 0.064);
//! #     Ok(f)
//! #   }
//! #   fn snapshot(&mut self) -> Result<f64, BackendError> { Ok(self.t) }
//! #   fn restore(&mut self, s: &f64) -> Result<(), BackendError> { self.t = *s; Ok(()) }
//! # }
//! let scene = rat_core::scene::CompiledScene::shipped("flat").unwrap();
//! let mut env = Env::new(Glide { t: 0.0 }, &scene);
//! let (obs, _info) = env.reset(7).unwrap();
//! assert_eq!(obs.len(), 12);
//! let out = env.step(&[1.0; 4]).unwrap();
//! // Reward = K_vel * mean forward velocity = 4 * 0.1; the named terms sum to it.
//! assert!((out.reward - 0.4).abs() < 1e-12);
//! assert_eq!(out.info.reward_terms.total(), out.reward);
//! assert_eq!(out.info.physics_steps, 500 + 47);
//! ```

use crate::backend::{InitialState, PhysicsBackend, SensorFrame};
use crate::cluster::{ClusterFilter, IncrementalMean, TimeCluster};
use crate::error::{BackendError, DivergenceReason, EnvError, SpecError};
use crate::leg::{Leg, NUM_JOINTS};
use crate::mapping::ActionMapper;
use crate::model::RobotModel;
use crate::scene::CompiledScene;
use crate::spec::{
    ActionSpace, EnvSpec, ImuNoiseSpec, MAX_IMU_LATENCY_STEPS, TerrainSpec, VelocityFrame,
};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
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
    fn new(len: usize) -> Self {
        Observation {
            values: [0.0; MAX_OBSERVATION],
            len,
        }
    }

    /// The numbers.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

impl Deref for Observation {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        self.as_slice()
    }
}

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

/// Result of [`Env::step`] (Gymnasium's five-tuple).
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

/// Information from [`Env::reset`].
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

/// One physics step of a trace (see [`Env::set_tracing`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// RL step the sample belongs to (1-based; 0 for settling).
    pub rl_step: u64,
    /// IMU position (m).
    pub body_position_m: Vector3<f64>,
    /// Body orientation.
    pub orientation: UnitQuaternion<f64>,
    /// Joint angles (rad).
    pub joint_positions: [f64; NUM_JOINTS],
    /// Joint targets sent (rad).
    pub joint_targets: [f64; NUM_JOINTS],
    /// Foot contacts, where known.
    pub foot_contacts: Option<[bool; 4]>,
    /// Action in effect.
    pub action: [f64; 8],
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Episode {
    rl_step: u64,
    gait_step: u64,
    physics_steps: u64,
    start: Vector3<f64>,
    passed: bool,
    done: bool,
    last_frame: SensorFrame,
}

/// The environment over a backend `B`, with filter `F` for the timing pool.
pub struct Env<B: PhysicsBackend, F: ClusterFilter + Default = IncrementalMean> {
    backend: B,
    scene: CompiledScene,
    direction: Vector3<f64>,
    vel_filter: F,
    gyro_filter: F,
    true_vel_filter: F,
    imu: ImuNoiseSpec,
    noise_rng: ChaCha8Rng,
    delay: DelayLine,
    episode: Option<Episode>,
    trace: Option<Vec<TraceSample>>,
}

impl<B: PhysicsBackend> Env<B, IncrementalMean> {
    /// An env with the default mean filter over a backend built from `scene`.
    pub fn new(backend: B, scene: &CompiledScene) -> Self {
        Env::with_filter(backend, scene)
    }
}

impl<B: PhysicsBackend, F: ClusterFilter + Default> Env<B, F> {
    /// An env with filter type `F` over a backend built from `scene`.
    pub fn with_filter(backend: B, scene: &CompiledScene) -> Self {
        let spec = scene.env();
        Env {
            backend,
            direction: Vector3::from(spec.reward.direction).normalize(),
            imu: spec.episode.imu,
            scene: scene.clone(),
            vel_filter: F::default(),
            gyro_filter: F::default(),
            true_vel_filter: F::default(),
            noise_rng: ChaCha8Rng::seed_from_u64(0),
            delay: DelayLine::default(),
            episode: None,
            trace: None,
        }
    }

    /// The compiled scene.
    pub fn scene(&self) -> &CompiledScene {
        &self.scene
    }

    /// The backend.
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// The backend, mutably (for snapshots and diagnostics).
    pub fn backend_mut(&mut self) -> &mut B {
        &mut self.backend
    }

    /// Consumes the env, returning the backend.
    pub fn into_backend(self) -> B {
        self.backend
    }

    /// The env spec.
    pub fn spec(&self) -> &EnvSpec {
        self.scene.env()
    }

    /// The terrain.
    pub fn terrain(&self) -> &TerrainSpec {
        self.scene.terrain()
    }

    /// The compiled robot.
    pub fn model(&self) -> &RobotModel {
        self.scene.model()
    }

    /// The action mapper.
    pub fn mapper(&self) -> &ActionMapper {
        self.scene.mapper()
    }

    /// The time cluster layout.
    pub fn cluster(&self) -> TimeCluster {
        self.scene.cluster()
    }

    /// The action space.
    pub fn action_space(&self) -> ActionSpace {
        self.scene.env().action_space
    }

    /// Physics steps per `step` call: `n_step` (hierarchical) or 1 (joint).
    pub fn physics_steps_per_step(&self) -> u32 {
        match self.scene.env().action_space {
            ActionSpace::Hierarchical => self.scene.cluster().n_step(),
            ActionSpace::Joint => 1,
        }
    }

    /// `step` calls until truncation.
    pub fn max_steps(&self) -> u64 {
        let n = u64::from(self.scene.env().episode.max_rl_steps);
        match self.scene.env().action_space {
            ActionSpace::Hierarchical => n,
            ActionSpace::Joint => n * u64::from(self.scene.cluster().n_step()),
        }
    }

    /// Changes the IMU noise and latency from the next `reset` on (domain randomisation).
    ///
    /// # Errors
    /// [`SpecError::Invalid`] for negative deviations or too long a latency.
    pub fn set_imu_noise(&mut self, imu: ImuNoiseSpec) -> Result<(), SpecError> {
        imu.validate()?;
        self.imu = imu;
        Ok(())
    }

    /// The IMU noise in effect.
    pub fn imu_noise(&self) -> ImuNoiseSpec {
        self.imu
    }

    /// Records every physics step into a trace (allocates; off by default). Cleared by `reset`.
    pub fn set_tracing(&mut self, on: bool) {
        self.trace = on.then(Vec::new);
    }

    /// The trace since the last reset, if tracing is on.
    pub fn trace(&self) -> Option<&[TraceSample]> {
        self.trace.as_deref()
    }

    /// The initial state for `seed`: the standing pose on the terrain with the spec's noise.
    pub fn initial_state(&self, seed: u64) -> InitialState {
        let noise = self.scene.env().episode.init_noise;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut u = |h: f64| {
            if h > 0.0 {
                rng.random_range(-h..=h)
            } else {
                0.0
            }
        };
        let dx = u(noise.position_xy_m);
        let dy = u(noise.position_xy_m);
        let yaw = u(noise.yaw_rad);
        let mut joints = self.scene.stand();
        for (j, q) in joints.iter_mut().enumerate() {
            let (lo, hi) = self.scene.model().joints[j].range_rad;
            *q = (*q + u(noise.joint_rad)).clamp(lo, hi);
        }
        // Lowest foot point (capsule radius below the foot tip) on the terrain, plus 1 mm.
        let feet = self.scene.model().feet_in_trunk(&joints);
        let rot = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        let r = self.scene.model().bodies[self.scene.model().feet[0].body].geoms
            [self.scene.model().feet[0].geom]
            .shape;
        let radius = match r {
            crate::model::GeomShape::Capsule { radius, .. } => radius,
            _ => 0.0,
        };
        let z = feet
            .iter()
            .map(|f| {
                let w = rot * f;
                self.scene.terrain().height_at(dx + w.x, dy + w.y) - w.z + radius
            })
            .fold(f64::NEG_INFINITY, f64::max)
            + 0.001;
        InitialState {
            body_position_m: Vector3::new(dx, dy, z) - rot * self.scene.model().imu_position,
            body_orientation: rot,
            joint_angles: joints,
            joint_targets: joints,
        }
    }

    /// Starts an episode: resets the backend to the seeded initial state, holds the standing pose
    /// for `settle_steps` physics steps, and returns the first observation.
    ///
    /// # Errors
    /// [`EnvError::Backend`] if the backend fails or diverges while settling.
    pub fn reset(&mut self, seed: u64) -> Result<(Observation, ResetInfo), EnvError> {
        let initial = self.initial_state(seed);
        self.episode = None;
        if let Some(t) = self.trace.as_mut() {
            t.clear();
        }
        self.backend.reset(&initial)?;
        self.backend.set_joint_targets(&self.scene.stand());
        let settle = self.scene.env().episode.settle_steps;
        let window = u64::from(self.physics_steps_per_step());
        self.vel_filter.reset();
        self.gyro_filter.reset();
        self.true_vel_filter.reset();
        self.noise_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15);
        self.delay.clear();
        let mut frame = self.backend.sensors()?;
        for k in 0..settle {
            self.backend.step()?;
            frame = self.backend.sensors()?;
            if let Some(reason) = frame.non_finite() {
                return Err(EnvError::Backend(BackendError::Diverged {
                    backend: self.backend.name().to_string(),
                    sim_time_s: frame.sim_time_s,
                    reason,
                }));
            }
            if u64::from(settle - k) <= window {
                self.push_filters(&frame);
            }
            self.record(&frame, 0, &self.scene.stand(), [0.0; 8]);
        }
        let mut obs = Observation::new(self.scene.env().action_space.observation_dim());
        let (v, g) = if settle > 0 {
            (self.vel_filter.value(), self.gyro_filter.value())
        } else {
            (self.frame_velocity(&frame), frame.imu_gyro_body)
        };
        self.fill_tail(&mut obs, 0, 0.0, v, g);
        let start = frame.imu_position_world;
        self.episode = Some(Episode {
            rl_step: 0,
            gait_step: 0,
            physics_steps: u64::from(settle),
            start,
            passed: false,
            done: false,
            last_frame: frame,
        });
        Ok((
            obs,
            ResetInfo {
                seed,
                initial_state: initial,
                sim_time_s: frame.sim_time_s,
                physics_steps: u64::from(settle),
                start_position_m: start,
            },
        ))
    }

    fn frame_velocity(&self, f: &SensorFrame) -> Vector3<f64> {
        match self.scene.env().reward.velocity_frame {
            VelocityFrame::World => f.imu_velocity_world(),
            VelocityFrame::Body => f.imu_velocity_body,
        }
    }

    #[inline]
    fn push_filters(&mut self, f: &SensorFrame) {
        let v = self.frame_velocity(f);
        let g = f.imu_gyro_body;
        self.true_vel_filter.push(v);
        let (mut ov, mut og) = if self.imu.latency_steps > 0 {
            self.delay.push(v, g, self.imu.latency_steps)
        } else {
            (v, g)
        };
        if self.imu.velocity_std_mps > 0.0 {
            ov += gaussian3(&mut self.noise_rng) * self.imu.velocity_std_mps;
        }
        if self.imu.gyro_std_radps > 0.0 {
            og += gaussian3(&mut self.noise_rng) * self.imu.gyro_std_radps;
        }
        self.vel_filter.push(ov);
        self.gyro_filter.push(og);
    }

    fn record(
        &mut self,
        f: &SensorFrame,
        rl_step: u64,
        targets: &[f64; NUM_JOINTS],
        action: [f64; 8],
    ) {
        if let Some(t) = self.trace.as_mut() {
            t.push(TraceSample {
                sim_time_s: f.sim_time_s,
                rl_step,
                body_position_m: f.imu_position_world,
                orientation: f.orientation,
                joint_positions: f.joint_positions,
                joint_targets: *targets,
                foot_contacts: f.foot_contacts,
                action,
            });
        }
    }

    /// Writes phase index, reward, velocity and gyro after the action part.
    fn fill_tail(
        &self,
        obs: &mut Observation,
        phase: u32,
        reward: f64,
        v: Vector3<f64>,
        g: Vector3<f64>,
    ) {
        let n = self.scene.env().action_space.action_dim();
        obs.values[n] = f64::from(phase);
        obs.values[n + 1] = reward;
        obs.values[n + 2..n + 5].copy_from_slice(v.as_slice());
        obs.values[n + 5..n + 8].copy_from_slice(g.as_slice());
    }

    fn validate_action(&self, action: &[f64]) -> Result<(), EnvError> {
        let space = self.scene.env().action_space;
        if action.len() != space.action_dim() {
            return Err(EnvError::ActionLength {
                expected: space.action_dim(),
                got: action.len(),
                mode: space.name(),
            });
        }
        let (low, high) = space.action_bounds();
        for (index, &value) in action.iter().enumerate() {
            if !value.is_finite() {
                return Err(EnvError::ActionNotFinite { index, value });
            }
            if !(low..=high).contains(&value) {
                return Err(EnvError::ActionOutOfRange {
                    index,
                    value,
                    low,
                    high,
                });
            }
        }
        Ok(())
    }

    /// Advances one RL step (a time cluster, or one physics step in the joint space).
    ///
    /// # Errors
    /// [`EnvError::NeedsReset`] before `reset` or after the episode ended; `ActionLength`,
    /// `ActionNotFinite`, `ActionOutOfRange` for bad actions (nothing is simulated then);
    /// [`EnvError::Backend`] for engine failures other than a divergence (which ends the episode).
    pub fn step(&mut self, action: &[f64]) -> Result<StepResult, EnvError> {
        let mut ep = match self.episode {
            Some(ep) if !ep.done => ep,
            _ => return Err(EnvError::NeedsReset),
        };
        self.validate_action(action)?;
        let space = self.scene.env().action_space;
        let n = self.physics_steps_per_step();
        let phase = self.scene.cluster().phase_index(ep.rl_step);
        let dt = self.scene.timestep_s();
        let mut a = [0.0; 8];
        a[..action.len()].copy_from_slice(action);
        let (joint_targets, joint_clipped) = match space {
            ActionSpace::Joint => {
                let (lo, hi) = self.scene.mapper().command_range();
                let mut m = [0.0; NUM_JOINTS];
                for (mi, ai) in m.iter_mut().zip(action) {
                    *mi = lo + (ai + 1.0) * 0.5 * (hi - lo);
                }
                self.scene.mapper().motors_to_targets(&m)
            }
            ActionSpace::Hierarchical => ([0.0; NUM_JOINTS], 0),
        };
        let ratios = [a[0], a[1], a[2], a[3]];
        self.vel_filter.reset();
        self.gyro_filter.reset();
        self.true_vel_filter.reset();
        let mut clipped = joint_clipped;
        let mut energy = 0.0;
        let mut termination = None;
        let mut frame = ep.last_frame;
        for _ in 0..n {
            let targets = match space {
                ActionSpace::Hierarchical => {
                    let m = self.scene.mapper().map(ep.gait_step, ratios)?;
                    clipped += m.clipped;
                    m.targets
                }
                ActionSpace::Joint => joint_targets,
            };
            self.backend.set_joint_targets(&targets);
            match self.backend.step() {
                Ok(()) => {}
                Err(BackendError::Diverged {
                    sim_time_s, reason, ..
                }) => {
                    termination = Some(Termination::Diverged { sim_time_s, reason });
                    break;
                }
                Err(e) => return Err(e.into()),
            }
            ep.gait_step += 1;
            ep.physics_steps += 1;
            let f = self.backend.sensors()?;
            if let Some(reason) = f.non_finite() {
                termination = Some(Termination::Diverged {
                    sim_time_s: f.sim_time_s,
                    reason,
                });
                break;
            }
            frame = f;
            self.push_filters(&frame);
            for j in 0..NUM_JOINTS {
                energy += (frame.joint_torques[j] * frame.joint_velocities[j]).abs() * dt;
            }
            ep.passed |= frame.imu_position_world.x >= self.scene.terrain().finish_line_x_m;
            self.record(&frame, ep.rl_step + 1, &targets, a);
        }
        ep.rl_step += 1;
        let v = if self.vel_filter.count() > 0 {
            self.vel_filter.value()
        } else {
            Vector3::zeros()
        };
        let g = if self.gyro_filter.count() > 0 {
            self.gyro_filter.value()
        } else {
            Vector3::zeros()
        };
        let v_true = if self.true_vel_filter.count() > 0 {
            self.true_vel_filter.value()
        } else {
            Vector3::zeros()
        };
        let pos = frame.imu_position_world;
        let height = pos.z - self.scene.terrain().height_at(pos.x, pos.y);
        let mut terms = RewardTerms {
            forward_velocity: self.scene.env().reward.k_vel * v_true.dot(&self.direction),
            termination_penalty: 0.0,
        };
        if termination.is_some() {
            terms.termination_penalty = self.scene.env().episode.divergence_penalty;
        } else if height < self.scene.env().episode.fall_height_m {
            terms.termination_penalty = self.scene.env().episode.fall_penalty;
            termination = Some(Termination::Fell { height_m: height });
        }
        let reward = terms.total();
        let terminated = termination.is_some();
        let truncated = !terminated && ep.rl_step >= self.max_steps();
        ep.done = terminated || truncated;
        ep.last_frame = frame;
        let mut obs = Observation::new(space.observation_dim());
        obs.values[..action.len()].copy_from_slice(action);
        self.fill_tail(&mut obs, phase, reward, v, g);
        let forward = (pos - ep.start).dot(&self.direction);
        self.episode = Some(ep);
        Ok(StepResult {
            observation: obs,
            reward,
            terminated,
            truncated,
            info: StepInfo {
                reward_terms: terms,
                rl_step: ep.rl_step,
                sim_time_s: frame.sim_time_s,
                physics_steps: ep.physics_steps,
                forward_distance_m: forward,
                body_position_m: pos,
                height_above_terrain_m: height,
                passed: ep.passed,
                termination,
                clipped_motor_signals: clipped,
                mechanical_energy_j: energy,
                sensors: frame,
            },
        })
    }
}

/// A fixed-capacity delay line of IMU samples (no allocation).
#[derive(Debug, Clone, Copy)]
struct DelayLine {
    buf: [(Vector3<f64>, Vector3<f64>); MAX_IMU_LATENCY_STEPS as usize + 1],
    len: usize,
    head: usize,
}

impl Default for DelayLine {
    fn default() -> Self {
        DelayLine {
            buf: [(Vector3::zeros(), Vector3::zeros()); MAX_IMU_LATENCY_STEPS as usize + 1],
            len: 0,
            head: 0,
        }
    }
}

impl DelayLine {
    fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
    }

    /// Stores a sample and returns the one `latency` samples older (the oldest while filling up).
    fn push(
        &mut self,
        v: Vector3<f64>,
        g: Vector3<f64>,
        latency: u32,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let cap = self.buf.len();
        self.buf[self.head] = (v, g);
        self.len = (self.len + 1).min(cap);
        let lag = (latency as usize).min(self.len - 1);
        let idx = (self.head + cap - lag) % cap;
        self.head = (self.head + 1) % cap;
        self.buf[idx]
    }
}

/// Three independent standard normal numbers (Box-Muller).
fn gaussian3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let mut n = || {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    };
    Vector3::new(n(), n(), n())
}

/// Leg order helper for reports: the foot point of `leg` in its hip's plane for joint angles `q`.
pub fn foot_in_hip_plane(
    model: &RobotModel,
    q: &[f64; NUM_JOINTS],
    leg: Leg,
) -> crate::kinematics::PlanePoint {
    model.geometry[leg.index()].foot_from_joints(RobotModel::leg_joints(q, leg))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::MockBackend;
    use crate::spec::{CurvesSpec, Scene};
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::{Arc, Mutex};

    /// A mock whose k-th sensor frame has forward velocity `k` m/s, height 0.064 m, and whose
    /// targets are recorded.
    fn mock(steps: Arc<AtomicU64>, targets: Arc<Mutex<Vec<[f64; NUM_JOINTS]>>>) -> MockBackend {
        let mut b = MockBackend::new();
        b.expect_name().return_const("mock");
        b.expect_reset().returning(|_| Ok(()));
        b.expect_set_joint_targets()
            .returning(move |t| targets.lock().unwrap().push(*t));
        let s2 = steps.clone();
        b.expect_step().returning(move || {
            s2.fetch_add(1, Ordering::SeqCst);
            Ok(())
        });
        b.expect_sensors().returning(move || {
            let k = steps.load(Ordering::SeqCst) as f64;
            Ok(SensorFrame {
                sim_time_s: 0.002 * k,
                imu_velocity_body: Vector3::new(k, 0.5, 0.0),
                imu_gyro_body: Vector3::new(0.0, 0.0, -k),
                imu_position_world: Vector3::new(0.0, 0.0, 0.064),
                ..SensorFrame::default()
            })
        });
        b
    }

    fn env_with(b: MockBackend, spec: &EnvSpec) -> Env<MockBackend> {
        let scene = CompiledScene::new(Scene::shipped("flat").unwrap(), spec.clone()).unwrap();
        Env::new(b, &scene)
    }

    #[test]
    fn filter_sees_exactly_n_step_samples_of_the_cluster() {
        let steps = Arc::new(AtomicU64::new(0));
        let mut env = env_with(mock(steps.clone(), Arc::default()), &EnvSpec::shipped());
        let (obs, info) = env.reset(0).unwrap();
        assert_eq!(info.physics_steps, 500);
        // Reset observation: mean of the last 47 settle frames (velocities 454..=500).
        assert!((obs[6] - (454.0 + 500.0) / 2.0).abs() < 1e-9, "{}", obs[6]);
        let out = env.step(&[1.0, 0.5, 0.25, 0.0]).unwrap();
        assert_eq!(steps.load(Ordering::SeqCst), 547);
        // Frames 501..=547 -> mean 524; forward reward 4 * 524.
        assert!((out.observation[6] - 524.0).abs() < 1e-9);
        assert!((out.observation[7] - 0.5).abs() < 1e-12);
        assert!((out.observation[11] + 524.0).abs() < 1e-9, "gyro z");
        assert_eq!(&out.observation[..4], &[1.0, 0.5, 0.25, 0.0]);
        assert_eq!(out.observation[4], 0.0, "phase index of the first cluster");
        assert!((out.reward - 4.0 * 524.0).abs() < 1e-9);
        assert_eq!(out.observation[5], out.reward);
        assert_eq!(out.info.reward_terms.total(), out.reward);
        let out = env.step(&[1.0; 4]).unwrap();
        assert_eq!(out.observation[4], 1.0);
    }

    #[test]
    fn joint_space_targets_are_clipped_into_the_joint_ranges() {
        let targets = Arc::new(Mutex::new(vec![]));
        let mut spec = EnvSpec::shipped();
        spec.action_space = ActionSpace::Joint;
        let mut env = env_with(mock(Arc::default(), targets.clone()), &spec);
        let (obs, _) = env.reset(0).unwrap();
        assert_eq!(obs.len(), 16);
        targets.lock().unwrap().clear();
        let out = env
            .step(&[1.0, 1.0, -1.0, -1.0, 1.0, -1.0, 0.0, 1.0])
            .unwrap();
        assert_eq!(out.observation.len(), 16);
        let sent = targets.lock().unwrap().clone();
        assert_eq!(sent.len(), 1, "one physics step per joint-space step");
        for (j, q) in sent[0].iter().enumerate() {
            let (lo, hi) = env.model().joints[j].range_rad;
            assert!(
                *q >= lo - 1e-12 && *q <= hi + 1e-12,
                "joint {j}: {q} outside [{lo}, {hi}]"
            );
        }
        assert_eq!(env.max_steps(), 200 * 47);
    }

    #[test]
    fn hierarchical_targets_follow_clipped_motor_signals() {
        let targets = Arc::new(Mutex::new(vec![]));
        let mut spec = EnvSpec::shipped();
        spec.curves = CurvesSpec::paper_text();
        let mut env = env_with(mock(Arc::default(), targets.clone()), &spec);
        env.reset(0).unwrap();
        let mut clipped = 0;
        for _ in 0..8 {
            clipped += env.step(&[1.0; 4]).unwrap().info.clipped_motor_signals;
        }
        assert!(clipped > 0);
        let (lo, hi) = env.mapper().command_range();
        for t in targets.lock().unwrap().iter() {
            for leg in Leg::ALL {
                let g = env.mapper().geometry(leg);
                let m = g.joints_to_motors(RobotModel::leg_joints(t, leg));
                assert!(m.q1 >= lo - 1e-9 && m.q1 <= hi + 1e-9, "{leg}: q1 {}", m.q1);
                assert!(m.q2 >= lo - 1e-9 && m.q2 <= hi + 1e-9, "{leg}: q2 {}", m.q2);
            }
        }
    }

    #[test]
    fn divergence_ends_the_episode_with_its_reason() {
        let steps = Arc::new(AtomicU64::new(0));
        let mut b = MockBackend::new();
        b.expect_name().return_const("mock");
        b.expect_reset().returning(|_| Ok(()));
        b.expect_set_joint_targets().return_const(());
        let s2 = steps.clone();
        b.expect_step().returning(move || {
            let k = s2.fetch_add(1, Ordering::SeqCst) + 1;
            if k == 520 {
                Err(BackendError::Diverged {
                    backend: "mock".into(),
                    sim_time_s: 1.04,
                    reason: DivergenceReason::EngineWarning {
                        message: "bad qacc".into(),
                    },
                })
            } else {
                Ok(())
            }
        });
        b.expect_sensors().returning(|| {
            let mut f = SensorFrame::default();
            f.imu_position_world.z = 0.064;
            Ok(f)
        });
        let mut env = env_with(b, &EnvSpec::shipped());
        env.reset(0).unwrap();
        let out = env.step(&[1.0; 4]).unwrap();
        assert!(out.terminated && !out.truncated);
        match &out.info.termination {
            Some(Termination::Diverged { sim_time_s, reason }) => {
                assert_eq!(*sim_time_s, 1.04);
                assert_eq!(
                    reason,
                    &DivergenceReason::EngineWarning {
                        message: "bad qacc".into()
                    }
                );
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(out.info.reward_terms.termination_penalty, -1.0);
        assert_eq!(out.reward, out.info.reward_terms.total());
        assert_eq!(env.step(&[1.0; 4]).unwrap_err(), EnvError::NeedsReset);
    }

    #[test]
    fn non_finite_sensors_are_a_divergence() {
        let steps = Arc::new(AtomicU64::new(0));
        let mut b = MockBackend::new();
        b.expect_name().return_const("mock");
        b.expect_reset().returning(|_| Ok(()));
        b.expect_set_joint_targets().return_const(());
        let s2 = steps.clone();
        b.expect_step().returning(move || {
            s2.fetch_add(1, Ordering::SeqCst);
            Ok(())
        });
        b.expect_sensors().returning(move || {
            let mut f = SensorFrame::default();
            f.imu_position_world.z = 0.064;
            if steps.load(Ordering::SeqCst) > 510 {
                f.joint_velocities[2] = f64::INFINITY;
            }
            Ok(f)
        });
        let mut env = env_with(b, &EnvSpec::shipped());
        env.reset(0).unwrap();
        let out = env.step(&[1.0; 4]).unwrap();
        assert!(out.terminated);
        assert!(matches!(
            out.info.termination,
            Some(Termination::Diverged {
                reason: DivergenceReason::NonFinite { .. },
                ..
            })
        ));
    }

    #[test]
    fn engine_errors_other_than_divergence_are_returned() {
        let mut b = MockBackend::new();
        b.expect_name().return_const("mock");
        b.expect_reset().returning(|_| Ok(()));
        b.expect_set_joint_targets().return_const(());
        b.expect_step().returning(|| {
            Err(BackendError::Engine {
                backend: "mock".into(),
                message: "worker died".into(),
            })
        });
        b.expect_sensors().returning(|| Ok(SensorFrame::default()));
        let mut env = env_with(b, &EnvSpec::shipped());
        assert!(matches!(
            env.reset(0),
            Err(EnvError::Backend(BackendError::Engine { .. }))
        ));
    }

    #[test]
    fn bad_actions_are_typed_errors_and_simulate_nothing() {
        let steps = Arc::new(AtomicU64::new(0));
        let mut env = env_with(mock(steps.clone(), Arc::default()), &EnvSpec::shipped());
        assert_eq!(env.step(&[1.0; 4]).unwrap_err(), EnvError::NeedsReset);
        env.reset(0).unwrap();
        let before = steps.load(Ordering::SeqCst);
        assert!(matches!(
            env.step(&[1.0, f64::NAN, 0.0, 0.0]),
            Err(EnvError::ActionNotFinite { index: 1, value }) if value.is_nan()
        ));
        assert!(matches!(
            env.step(&[1.0, 0.0, 1.2, 0.0]),
            Err(EnvError::ActionOutOfRange { index: 2, .. })
        ));
        assert!(matches!(
            env.step(&[-0.1, 0.0, 0.0, 0.0]),
            Err(EnvError::ActionOutOfRange { index: 0, .. })
        ));
        assert!(matches!(
            env.step(&[1.0; 3]),
            Err(EnvError::ActionLength {
                expected: 4,
                got: 3,
                ..
            })
        ));
        assert_eq!(
            steps.load(Ordering::SeqCst),
            before,
            "no physics for rejected actions"
        );
        // The episode is still alive after a rejected action.
        env.step(&[1.0; 4]).unwrap();
    }

    #[test]
    fn low_body_is_a_fall_with_penalty() {
        let steps = Arc::new(AtomicU64::new(0));
        let mut b = MockBackend::new();
        b.expect_name().return_const("mock");
        b.expect_reset().returning(|_| Ok(()));
        b.expect_set_joint_targets().return_const(());
        let s2 = steps.clone();
        b.expect_step().returning(move || {
            s2.fetch_add(1, Ordering::SeqCst);
            Ok(())
        });
        b.expect_sensors().returning(move || {
            let mut f = SensorFrame::default();
            f.imu_velocity_body.x = 0.1;
            f.imu_position_world.z = if steps.load(Ordering::SeqCst) > 600 {
                0.03
            } else {
                0.064
            };
            Ok(f)
        });
        let mut env = env_with(b, &EnvSpec::shipped());
        env.reset(0).unwrap();
        let first = env.step(&[1.0; 4]).unwrap();
        assert!(!first.terminated);
        let second = env.step(&[1.0; 4]).unwrap();
        assert!(!second.terminated, "547..594 < 600");
        let third = env.step(&[1.0; 4]).unwrap();
        assert!(third.terminated);
        assert!(
            matches!(third.info.termination, Some(Termination::Fell { height_m }) if (height_m - 0.03).abs() < 1e-12)
        );
        assert!((third.info.reward_terms.forward_velocity - 0.4).abs() < 1e-12);
        assert_eq!(third.info.reward_terms.termination_penalty, -1.0);
        assert!((third.reward - (-0.6)).abs() < 1e-12);
    }

    #[test]
    fn episode_truncates_at_the_time_limit() {
        let mut env = env_with(mock(Arc::default(), Arc::default()), &EnvSpec::shipped());
        env.reset(0).unwrap();
        for k in 1..=200 {
            let out = env.step(&[1.0; 4]).unwrap();
            assert_eq!(out.truncated, k == 200, "step {k}");
            assert!(!out.terminated);
        }
        assert_eq!(env.step(&[1.0; 4]).unwrap_err(), EnvError::NeedsReset);
    }

    #[test]
    fn imu_latency_delays_and_noise_perturbs_only_the_observation() {
        let steps = Arc::new(AtomicU64::new(0));
        let mut spec = EnvSpec::shipped();
        spec.episode.imu.latency_steps = 10;
        let mut env = env_with(mock(steps.clone(), Arc::default()), &spec);
        env.reset(0).unwrap();
        let out = env.step(&[1.0; 4]).unwrap();
        // Samples 501..=547 delayed by 10 steps: 491..=537, mean 514; the reward keeps 524.
        assert!(
            (out.observation[6] - 514.0).abs() < 1e-9,
            "{}",
            out.observation[6]
        );
        assert!((out.reward - 4.0 * 524.0).abs() < 1e-9);
        let mut spec = EnvSpec::shipped();
        spec.episode.imu.velocity_std_mps = 0.5;
        let mut a = env_with(mock(Arc::default(), Arc::default()), &spec);
        let mut b = env_with(mock(Arc::default(), Arc::default()), &spec);
        a.reset(5).unwrap();
        b.reset(5).unwrap();
        let (oa, ob) = (a.step(&[1.0; 4]).unwrap(), b.step(&[1.0; 4]).unwrap());
        assert_eq!(oa.observation, ob.observation, "noise is seeded");
        assert!(
            (oa.observation[6] - 524.0).abs() > 1e-6,
            "noise changes the observation"
        );
        assert!(
            (oa.observation[6] - 524.0).abs() < 0.5,
            "mean of 47 samples with std 0.5"
        );
        assert!(
            (oa.reward - 4.0 * 524.0).abs() < 1e-9,
            "reward uses the true velocity"
        );
        let bad = ImuNoiseSpec {
            latency_steps: 1000,
            ..ImuNoiseSpec::default()
        };
        assert!(a.set_imu_noise(bad).is_err());
    }

    #[test]
    fn initial_state_is_seeded_and_standing() {
        let mut spec = EnvSpec::shipped();
        spec.episode.init_noise.position_xy_m = 0.01;
        spec.episode.init_noise.joint_rad = 0.02;
        let env = env_with(mock(Arc::default(), Arc::default()), &spec);
        let a = env.initial_state(3);
        assert_eq!(a, env.initial_state(3));
        assert_ne!(a, env.initial_state(4));
        assert!(a.body_position_m.x.abs() <= 0.01);
        let plain =
            env_with(mock(Arc::default(), Arc::default()), &EnvSpec::shipped()).initial_state(3);
        // Feet at the motion centres, capsule radius 2 mm on the ground, 1 mm above: 0.065 m.
        assert!(
            (plain.body_position_m.z - 0.065).abs() < 1e-9,
            "{}",
            plain.body_position_m.z
        );
    }
}
