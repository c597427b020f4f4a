//! Facade of the rat-robot locomotion workspace: re-exports [`rat_core`], [`rat_policies`] and,
//! behind the features `rapier` (on by default), `mujoco` and `pybullet`, the backends; and
//! `nalgebra`, so dependants never see two versions of it. The workspace's cross-crate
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
#![warn(missing_docs)]

pub use rat_core as core;
pub use rat_core::nalgebra;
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
