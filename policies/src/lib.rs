//! Policies for the rat robot and the PPO trainer.
//!
//! - [`OpenLoopTrot`]: the baseline, a constant action (`a = 1` reproduces the predefined curve).
//! - [`GaussianMlp`] ([`gaussian`]): the learned policy of eq. 14 (mean MLP, state-independent
//!   log-std, separate value MLP) on a hand-written nalgebra MLP with manual backpropagation, with
//!   its running observation normaliser; [`PolicyFile`] loads a trained one.
//! - PPO: [`config`] (hyperparameters from `models/ppo.toml`, names as in the papers and SB3:
//!   `n_steps`, `batch_size`, `n_epochs`, `gamma`, `gae_lambda`, `clip_range`, ...), [`trainer`]
//!   (Algorithm 1 with K environments on worker threads: [`Trainer`], [`TrainSetup`], progress
//!   rows), [`checkpoint`] (checkpoints and policy files, atomic and checksummed), [`rng`] (the
//!   seeds of a run's episodes, the saved generator states), [`error`].
//! - `testing` (feature `testing`): a treadmill backend for learning tests without a physics
//!   engine, and the fixtures of the crate's benches.
//!
//! # Inside
//!
//! The training internals are private modules: the MLP (`mlp/`: layout, forward and backward
//! passes, the strided products, a fast `tanh`), the clipped Gaussian (`dist.rs`), the PPO loss and
//! update (`ppo/`), Adam (`adam.rs`), the rollout buffer and GAE (`buffer.rs`: one segment of
//! `n_steps` transitions per environment, filled in place by that environment's worker), the
//! worker threads (`workers/`, whose `factory.rs` is the only code that calls the backend
//! factory), observation normalisation and reward scaling (`normalizer.rs`, `reward_norm.rs`), and
//! the records of a run that a checkpoint saves (`state.rs`). The dependencies run one way:
//! `trainer` uses `workers`, `ppo`, `buffer` and `checkpoint`; `checkpoint` uses `state`, never
//! `trainer`.
//!
//! # Design
//!
//! **Action convention**. The Gaussian acts in a normalised space where `[-1, 1]` spans
//! the env's action range, as the authors' SB3 setup (`a = (x + 1) / 2` for the hierarchical
//! space `[0, 1]^4`; the identity for the joint space `[-1, 1]^8`). Samples are clipped to
//! `[-1, 1]` and rescaled; the deterministic action is the same map of the mean.
//!
//! **Log-probabilities.** The buffer stores the action the env received (already clipped). Its
//! log-probability is that of the *clipped* Gaussian: a component received at a bound scores the
//! Gaussian's tail mass beyond it (`ln Phi`), an interior component the density. Collection and
//! update evaluate the same function of the same stored action, so the importance ratio is exactly
//! 1 at the collecting policy, and the policy gradient is unbiased for the clipped action (SB3
//! instead scores the unclipped sample). The entropy bonus uses the unclipped Gaussian's entropy.
//!
//! **Initialisation.** SB3's `ortho_init`: orthogonal weights with gain `sqrt 2` in hidden layers,
//! 0.01 on the policy output (initial mean about 0, i.e. `a = 0.5`) and 1 on the value output,
//! zero biases, `log_std = log_std_init` (0: standard deviation 1 in the normalised space).
//!
//! **Observation normalisation.** Running mean and variance (Chan's parallel merge, as SB3's
//! `RunningMeanStd`), frozen while a rollout is collected and updated on, then merged with that
//! rollout's raw observations; saved in the policy file.
//!
//! **Determinism.** Every random draw comes from a ChaCha8 stream derived from the run seed: one
//! for initialisation, one for minibatch shuffling, one per environment for its action noise;
//! episode reset seeds are a hash of (seed, environment, episode). Workers collect whole segments
//! with a frozen policy and the trainer consumes them in environment order; every sum runs in a
//! fixed order, and the update's shard count is a function of K. Same seed and same K therefore give
//! bit-identical training on the same machine and build.
//!
//! **Checkpoints** ([`checkpoint`]). One JSON file whose first line is a header with the format,
//! version, CRC-32 and length of the body; written to a temporary file, `fsync`ed and renamed.
//! They hold everything needed to continue bit for bit: policy, normaliser, Adam moments and step,
//! the shuffling generator, each environment's generator and its episode in progress (reset seed
//! and actions since the reset, replayed on resume and checked against the saved observation, so
//! no engine state needs serialising), counters, the episode window and the progress history.
//!
//! # Why a hand-written MLP
//!
//! At this size (12-64-64-4, minibatches of 64) a framework's graph building, dispatch and
//! allocation outweigh the arithmetic. The project's issue measured candle and burn 1.5 to 2.5
//! times slower than a hand-written nalgebra MLP on the batch-64 train step, and each added 6 to 7
//! minutes to a clean build on the 2-core CI machine. Here the products go through `matrixmultiply`
//! (already compiled for nalgebra) and `tanh` is a vectorisable polynomial within 2 ulp of the C
//! library's, so the crate adds no heavy dependency. The train step is measured by
//! `cargo bench -p rat-policies --bench ppo -- mlp_train_step`.
#![warn(missing_docs)]

pub use rat_core;

mod adam;
mod buffer;
pub mod checkpoint;
pub mod config;
mod dist;
pub mod error;
pub mod gaussian;
pub mod limits;
mod mlp;
mod normalizer;
mod open_loop;
mod ppo;
mod reward_norm;
pub mod rng;
mod state;
#[cfg(feature = "testing")]
pub mod testing;
pub mod trainer;
mod workers;

pub use checkpoint::{Checkpoint, PolicyFile};
pub use config::PpoConfig;
pub use error::{CheckpointError, ConfigError, NetworkError, TrainError};
pub use gaussian::GaussianMlp;
pub use open_loop::OpenLoopTrot;
pub use trainer::{TrainSetup, Trainer};
