//! Facade of the rat-robot locomotion workspace: re-exports [`rat_core`] and, behind the features
//! `rapier` (on by default), `mujoco` and `pybullet`, the backends. The workspace's cross-crate
//! integration tests live in `tests/` next to this crate.
#![warn(missing_docs)]

pub use rat_core as core;
pub use rat_core::nalgebra;

/// The MuJoCo 3.17 backend (feature `mujoco`; run `scripts/setup-venv.sh` once).
#[cfg(feature = "mujoco")]
pub use rat_mujoco as mujoco;
/// The PyBullet backend (feature `pybullet`).
#[cfg(feature = "pybullet")]
pub use rat_pybullet as pybullet;
/// The Rapier backend (pure Rust, the embedded default): [`rat_rapier`].
#[cfg(feature = "rapier")]
pub use rat_rapier as rapier;
