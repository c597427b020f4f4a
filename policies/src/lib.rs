//! Policies for the rat robot and the PPO trainer.
//!
//! - [`OpenLoopTrot`]: the baseline, a constant action (`a = 1` reproduces the predefined curve).
//! - [`GaussianMlp`]: the learned policy of eq. 14 (mean MLP, state-independent log-std, separate
//!   value MLP), on a hand-written nalgebra [`mlp`] with manual backpropagation.
//! - PPO: [`config`] (hyperparameters from `models/ppo.toml`), [`buffer`] (rollout buffer, GAE),
//!   [`ppo`] (loss, gradient, update), [`adam`], [`normalizer`] (running observation
//!   normalisation), [`workers`] (K environments on worker threads), [`trainer`] (Algorithm 1),
//!   [`checkpoint`] (checkpoints and policy files, atomic and checksummed).
#![warn(missing_docs)]

pub use rat_core;

pub mod adam;
pub mod buffer;
pub mod checkpoint;
pub mod config;
pub mod dist;
pub mod error;
pub mod gaussian;
pub mod mlp;
pub mod normalizer;
mod open_loop;
pub mod ppo;
pub mod rng;
#[cfg(feature = "testing")]
pub mod testing;
pub mod trainer;
pub mod workers;

pub use config::PpoConfig;
pub use error::{CheckpointError, ConfigError, NetworkError, TrainError};
pub use gaussian::GaussianMlp;
pub use open_loop::OpenLoopTrot;
pub use trainer::{TrainSetup, Trainer};
