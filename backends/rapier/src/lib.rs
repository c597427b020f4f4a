//! Rapier backend of the rat-robot locomotion benchmark: the shared [`RobotModel`] and
//! [`TerrainSpec`] compiled into a Rapier 0.36.1 world, pure Rust, the workspace's default
//! backend.
//!
//! ```
//! use rat_core::env::Env;
//! use rat_core::scene::CompiledScene;
//! use rat_rapier::RapierBackend;
//!
//! let scene = CompiledScene::shipped("flat").unwrap();
//! let mut env = Env::new(RapierBackend::new(&scene).unwrap(), &scene);
//! env.reset(0).unwrap();
//! let out = env.step(&[1.0; 4]).unwrap();
//! assert!(!out.terminated);
//! ```
//!
//! [`RapierBackend`] also builds the canonical scenes of [`rat_core::canonical`] natively
//! ([`CanonicalBackend`](rat_core::canonical::CanonicalBackend)). The design, the solver settings
//! and the measurements behind them are in this crate's `README.md` (the backend's note).
//!
//! [`RobotModel`]: rat_core::model::RobotModel
//! [`TerrainSpec`]: rat_core::spec::TerrainSpec
#![warn(missing_docs)]

#[cfg(not(any(feature = "f64", feature = "f32")))]
compile_error!("rat-rapier needs one of the features `f64` (default) or `f32`");

/// The Rapier crate this build uses (`rapier3d-f64`, or `rapier3d` with only the `f32` feature).
#[cfg(all(feature = "f32", not(feature = "f64")))]
pub use rapier3d as rapier;
/// The Rapier crate this build uses (`rapier3d-f64`, or `rapier3d` with only the `f32` feature).
#[cfg(feature = "f64")]
pub use rapier3d_f64 as rapier;

mod backend;
pub mod canonical;
pub mod contact;
mod convert;
mod engine;
mod faithful;
mod model;
mod patch;
mod scene;
mod servo;
mod settings;
mod world;

pub use backend::{ContactReport, RapierBackend, RapierSnapshot};
pub use engine::RapierEngine;
pub use faithful::contact_softness;
pub use model::RapierModel;
pub use servo::{MIN_KD, Servo};
pub use settings::{DivergenceLimits, FaithfulContact, RapierSettings, ServoLaw};

/// The backend's name, as [`PhysicsBackend::name`](rat_core::backend::PhysicsBackend::name)
/// reports it.
pub const NAME: &str = "rapier";

/// Whether this build runs Rapier in double precision.
pub const DOUBLE_PRECISION: bool = cfg!(feature = "f64");
