//! Fixtures of the crate's criterion benches (`benches/ppo.rs`): the hot path of training on fixed
//! inputs, behind entry points that need none of the crate's internals.
//!
//! Each fixture is built once (outside the measurement); its `run` method is one iteration of its
//! bench and returns a number for `black_box`. The networks are the shipped size (12-64-64-4 mean,
//! 12-64-64-1 value, tanh) and the configuration is SB3's PPO defaults. These are measurement
//! fixtures, not an API for training: they may change with the benches.

use super::{Treadmill, TreadmillParams};
use crate::adam::{Adam, clip_grad_norm};
use crate::buffer::RolloutBuffer;
use crate::config::{Activation, PpoConfig};
use crate::error::{NetworkError, TrainError};
use crate::gaussian::GaussianMlp;
use crate::mlp::{Mlp, MlpWorkspace};
use crate::ppo::loss::{Minibatch, PpoScratch, loss_and_grad_sharded};
use crate::ppo::{self, UpdateRun};
use crate::rng::{STREAM_SHUFFLE, stream};
use crate::workers::factory::EnvBuilder;
use crate::workers::{EnvPool, Start};
use nalgebra::DMatrix;
use rand_chacha::ChaCha8Rng;
use rat_core::engine::{EngineId, FromFn};
use rat_core::randomization::DomainRandomization;
use rat_core::scene::CompiledScene;
use rat_core::spec::{ActionSpace, EnvSpec, Scene};
use std::sync::Arc;

/// Layer widths of the benched MLP: the shipped policy mean network.
const SIZES: [usize; 4] = [12, 64, 64, 4];

fn inputs(rows: usize, cols: usize) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |i, j| ((i * 31 + j * 7) as f64 * 0.013).sin())
}

/// SB3's configuration and a policy initialised from seed 0.
fn policy() -> Result<(GaussianMlp, PpoConfig), NetworkError> {
    let c = PpoConfig::sb3();
    let p = GaussianMlp::new(ActionSpace::Hierarchical, &c.network, c.obs_norm, 0)?;
    Ok((p, c))
}

/// `num_envs` treadmill environments with `params` on flat ground (seed 0, fresh episodes).
fn pool(params: TreadmillParams, num_envs: usize) -> Result<EnvPool<Treadmill>, TrainError> {
    let scene = Scene::shipped("flat")?;
    let builder = EnvBuilder::new(
        Arc::new(FromFn::new(
            EngineId::Custom("treadmill"),
            move |_: &CompiledScene| Ok(Treadmill::new(params)),
        )),
        &scene,
        EnvSpec::shipped(),
        DomainRandomization::default(),
    )?;
    Ok(EnvPool::start(builder, &scene, 0, num_envs, None, Start::Fresh)?.0)
}

/// A buffer of `n_steps` transitions of one treadmill environment collected by `policy`, with its
/// advantages and returns.
fn filled_buffer(policy: &GaussianMlp, n_steps: usize) -> Result<RolloutBuffer, TrainError> {
    let c = PpoConfig::sb3();
    let mut pool = pool(TreadmillParams::default(), 1)?;
    let mut b = RolloutBuffer::new(1, n_steps, policy.observation_dim(), policy.action_dim());
    pool.collect(Arc::new(policy.clone()), &mut b)?;
    b.compute_gae(c.gamma, c.gae_lambda);
    Ok(b)
}

/// The forward pass of the 12-64-64-4 MLP on a batch.
#[derive(Debug)]
pub struct MlpForward {
    mlp: Mlp,
    x: DMatrix<f64>,
    ws: MlpWorkspace,
}

