//! Observers of the physics steps: the env's loop calls every [`StepObserver`] after each physics
//! step (settling included), so a recorder plugs in without touching the loop. [`Trace`] is the
//! observer behind [`Env::set_tracing`](super::Env::set_tracing) and [`Env::trace`](super::Env::trace).
//!
//! ```
//! use rat_core::env::{Env, PhysicsStep, StepObserver};
//! # use rat_core::backend::*; use rat_core::error::BackendError; use rat_core::leg::NUM_JOINTS;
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
//! #     f.imu_position_world.z = 0.064;
//! #     Ok(f)
//! #   }
//! #   fn snapshot(&mut self) -> Result<f64, BackendError> { Ok(self.t) }
//! #   fn restore(&mut self, s: &f64) -> Result<(), BackendError> { self.t = *s; Ok(()) }
//! # }
//! /// Keeps the simulated time of every 10th physics step of the gait.
//! #[derive(Default)]
//! struct Every10th(Vec<f64>);
//! impl<B: PhysicsBackend> StepObserver<B> for Every10th {
//!     fn on_physics_step(&mut self, step: &PhysicsStep<'_>, _: &mut B) {
//!         if step.rl_step > 0 && step.physics_step % 10 == 0 {
//!             self.0.push(step.sensors.sim_time_s);
//!         }
//!     }
//! }
//! let scene = rat_core::scene::CompiledScene::shipped("flat").unwrap();
//! let mut env = Env::new(Glide { t: 0.0 }, &scene);
//! env.add_observer(Every10th::default());
//! env.reset(0).unwrap();
//! env.step(&[1.0; 4]).unwrap();
//! let kept = env.remove_observer::<Every10th>().unwrap();
//! assert_eq!(kept.0.len(), 4); // physics steps 510, 520, 530, 540
//! ```

use crate::backend::{InitialState, PhysicsBackend, SensorFrame};
use crate::kinematics::PlanePoint;
use crate::leg::{Leg, NUM_JOINTS};
use crate::model::RobotModel;
use nalgebra::{UnitQuaternion, Vector3};
use std::any::Any;

/// What the loop tells an observer about one physics step.
#[derive(Debug, Clone, Copy)]
pub struct PhysicsStep<'a> {
    /// RL step the physics step belongs to (1-based; 0 while settling).
    pub rl_step: u64,
    /// Physics steps since reset, this one included (settling included).
    pub physics_step: u64,
    /// The sensors after the step.
    pub sensors: &'a SensorFrame,
    /// Joint targets sent for the step (rad).
    pub joint_targets: &'a [f64; NUM_JOINTS],
    /// Action in effect (zero-padded to 8 values; zero while settling).
    pub action: &'a [f64; 8],
}

/// Type erasure for observers, so that [`Env::observer`](super::Env::observer) and
/// [`Env::remove_observer`](super::Env::remove_observer) can give back the concrete type.
/// Implemented for every `'static` type; there is nothing to implement.
pub trait AsAny {
    /// `self` as [`Any`].
    fn as_any(&self) -> &dyn Any;
    /// The box as a boxed [`Any`].
    fn into_any(self: Box<Self>) -> Box<dyn Any>;
}

impl<T: Any> AsAny for T {
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn into_any(self: Box<Self>) -> Box<dyn Any> {
        self
    }
}

/// Something the env tells about every reset and physics step (a trace, a replay recorder).
///
/// The backend is lent so that an observer can read what the sensor frame lacks (e.g. every
/// body's pose); it must not step, reset or retarget it, or the episode changes.
pub trait StepObserver<B: ?Sized>: AsAny + Send {
    /// Start of an episode with the reset seed and the initial state, before the backend resets.
    fn on_reset(&mut self, seed: u64, initial: &InitialState) {
        let _ = (seed, initial);
    }

    /// After every physics step whose sensors read finite (settling included).
    fn on_physics_step(&mut self, step: &PhysicsStep<'_>, backend: &mut B);
}

/// One physics step of a trace (see [`Env::set_tracing`](super::Env::set_tracing)).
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
    /// The foot points (`FootModel::tip`) in the world from the engine's own body poses, on a
    /// robot with passive joints (the faithful twin: its servo angles alone do not place the feet);
    /// `None` on the rigid twin (the feet follow from `joint_positions`) or where the engine could
    /// not report its poses (m).
    pub feet_world_m: Option<[Vector3<f64>; 4]>,
}

/// What a [`Trace`] needs to place the feet of a robot with passive joints.
#[derive(Debug, Clone, PartialEq)]
struct FeetProbe {
    model: RobotModel,
    poses: Vec<nalgebra::Isometry3<f64>>,
}

/// The observer that records a [`TraceSample`] per physics step since the last reset (allocates).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    samples: Vec<TraceSample>,
    feet: Option<Box<FeetProbe>>,
}

impl Trace {
    /// A trace of episodes of `model`: on a robot with passive joints it also records every foot
    /// point's world position from the engine's body poses ([`TraceSample::feet_world_m`]).
    pub fn for_model(model: &RobotModel) -> Trace {
        Trace {
            samples: Vec::new(),
            feet: (!model.passive_joints.is_empty()).then(|| {
                Box::new(FeetProbe {
                    model: model.clone(),
                    poses: Vec::with_capacity(model.bodies.len()),
                })
            }),
        }
    }

    /// The samples since the last reset.
    pub fn samples(&self) -> &[TraceSample] {
        &self.samples
    }
}

impl<B: PhysicsBackend + ?Sized> StepObserver<B> for Trace {
    fn on_reset(&mut self, _: u64, _: &InitialState) {
        self.samples.clear();
    }

    fn on_physics_step(&mut self, step: &PhysicsStep<'_>, backend: &mut B) {
        let f = step.sensors;
        let feet_world_m = self.feet.as_mut().and_then(|p| {
            let FeetProbe { model, poses } = &mut **p;
            backend.body_poses(model, poses).ok()?;
            let feet = model.feet;
            Some(feet.map(|ft| {
                poses.get(ft.body).map_or_else(Vector3::zeros, |pose| {
                    (pose * nalgebra::Point3::from(ft.tip)).coords
                })
            }))
            .filter(|_| poses.len() == model.bodies.len())
        });
        self.samples.push(TraceSample {
            sim_time_s: f.sim_time_s,
            rl_step: step.rl_step,
            body_position_m: f.imu_position_world,
            orientation: f.orientation,
            joint_positions: f.joint_positions,
            joint_targets: *step.joint_targets,
            foot_contacts: f.foot_contacts,
            action: *step.action,
            feet_world_m,
        });
    }
}

/// For reports on a trace: the foot point of `leg` in its hip's plane for joint angles `q` (m).
pub fn foot_in_hip_plane(model: &RobotModel, q: &[f64; NUM_JOINTS], leg: Leg) -> PlanePoint {
    model.geometry[leg.index()].foot_from_joints(RobotModel::leg_joints(q, leg))
}
