//! Engine-free core of the rat-robot locomotion library.
//!
//! This crate implements the method of *Adaptive Quadruped Locomotion of a Rat Robot Based on a
//! Hierarchical Reinforcement Learning Framework* without any simulator:
//!
//! - [`spec`]: serde specs of robot, terrain, gait and environment, loaded from `models/`;
//! - [`model`]: the robot compiled into rigid bodies with inertias, identical for every engine;
//! - [`tendon`]: the faithful twin's leg tendon (closed form, moment arms, limit penalty);
//! - [`kinematics`]: closed-form leg IK/FK (eq. 8) and the motor-to-joint transmission;
//! - [`mapping`]: the hierarchical action mapping (eq. 2-7) from 4 ratios to 8 joint targets;
//! - [`cluster`]: time clusters (eq. 9) and the timing pool's filters (eq. 10-11);
//! - [`scene`]: a robot, terrain and env spec validated and compiled once ([`CompiledScene`]);
//! - [`backend`]: the thin [`PhysicsBackend`] trait engines implement (and `MockBackend`, feature
//!   `mock`);
//! - [`engine`]: engines as factories ([`Engine`]: compile a scene once, make simulations
//!   cheaply) and a [`Registry`] of them;
//! - [`env`](mod@env): the Gymnasium-style env (state eq. 12, reward eq. 13);
//! - [`policy`], [`rollout`]: the policy trait and episode summaries;
//! - [`io`]: atomic file writes for checkpoints and reports;
//! - `testing` (feature `testing`): the conformance kit every backend runs.
//!
//! Conventions: REP 103 axes (`x` forward, `y` left, `z` up), SI units, leg order LF, RF, LH, RH.
//! [`nalgebra`] is re-exported so dependants use the same version.
#![warn(missing_docs)]

pub use nalgebra;

pub mod backend;
pub mod canonical;
pub mod cluster;
pub mod engine;
pub mod env;
pub mod error;
mod fastmath;
pub mod io;
pub mod kinematics;
pub mod leg;
pub mod limits;
pub mod mapping;
pub mod model;
pub mod policy;
pub mod randomization;
pub mod rollout;
pub mod scene;
pub mod spec;
pub mod tendon;
#[cfg(feature = "testing")]
pub mod testing;
pub mod timing;

pub use backend::{InitialState, PhysicsBackend, SensorFrame};
pub use engine::{
    AnyEngine, Compiled, DynBackend, DynCompiled, DynEngine, Engine, EngineId, FromFn, Registry,
};
pub use env::{Env, Observation, StepInfo, StepResult};
pub use error::{BackendError, EnvError, KinematicsError, SpecError};
pub use leg::{Leg, LegKind};
pub use scene::CompiledScene;
