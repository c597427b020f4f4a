//! The PPO trainer: Algorithm 1 of the paper with K parallel environments.
//!
//! Each [`iterate`](Trainer::iterate) is one pass of the algorithm's loop body until the buffer is
//! full: the K workers collect `n_steps` transitions each with the current policy, each into its
//! environment's part of the buffer (the buffer `beta` of Algorithm 1 holds `n_steps * K`), GAE
//! computes advantages and returns, PPO updates the policy (`n_epochs` passes of shuffled
//! minibatches of `batch_size`, the clipped surrogate with `clip_range`), the observation
//! normaliser merges the rollout, and the buffer is reused for the next collection.
//!
//! # Determinism
//!
//! Same setup (scene, env spec, config, seed, K) gives bit-identical training: every random draw
//! comes from a stream derived from the seed ([`rng`](crate::rng)), every reduction runs in a fixed
//! order (environments in index order, transitions in time order, minibatches in shuffled order),
//! and the workers only exchange whole segments with the trainer. The update splits each
//! minibatch over `min(K, batch_size / 32)` threads (at least 1) and adds their gradients in shard
//! order, a function of K only. Results are bit-identical on the same machine and build;
//! `matrixmultiply` picks its SIMD kernel from the CPU, so another CPU may round differently. A run
//! resumed from a [`Checkpoint`] continues exactly as the uninterrupted run (the wall-clock columns
//! aside).
//!
//! ```no_run
//! # use rat_policies::trainer::{TrainSetup, Trainer};
//! # use rat_policies::config::PpoConfig;
//! # use rat_core::engine::Engine;
//! # use rat_core::spec::{EnvSpec, Scene};
//! # use std::sync::Arc;
//! # fn demo<E: Engine>(engine: E) -> Result<(), rat_policies::TrainError> {
//! let setup = TrainSetup { scene: Scene::shipped("flat")?, env_spec: EnvSpec::shipped(), config: PpoConfig::shipped(), seed: 0, num_envs: 2 };
//! // The scene is compiled once; each of the 2 workers instantiates its backend from it.
//! let mut trainer = Trainer::new(setup, Arc::new(engine))?;
//! while trainer.counters().rl_steps < 100_000 {
//!     let row = trainer.iterate()?;
//!     println!("{} RL steps: mean return {:?}", row.rl_steps, row.mean_return);
//! }
//! trainer.checkpoint().save("checkpoint.json")?;
//! # Ok(()) }
//! ```

mod progress;
mod resume;

pub use crate::ppo::UpdateStats;
pub use crate::state::{Counters, ProgressRow};

use crate::adam::Adam;
use crate::buffer::RolloutBuffer;
use crate::checkpoint::{Checkpoint, PolicyFile, TrainingInfo};
use crate::config::PpoConfig;
use crate::error::{ConfigError, TrainError};
use crate::gaussian::GaussianMlp;
use crate::ppo::{self, PpoScratch};
use crate::reward_norm::RewardScaler;
use crate::rng::{RngState, STREAM_SHUFFLE, stream};
use crate::state::{EnvState, EpisodeRecord};
use crate::workers::factory::EnvBuilder;
use crate::workers::{EnvPool, Start, Started};
use rand_chacha::ChaCha8Rng;
use rat_core::backend::PhysicsBackend;
use rat_core::engine::Engine;
use rat_core::spec::{EnvSpec, Scene};
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

/// Finished episodes kept for the progress statistics (SB3's `stats_window_size`).
pub const EPISODE_WINDOW: usize = 100;

/// What defines a training run (all of it must match to resume).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSetup {
    /// Robot and terrain.
    pub scene: Scene,
    /// Env spec; its `action_space` selects hierarchical or joint-space training.
    pub env_spec: EnvSpec,
    /// PPO configuration.
    pub config: PpoConfig,
    /// Run seed.
    pub seed: u64,
    /// Parallel environments (worker threads), at least 1.
    pub num_envs: usize,
}