impl MlpForward {
    /// The MLP (orthogonal initialisation, seed 0) and `batch` fixed inputs.
    ///
    /// # Errors
    /// [`NetworkError`] for a batch of 0.
    pub fn new(batch: usize) -> Result<MlpForward, NetworkError> {
        if batch == 0 {
            return Err(NetworkError::Shape {
                reason: "a batch of 0 samples".into(),
            });
        }
        Ok(MlpForward {
            mlp: Mlp::new(&SIZES, Activation::Tanh, 0)?,
            x: inputs(SIZES[0], batch),
            ws: MlpWorkspace::default(),
        })
    }

    /// One forward pass; returns the first output.
    ///
    /// # Errors
    /// Never for a fixture built by [`new`](Self::new) ([`NetworkError`] otherwise).
    pub fn run(&mut self) -> Result<f64, NetworkError> {
        Ok(self.mlp.forward_ws(&self.x.as_view(), &mut self.ws)?[(0, 0)])
    }
}

/// One supervised train step of the 12-64-64-4 MLP at batch 64: forward, mean-squared-error
/// gradient, backward, Adam.
#[derive(Debug)]
pub struct MlpTrainStep {
    mlp: Mlp,
    x: DMatrix<f64>,
    target: DMatrix<f64>,
    ws: MlpWorkspace,
    grad: Vec<f64>,
    adam: Adam,
}

impl MlpTrainStep {
    /// The MLP (orthogonal initialisation, seed 0), 64 fixed inputs and targets, Adam with the
    /// shipped constants.
    ///
    /// # Errors
    /// Never ([`NetworkError`] if the fixed shapes were invalid).
    pub fn new() -> Result<MlpTrainStep, NetworkError> {
        let mlp = Mlp::new(&SIZES, Activation::Tanh, 0)?;
        let n = mlp.params().len();
        Ok(MlpTrainStep {
            mlp,
            x: inputs(SIZES[0], 64),
            target: inputs(SIZES[3], 64),
            ws: MlpWorkspace::default(),
            grad: vec![0.0; n],
            adam: Adam::new(n, PpoConfig::shipped().adam),
        })
    }

    /// One train step (learning rate 1e-4); returns the first gradient component.
    ///
    /// # Errors
    /// Never for a fixture built by [`new`](Self::new) ([`NetworkError`] otherwise).
    pub fn run(&mut self) -> Result<f64, NetworkError> {
        let y = self.mlp.forward_ws(&self.x.as_view(), &mut self.ws)?;
        let d = (y - &self.target) * (2.0 / 64.0);
        self.grad.fill(0.0);
        self.mlp.backward_ws(&mut self.ws, &d, &mut self.grad)?;
        self.adam.step(self.mlp.params_mut(), &self.grad, 1e-4);
        Ok(self.grad[0])
    }
}

/// One PPO gradient step on a minibatch of 64: loss and gradient of the mean network, log-std and
/// value network (in one thread), gradient-norm clipping, Adam.
#[derive(Debug)]
pub struct PpoMinibatchStep {
    policy: GaussianMlp,
    config: PpoConfig,
    minibatch: Minibatch,
    scratch: PpoScratch,
    grad: Vec<f64>,
    adam: Adam,
}

impl PpoMinibatchStep {
    /// The first 64 transitions of a 256-step treadmill collection by the initial policy.
    ///
    /// # Errors
    /// [`TrainError`] if the collection fails.
    pub fn new() -> Result<PpoMinibatchStep, TrainError> {
        let (policy, config) = policy()?;
        let buffer = filled_buffer(&policy, 256)?;
        let mut minibatch = Minibatch::default();
        minibatch.gather(&buffer, &(0..64).collect::<Vec<_>>());
        let n = policy.num_params();
        Ok(PpoMinibatchStep {
            adam: Adam::new(n, config.adam),
            policy,
            config,
            minibatch,
            scratch: PpoScratch::new(),
            grad: vec![0.0; n],
        })
    }

