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
//! The env is made of parts, in the manner of dm_control's Physics/Task split and Gymnasium's
//! wrappers; this module keeps the loop (`reset`, `step`) that drives them:
//! - the backend: the physics ([`PhysicsBackend`]);
//! - `action.rs`: an action adapter per action space (hierarchical: 4 ratios for one time
//!   cluster through the [`ActionMapper`]; joint: 8 motor signals for one physics step), owning
//!   the physics steps per RL step, the action's bounds and validation, the joint targets and the
//!   observation's action part;
//! - `task.rs`: the locomotion task, with the named reward terms ([`RewardTerms`], eq. 13),
//!   termination ([`Termination`]: fall height, divergence) and the finish line;
//! - `observation.rs`: the observation's IMU stages (latency, noise, the cluster filter of
//!   eq. 10-11), each a small stage type, composed in one pipeline;
//! - `observer.rs`: [`StepObserver`]s the loop calls on every physics step ([`Trace`] is the one
//!   behind [`Env::set_tracing`]);
//! - `start.rs`: the seeded start state ([`Env::initial_state`]);
//! - `result.rs`: what `reset` and `step` return.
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

mod action;
mod observation;
mod observer;
mod result;
mod start;
mod task;

pub use observer::{AsAny, PhysicsStep, StepObserver, Trace, TraceSample, foot_in_hip_plane};
pub use result::{MAX_OBSERVATION, Observation, ResetInfo, StepInfo, StepResult};
pub use task::{RewardTerms, Termination};

use crate::backend::{InitialState, PhysicsBackend, SensorFrame};
use crate::cluster::{ClusterFilter, IncrementalMean, TimeCluster};
use crate::error::{BackendError, EnvError, SpecError};
use crate::leg::NUM_JOINTS;
use crate::mapping::ActionMapper;
use crate::model::RobotModel;
use crate::scene::CompiledScene;
use crate::spec::{ActionSpace, EnvSpec, ImuNoiseSpec, TerrainSpec};
use action::{ActionAdapter, Adapter};
use nalgebra::Vector3;
use observation::{ImuPipeline, ImuSample};
use start::initial_state;
use task::LocomotionTask;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Episode {
    rl_step: u64,
    gait_step: u64,
    physics_steps: u64,
    start: Vector3<f64>,
    passed: bool,
    done: bool,
    last_frame: SensorFrame,
    /// The last applied action (for [`ObservedAction::Previous`](crate::spec::ObservedAction)).
    prev_action: [f64; 8],
}

/// The environment over a backend `B`, with filter `F` for the timing pool.
pub struct Env<B: PhysicsBackend, F: ClusterFilter + Default = IncrementalMean> {
    backend: B,
    scene: CompiledScene,
    actions: Adapter,
    task: LocomotionTask,
    imu: ImuPipeline<F>,
    episode: Option<Episode>,
    observers: Vec<Box<dyn StepObserver<B>>>,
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
        Env {
            backend,
            actions: Adapter::new(scene),
            task: LocomotionTask::new(scene),
            imu: ImuPipeline::new(scene.env().episode.imu),
            scene: scene.clone(),
            episode: None,
            observers: Vec::new(),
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
        self.actions.space()
    }

    /// Physics steps per `step` call: `n_step` (hierarchical) or 1 (joint).
    pub fn physics_steps_per_step(&self) -> u32 {
        self.actions.physics_steps()
    }

    /// `step` calls until truncation.
    pub fn max_steps(&self) -> u64 {
        self.actions
            .max_steps(self.scene.env().episode.max_rl_steps)
    }

    /// Changes the IMU noise and latency (domain randomisation; meant to be called before a
    /// `reset`: within an episode the following samples see the new values at once).
    ///
    /// # Errors
    /// [`SpecError::Invalid`] for negative deviations or too long a latency.
    pub fn set_imu_noise(&mut self, imu: ImuNoiseSpec) -> Result<(), SpecError> {
        imu.validate()?;
        self.imu.configure(imu);
        Ok(())
    }

    /// The IMU noise in effect.
    pub fn imu_noise(&self) -> ImuNoiseSpec {
        self.imu.spec()
    }

