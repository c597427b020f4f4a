//! Facade of the rat-robot locomotion workspace: re-exports [`rat_core`], [`rat_policies`],
//! [`rat_eval`] and, behind the features `rapier` (on by default), `mujoco` and `pybullet`, the
//! backends; and `nalgebra`, so dependants never see two versions of it. For a crate's own tests,
//! the feature `mock` adds `core::backend::MockBackend` and `testing` the conformance kit
//! ([`testing`], with the macros `core::conformance_tests!` and `core::canonical_tests!`); see
//! `examples/downstream` for a whole downstream crate. The workspace's cross-crate
//! integration tests live in `tests/` next to this crate.
//!
//! The open-loop trot for one gait period (8 time clusters of 47 physics steps of 2 ms) on the
//! planks, in Rapier:
//!
//! ```
//! # #[cfg(feature = "rapier")] {
//! use rat_locomotion::core::{env::Env, rollout::rollout, scene::CompiledScene};
//! use rat_locomotion::policies::OpenLoopTrot;
//! use rat_locomotion::rapier::RapierBackend;
//!
//! let scene = CompiledScene::shipped("planks")?;
//! let mut env = Env::new(RapierBackend::new(&scene)?, &scene);
//! let run = rollout(&mut env, &mut OpenLoopTrot::default(), 0, Some(8))?;
//! assert_eq!(run.rl_steps, 8);
//! assert!((run.sim_seconds - 0.752).abs() < 1e-9); // 8 x 47 x 0.002 s
//! assert!(run.distance_m > 0.0 && !run.terminated);
//! # }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A unit test of code generic over [`PhysicsBackend`](core::backend::PhysicsBackend), with the
//! `mockall` mock of the trait (feature `mock`; in a downstream crate:
//! `rat-locomotion = { ..., features = ["mock"] }` under `[dev-dependencies]`):
//!
//! ```
//! # #[cfg(feature = "mock")] {
//! use rat_locomotion::core::backend::{MockBackend, PhysicsBackend, SensorFrame};
//!
//! /// Steps `n` times and returns the IMU height (m).
//! fn settle<B: PhysicsBackend>(b: &mut B, n: usize) -> f64 {
//!     (0..n).for_each(|_| b.step().unwrap());
//!     b.sensors().unwrap().imu_position_world.z
//! }
//!
//! let mut mock = MockBackend::new();
//! mock.expect_step().times(3).returning(|| Ok(()));
//! mock.expect_sensors().times(1).returning(|| {
//!     let mut frame = SensorFrame::default();
//!     frame.imu_position_world.z = 0.064;
//!     Ok(frame)
//! });
//! assert_eq!(settle(&mut mock, 3), 0.064);
//! # }
//! ```
//!
//! The conformance kit on an engine (feature `testing`): every check as its own `#[test]` with
//! `rat_locomotion::core::conformance_tests!(MyEngine::default());`, or one check called directly:
//!
//! ```
//! # #[cfg(all(feature = "testing", feature = "rapier"))] {
//! use rat_locomotion::rapier::RapierEngine;
//! use rat_locomotion::testing;
//!
//! testing::free_fall(&RapierEngine::default()).unwrap();
//! testing::servo_step(&RapierEngine::default()).unwrap();
//! # }
//! ```
#![warn(missing_docs)]

pub use rat_core as core;
pub use rat_core::nalgebra;
/// The backend conformance and canonical-scene kits (feature `testing`): [`rat_core::testing`].
#[cfg(feature = "testing")]
pub use rat_core::testing;
/// Evaluation, statistics, crossings, reports and the engine registry: [`rat_eval`].
pub use rat_eval as eval;
/// Policies: the open-loop trot, the Gaussian MLP policy, the PPO trainer.
pub use rat_policies as policies;

/// The MuJoCo 3.17 backend (feature `mujoco`; run `scripts/setup-venv.sh` once).
#[cfg(feature = "mujoco")]
pub use rat_mujoco as mujoco;
/// The PyBullet backend (feature `pybullet`).
#[cfg(feature = "pybullet")]
pub use rat_pybullet as pybullet;
/// The Rapier backend (pure Rust, the embedded default): [`rat_rapier`].
#[cfg(feature = "rapier")]
pub use rat_rapier as rapier;

/// The README's Rust blocks, run as doctests so that the README stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