/// The PPO trainer over backend `B`.
pub struct Trainer<B: PhysicsBackend + 'static> {
    setup: TrainSetup,
    backend: String,
    policy: GaussianMlp,
    adam: Adam,
    shuffle_rng: ChaCha8Rng,
    pool: EnvPool<B>,
    buffer: RolloutBuffer,
    scratch: PpoScratch,
    counters: Counters,
    recent: VecDeque<EpisodeRecord>,
    history: Vec<ProgressRow>,
    env_states: Vec<EnvState>,
    wall_before: f64,
    started: Instant,
    last_stats: Option<UpdateStats>,
    busy_seconds: f64,
    reward_scaler: Option<RewardScaler>,
}

impl<B: PhysicsBackend + 'static> std::fmt::Debug for Trainer<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer")
            .field("backend", &self.backend)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

fn check_setup(setup: &TrainSetup) -> Result<(), TrainError> {
    setup.config.validate()?;
    setup.env_spec.validate()?;
    setup.scene.terrain.validate()?;
    let max = crate::limits::MAX_ENVS;
    if setup.num_envs == 0 || setup.num_envs > max {
        return Err(ConfigError::invalid(
            "num_envs",
            setup.num_envs,
            format!(
                "allowed range [1, {max}] (each env has a worker and n_steps transitions of the buffer)"
            ),
        )
        .into());
    }
    // A sample of every episode must be a valid scene: check both ends of the ranges now rather
    // than fail in the middle of a run.
    setup.config.randomization.validate_for(&setup.scene)?;
    Ok(())
}

/// Starts the run's environments on `engine`: where the engine enters the pool. The scene is
/// compiled once here (in `workers/factory.rs`); every worker instantiates its backend from it.
fn start_pool<E: Engine>(
    setup: &TrainSetup,
    engine: Arc<E>,
    expected_backend: Option<String>,
    start: Start,
) -> Result<(EnvPool<E::Backend>, Started), TrainError> {
    let builder = EnvBuilder::new(
        engine,
        &setup.scene,
        setup.env_spec.clone(),
        setup.config.randomization,
    )?;
    EnvPool::start(
        builder,
        &setup.scene,
        setup.seed,
        setup.num_envs,
        expected_backend,
        start,
    )
}