    /// Adds an observer the loop calls at every reset and after every physics step, after the
    /// observers added before it.
    pub fn add_observer(&mut self, observer: impl StepObserver<B> + 'static) {
        self.observers.push(Box::new(observer));
    }

    /// The first observer of type `O`, if any.
    pub fn observer<O: StepObserver<B> + 'static>(&self) -> Option<&O> {
        self.observers
            .iter()
            .find_map(|o| (**o).as_any().downcast_ref::<O>())
    }

    /// Removes the first observer of type `O` and returns it.
    pub fn remove_observer<O: StepObserver<B> + 'static>(&mut self) -> Option<O> {
        let i = self
            .observers
            .iter()
            .position(|o| (**o).as_any().is::<O>())?;
        self.observers
            .remove(i)
            .into_any()
            .downcast::<O>()
            .ok()
            .map(|o| *o)
    }

    /// Records every physics step into a trace (allocates; off by default). Cleared by `reset`.
    /// Turning it on again starts an empty trace.
    pub fn set_tracing(&mut self, on: bool) {
        self.remove_observer::<Trace>();
        if on {
            let trace = Trace::for_model(self.model());
            self.add_observer(trace);
        }
    }

    /// The trace since the last reset, if tracing is on.
    pub fn trace(&self) -> Option<&[TraceSample]> {
        self.observer::<Trace>().map(Trace::samples)
    }

    /// The initial state for `seed`: the standing pose on the terrain with the spec's noise, drawn
    /// in the order `x`, `y`, yaw, joints; the lowest foot point 1 mm above the terrain.
    pub fn initial_state(&self, seed: u64) -> InitialState {
        initial_state(&self.scene, seed)
    }

    #[inline]
    fn notify(
        &mut self,
        frame: &SensorFrame,
        rl_step: u64,
        physics_step: u64,
        targets: &[f64; NUM_JOINTS],
        action: &[f64; 8],
    ) {
        if self.observers.is_empty() {
            return;
        }
        let step = PhysicsStep {
            rl_step,
            physics_step,
            sensors: frame,
            joint_targets: targets,
            action,
        };
        for o in &mut self.observers {
            o.on_physics_step(&step, &mut self.backend);
        }
    }

    #[inline]
    fn push_imu(&mut self, frame: &SensorFrame) {
        self.imu.push(ImuSample {
            velocity: self.task.velocity(frame),
            gyro: frame.imu_gyro_body,
        });
    }

    /// Starts an episode: resets the backend to the seeded initial state, holds the standing pose
    /// for `settle_steps` physics steps, and returns the first observation.
    ///
    /// # Errors
    /// [`EnvError::Backend`] if the backend fails or diverges while settling.
    pub fn reset(&mut self, seed: u64) -> Result<(Observation, ResetInfo), EnvError> {
        let initial = self.initial_state(seed);
        self.episode = None;
        for o in &mut self.observers {
            o.on_reset(seed, &initial);
        }
        let stand = self.scene.stand();
        self.backend.reset(&initial)?;
        self.backend.set_joint_targets(&stand);
        let settle = self.scene.env().episode.settle_steps;
        let window = u64::from(self.actions.physics_steps());
        self.imu.reset(seed);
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
                self.push_imu(&frame);
            }
            self.notify(&frame, 0, u64::from(k) + 1, &stand, &[0.0; 8]);
        }
        let space = self.actions.space();
        let mut obs = Observation::new(space.observation_dim());
        let imu = if settle > 0 {
            self.imu.observed_raw()
        } else {
            ImuSample {
                velocity: self.task.velocity(&frame),
                gyro: frame.imu_gyro_body,
            }
        };
        obs.fill_tail(space.action_dim(), 0, 0.0, imu);
        let start = frame.imu_position_world;
        self.episode = Some(Episode {
            rl_step: 0,
            gait_step: 0,
            physics_steps: u64::from(settle),
            start,
            passed: false,
            done: false,
            last_frame: frame,
            prev_action: [space.action_bounds().1; 8],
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
        self.actions.validate(action)?;
        let n = self.actions.physics_steps();
        let phase = self.scene.cluster().phase_index(ep.rl_step);
        let dt = self.scene.timestep_s();
        let mut a = [0.0; 8];
        a[..action.len()].copy_from_slice(action);
        let mut clipped = self.actions.begin(self.scene.mapper(), action);
        self.imu.begin_step();
        let mut energy = 0.0;
        let mut diverged = None;
        let mut frame = ep.last_frame;
        let mut targets = [0.0; NUM_JOINTS];
        for _ in 0..n {
            clipped += self
                .actions
                .targets(self.scene.mapper(), ep.gait_step, &mut targets)?;
            self.backend.set_joint_targets(&targets);
            match self.backend.step() {
                Ok(()) => {}
                Err(BackendError::Diverged {
                    sim_time_s, reason, ..
                }) => {
                    diverged = Some(Termination::Diverged { sim_time_s, reason });
                    break;
                }
                Err(e) => return Err(e.into()),
            }
            ep.gait_step += 1;
            ep.physics_steps += 1;
            let f = self.backend.sensors()?;
            if let Some(reason) = f.non_finite() {
                diverged = Some(Termination::Diverged {
                    sim_time_s: f.sim_time_s,
                    reason,
                });
                break;
            }
            frame = f;
            self.push_imu(&frame);
            for j in 0..NUM_JOINTS {
                energy += (frame.joint_torques[j] * frame.joint_velocities[j]).abs() * dt;
            }
            ep.passed |= self.task.crossed_finish_line(&frame);
            self.notify(&frame, ep.rl_step + 1, ep.physics_steps, &targets, &a);
        }
        ep.rl_step += 1;
        let imu = self.imu.observed();
        let judged = self.task.judge(&frame, self.imu.true_velocity(), diverged);
        let reward = judged.terms.total();
        let terminated = judged.termination.is_some();
        let truncated = !terminated && ep.rl_step >= self.max_steps();
        ep.done = terminated || truncated;
        ep.last_frame = frame;
        let space = self.actions.space();
        let mut obs = Observation::new(space.observation_dim());
        let n = space.action_dim();
        match self.scene.env().observed_action {
            crate::spec::ObservedAction::Current => {
                self.actions.observe(action, obs.action_part_mut(n))
            }
            crate::spec::ObservedAction::Previous => {
                self.actions
                    .observe(&ep.prev_action[..n], obs.action_part_mut(n));
            }
        }
        ep.prev_action[..n].copy_from_slice(action);
        obs.fill_tail(space.action_dim(), phase, reward, imu);
        let pos = frame.imu_position_world;
        let forward = self.task.forward_distance(pos, ep.start);
        self.episode = Some(ep);
        Ok(StepResult {
            observation: obs,
            reward,
            terminated,
            truncated,
            info: StepInfo {
                reward_terms: judged.terms,
                rl_step: ep.rl_step,
                sim_time_s: frame.sim_time_s,
                physics_steps: ep.physics_steps,
                forward_distance_m: forward,
                body_position_m: pos,
                height_above_terrain_m: judged.height_above_terrain_m,
                passed: ep.passed,
                termination: judged.termination,
                clipped_motor_signals: clipped,
                mechanical_energy_j: energy,
                sensors: frame,
            },
        })
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::MockBackend;
    use crate::error::DivergenceReason;
    use crate::leg::Leg;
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
    fn the_previous_action_option_observes_a_t_minus_1() {
        let mut spec = EnvSpec::shipped();
        spec.observed_action = crate::spec::ObservedAction::Previous;
        let mut env = env_with(mock(Arc::default(), Arc::default()), &spec);
        env.reset(0).unwrap();
        let first = env.step(&[0.2, 0.4, 0.6, 0.8]).unwrap();
        // Before the first step: a = 1 (the authors' reset cluster).
        assert_eq!(&first.observation.as_slice()[..4], &[1.0; 4]);
        let second = env.step(&[0.5; 4]).unwrap();
        assert_eq!(&second.observation.as_slice()[..4], &[0.2, 0.4, 0.6, 0.8]);
        // The paper's default observes the action just applied.
        let mut env = env_with(mock(Arc::default(), Arc::default()), &EnvSpec::shipped());
        env.reset(0).unwrap();
        let out = env.step(&[0.2, 0.4, 0.6, 0.8]).unwrap();
        assert_eq!(&out.observation.as_slice()[..4], &[0.2, 0.4, 0.6, 0.8]);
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
