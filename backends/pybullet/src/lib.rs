//! PyBullet 3.2.7 backend of the rat-robot workspace.
#![warn(missing_docs)]

mod backend;
mod client;
pub mod friction;
pub mod python;
pub mod servo;
pub mod stdio;
pub mod urdf;
pub mod worker;

pub use backend::{ConstraintSolver, ContactCompliance, PyBulletBackend, PyBulletOptions, PyBulletSnapshot};
pub use servo::ServoMode;
pub use worker::{PyBulletWorker, PyBulletWorkerSnapshot};