impl<B: PhysicsBackend + 'static> Trainer<B> {
    /// A fresh run: initialises the policy from the seed, compiles the scene with `engine` once
    /// and starts `num_envs` workers, each instantiating its backend from the compiled model
    /// (under domain randomisation, every episode's backend comes from the engine's model of its
    /// sampled scene, [`Engine::recompile`]). A closure that makes backends is an engine through
    /// [`FromFn`](rat_core::engine::FromFn); an engine of a
    /// [`Registry`](rat_core::engine::Registry) through
    /// [`AnyEngine`](rat_core::engine::AnyEngine).
    ///
    /// # Errors
    /// [`TrainError::Config`] / [`TrainError::Spec`] for an invalid setup; [`TrainError::Backend`]
    /// (as environment 0's) if the engine cannot compile the scene; from the workers,
    /// [`TrainError::Backend`] if a backend cannot be made, [`TrainError::Spec`] if an env cannot
    /// be built, [`TrainError::Env`] if a reset fails, [`TrainError::WorkerDied`] if a worker
    /// thread cannot be started or panics.
    pub fn new<E>(setup: TrainSetup, engine: Arc<E>) -> Result<Trainer<B>, TrainError>
    where
        E: Engine<Backend = B>,
    {
        check_setup(&setup)?;
        let c = &setup.config;
        let policy = GaussianMlp::new(
            setup.env_spec.action_space,
            &c.network,
            c.obs_norm,
            setup.seed,
        )?;
        let adam = Adam::new(policy.num_params(), c.adam);
        let (pool, started) = start_pool(&setup, engine, None, Start::Fresh)?;
        let counters = Counters {
            physics_steps: started.physics_steps,
            ..Counters::default()
        };
        let shuffle = stream(setup.seed, STREAM_SHUFFLE);
        Ok(Self::assemble(
            setup,
            started.backend,
            policy,
            adam,
            shuffle,
            pool,
            started.states,
            counters,
            VecDeque::new(),
            vec![],
            0.0,
            None,
        ))
    }

    /// Continues the run saved in `checkpoint`, which must have been made with the same `setup` and
    /// the same backend. Every environment replays its episode in progress (its
    /// [`EnvState`] holds every action since the episode's reset) and
    /// checks that it reaches the saved observation.
    ///
    /// # Errors
    /// [`CheckpointError::Mismatch`](crate::error::CheckpointError::Mismatch) (as
    /// [`TrainError::Checkpoint`]) naming the first field that differs (seed, number of
    /// environments, action space, a config key, env spec, terrain, scene, the backend);
    /// [`CheckpointError::Inconsistent`](crate::error::CheckpointError::Inconsistent) for a policy
    /// or generator state that does not fit; [`TrainError::ReplayMismatch`] if an episode does not
    /// replay; the errors of [`new`](Self::new).
    pub fn resume<E>(
        checkpoint: Checkpoint,
        setup: TrainSetup,
        engine: Arc<E>,
    ) -> Result<Trainer<B>, TrainError>
    where
        E: Engine<Backend = B>,
    {
        check_setup(&setup)?;
        let ck = checkpoint;
        resume::check_matches(&ck, &setup)?;
        let policy = resume::policy(ck.policy)?;
        let shuffle = resume::shuffle_rng(&ck.shuffle_rng)?;
        let (pool, started) = start_pool(
            &setup,
            engine,
            Some(ck.backend.clone()),
            Start::Restore(ck.envs),
        )?;
        let recent = ck.recent_episodes.into_iter().collect();
        Ok(Self::assemble(
            setup,
            started.backend,
            policy,
            ck.adam,
            shuffle,
            pool,
            started.states,
            ck.counters,
            recent,
            ck.history,
            ck.wall_seconds,
            ck.reward_scaler,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        setup: TrainSetup,
        backend: String,
        policy: GaussianMlp,
        adam: Adam,
        shuffle_rng: ChaCha8Rng,
        pool: EnvPool<B>,
        env_states: Vec<EnvState>,
        counters: Counters,
        recent: VecDeque<EpisodeRecord>,
        history: Vec<ProgressRow>,
        wall_before: f64,
        reward_scaler: Option<RewardScaler>,
    ) -> Trainer<B> {
        let c = &setup.config;
        let reward_scaler = c.reward_norm.enabled.then(|| {
            reward_scaler
                .unwrap_or_else(|| RewardScaler::new(c.reward_norm, c.gamma, setup.num_envs))
        });
        let buffer = RolloutBuffer::new(
            setup.num_envs,
            setup.config.n_steps,
            policy.observation_dim(),
            policy.action_dim(),
        );
        Trainer {
            setup,
            backend,
            policy,
            adam,
            shuffle_rng,
            pool,
            buffer,
            scratch: PpoScratch::new(),
            counters,
            recent,
            history,
            env_states,
            wall_before,
            started: Instant::now(),
            last_stats: None,
            busy_seconds: 0.0,
            reward_scaler,
        }
    }

    /// Collects one buffer, updates the policy on it, and returns the new progress row.
    ///
    /// # Errors
    /// [`TrainError`] from an environment, a worker, or a diverging update. After an error the
    /// trainer should be dropped and the run resumed from its last checkpoint.
    pub fn iterate(&mut self) -> Result<&ProgressRow, TrainError> {
        let t0 = Instant::now();
        let snapshot = Arc::new(self.policy.clone());
        let n = self.setup.config.n_steps;
        let reports = self.pool.collect(snapshot, &mut self.buffer)?;
        let collect_seconds = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        if let Some(scaler) = self.reward_scaler.as_mut() {
            scaler.scale(&mut self.buffer)?;
        }
        let c = &self.setup.config;
        self.buffer.compute_gae(c.gamma, c.gae_lambda);
        // The workers idle during the update: its minibatches are split over as many threads.
        let shards = ppo::update_shards(self.setup.num_envs, c.batch_size);
        let stats = ppo::update(
            &mut self.policy,
            &mut self.adam,
            &self.buffer,
            c,
            &mut self.shuffle_rng,
            &mut self.scratch,
            ppo::UpdateRun {
                update_index: self.counters.updates,
                shards,
            },
        )?;
        let raw: Vec<f64> = self
            .buffer
            .segments()
            .iter()
            .flat_map(|s| s.raw_obs.iter().copied())
            .collect();
        self.policy.normalizer_mut().update(&raw)?;
        let update_seconds = t1.elapsed().as_secs_f64();

        self.counters.rl_steps += (n * self.setup.num_envs) as u64;
        for s in &reports {
            self.counters.physics_steps += s.physics_steps;
            self.counters.episodes += s.episodes.len() as u64;
            self.busy_seconds += s.busy_seconds;
            for e in &s.episodes {
                if self.recent.len() == EPISODE_WINDOW {
                    self.recent.pop_front();
                }
                self.recent.push_back(e.clone());
            }
        }
        self.env_states = reports.into_iter().map(|s| s.state).collect();
        let row = progress::row(
            &self.recent,
            self.counters,
            self.wall_seconds(),
            self.policy.mean_std(),
            &stats,
            collect_seconds,
            update_seconds,
        );
        self.counters.updates += 1;
        self.last_stats = Some(stats);
        self.history.push(row);
        Ok(self.history.last().expect("a row was just pushed"))
    }

    /// The run's complete state now (at an update boundary).
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            backend: self.backend.clone(),
            seed: self.setup.seed,
            num_envs: self.setup.num_envs,
            scene: self.setup.scene.clone(),
            env_spec: self.setup.env_spec.clone(),
            config: self.setup.config.clone(),
            policy: self.policy.to_state(),
            adam: self.adam.clone(),
            shuffle_rng: RngState::capture(&self.shuffle_rng),
            envs: self.env_states.clone(),
            counters: self.counters,
            recent_episodes: self.recent.iter().cloned().collect(),
            history: self.history.clone(),
            wall_seconds: self.wall_seconds(),
            reward_scaler: self.reward_scaler.clone(),
        }
    }

    /// The current policy as a policy file.
    pub fn policy_file(&self) -> PolicyFile {
        PolicyFile {
            env_spec: self.setup.env_spec.clone(),
            trained: TrainingInfo {
                backend: self.backend.clone(),
                terrain: self.setup.scene.terrain.name.clone(),
                seed: self.setup.seed,
                num_envs: self.setup.num_envs,
                rl_steps: self.counters.rl_steps,
                physics_steps: self.counters.physics_steps,
                updates: self.counters.updates,
                config: self.setup.config.clone(),
            },
            policy: self.policy.to_state(),
        }
    }

    /// The policy being trained.
    pub fn policy(&self) -> &GaussianMlp {
        &self.policy
    }

    /// The run's setup.
    pub fn setup(&self) -> &TrainSetup {
        &self.setup
    }

    /// The backend's name.
    pub fn backend_name(&self) -> &str {
        &self.backend
    }

    /// Counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// One row per update so far (including those of earlier sessions).
    pub fn history(&self) -> &[ProgressRow] {
        &self.history
    }

    /// The last update's statistics (of this session).
    pub fn last_stats(&self) -> Option<&UpdateStats> {
        self.last_stats.as_ref()
    }

    /// RL steps per [`iterate`](Self::iterate): `n_steps * num_envs`.
    pub fn rl_steps_per_update(&self) -> u64 {
        (self.setup.config.n_steps * self.setup.num_envs) as u64
    }

    /// Wall-clock time of the run so far, earlier sessions included (s).
    pub fn wall_seconds(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    /// Wall-clock time the workers spent collecting in this session, summed over workers (s).
    pub fn worker_busy_seconds(&self) -> f64 {
        self.busy_seconds
    }
}