    /// One gradient step (learning rate 1e-6); returns the total loss.
    ///
    /// # Errors
    /// Never for a fixture built by [`new`](Self::new) ([`NetworkError`] otherwise).
    pub fn run(&mut self) -> Result<f64, NetworkError> {
        let c = &self.config;
        let parts = loss_and_grad_sharded(
            &self.policy,
            &self.minibatch,
            c,
            &mut self.scratch,
            &mut self.grad,
            1,
        )?;
        clip_grad_norm(&mut self.grad, c.max_grad_norm);
        self.adam.step(&mut self.policy.params, &self.grad, 1e-6);
        Ok(parts.total)
    }
}

/// A whole PPO update at SB3's defaults: 2048 transitions, 10 epochs of 32 minibatches of 64.
#[derive(Debug)]
pub struct PpoUpdate {
    policy: GaussianMlp,
    config: PpoConfig,
    buffer: RolloutBuffer,
}

/// What one [`PpoUpdate::run`] consumes: a fresh copy of the policy, optimiser, shuffling generator
/// and scratch space.
#[derive(Debug)]
pub struct PpoUpdateState {
    policy: GaussianMlp,
    adam: Adam,
    rng: ChaCha8Rng,
    scratch: PpoScratch,
}

impl PpoUpdate {
    /// A 2048-step treadmill collection by the initial policy.
    ///
    /// # Errors
    /// [`TrainError`] if the collection fails.
    pub fn new() -> Result<PpoUpdate, TrainError> {
        let (policy, config) = policy()?;
        let buffer = filled_buffer(&policy, 2048)?;
        Ok(PpoUpdate {
            policy,
            config,
            buffer,
        })
    }

    /// The state an update starts from (the initial policy, a fresh optimiser).
    pub fn state(&self) -> PpoUpdateState {
        PpoUpdateState {
            policy: self.policy.clone(),
            adam: Adam::new(self.policy.num_params(), self.config.adam),
            rng: stream(0, STREAM_SHUFFLE),
            scratch: PpoScratch::new(),
        }
    }

    /// One update from `state`, each minibatch split over `shards` threads; returns the mean
    /// loss.
    ///
    /// # Errors
    /// [`TrainError::NonFinite`] if the update diverges (it does not on this fixture).
    pub fn run(&self, state: PpoUpdateState, shards: usize) -> Result<f64, TrainError> {
        let PpoUpdateState {
            mut policy,
            mut adam,
            mut rng,
            mut scratch,
        } = state;
        let stats = ppo::update(
            &mut policy,
            &mut adam,
            &self.buffer,
            &self.config,
            &mut rng,
            &mut scratch,
            UpdateRun {
                update_index: 0,
                shards,
            },
        )?;
        Ok(stats.loss)
    }
}

/// Rollout collection by the initial policy in treadmill environments on worker threads.
#[derive(Debug)]
pub struct Collection {
    pool: EnvPool<Treadmill>,
    policy: Arc<GaussianMlp>,
    buffer: RolloutBuffer,
}

impl Collection {
    /// `workers` environments (one thread each) of treadmills with tail `load` (see
    /// [`TreadmillParams::load`]), collecting `n_steps` transitions each per run.
    ///
    /// # Errors
    /// [`TrainError`] if an environment cannot be started.
    pub fn new(load: u32, workers: usize, n_steps: usize) -> Result<Collection, TrainError> {
        let (policy, _) = policy()?;
        let params = TreadmillParams {
            load,
            ..TreadmillParams::default()
        };
        let buffer = RolloutBuffer::new(
            workers,
            n_steps,
            policy.observation_dim(),
            policy.action_dim(),
        );
        Ok(Collection {
            pool: pool(params, workers)?,
            policy: Arc::new(policy),
            buffer,
        })
    }

    /// One collection; returns the number of environments.
    ///
    /// # Errors
    /// [`TrainError`] from an environment.
    pub fn run(&mut self) -> Result<usize, TrainError> {
        Ok(self
            .pool
            .collect(self.policy.clone(), &mut self.buffer)?
            .len())
    }
}
