//! K environments, each on its own worker thread, collecting rollouts in parallel.
//!
//! Each worker builds its own backend with the user's factory (inside its thread, so a backend
//! never moves between threads after construction; a backend that is itself a proxy to a worker
//! process, as PyBullet's, works the same way), wraps it in an [`Env`], and keeps its episode going
//! across collections. For a collection the trainer sends every worker a frozen copy of the policy;
//! each worker then runs `n_steps` transitions on its own (the policy's forward pass included, so
//! the workers do not synchronise per step) and sends back a [`Segment`]. The trainer receives the
//! segments in environment order.
//!
//! # Determinism
//!
//! A worker's transitions depend only on the policy it was sent, its environment's state and its
//! own random stream (`STREAM_ENV0 + k` of the run seed, see [`rng`](crate::rng)); episode reset
//! seeds are [`episode_seed`]`(seed, k, episode)`. No result depends on which thread finishes first.
//!
//! # Domain randomisation
//!
//! With a non-identity [`DomainRandomization`] ([`EnvPool::start_randomized`]) every reset samples
//! a perturbed scene and IMU from the episode seed (salted), builds a fresh backend for it with the
//! factory and a fresh env; episodes stay a function of (run seed, environment, episode number), so
//! randomised training is as reproducible and resumable as plain training.
//!
//! # Resuming an episode
//!
//! Engine states are not serialisable in general, so an environment's [`EnvState`] stores its
//! current episode instead: the episode number and every action since the reset. Restoring resets
//! the env with the episode's seed and replays the actions; since backends are deterministic (a
//! conformance requirement), this reproduces the state bit for bit, which is checked against the
//! saved observation ([`TrainError::ReplayMismatch`] otherwise).

use crate::error::TrainError;
use crate::gaussian::{ActScratch, GaussianMlp};
use crate::rng::{RngState, STREAM_ENV0, episode_seed, stream};
use rand_chacha::ChaCha8Rng;
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::error::BackendError;
use rat_core::randomization::DomainRandomization;
use rat_core::spec::{EnvSpec, Scene};
use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::Instant;

pub use crate::state::{EnvState, EpisodeRecord};

/// One environment's part of a collection: `n_steps` transitions and what happened meanwhile.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Normalised observations, `obs_dim` per transition.
    pub obs: Vec<f64>,
    /// Raw observations (for the normaliser), `obs_dim` per transition.
    pub raw_obs: Vec<f64>,
    /// Env actions, `action_dim` per transition.
    pub actions: Vec<f64>,
    /// Log-probabilities of the actions.
    pub log_probs: Vec<f64>,
    /// Value estimates of the observations.
    pub values: Vec<f64>,
    /// Rewards.
    pub rewards: Vec<f64>,
    /// Terminal transitions.
    pub terminated: Vec<bool>,
    /// Time-limit transitions.
    pub truncated: Vec<bool>,
    /// Value of the final observation of truncated transitions (0 elsewhere).
    pub terminal_values: Vec<f64>,
    /// Value of the observation after the last transition.
    pub last_value: f64,
    /// Episodes finished during the segment.
    pub episodes: Vec<EpisodeRecord>,
    /// Physics steps simulated (settling after resets included).
    pub physics_steps: u64,
    /// The environment's state after the segment.
    pub state: EnvState,
    /// Wall-clock time the worker spent on the segment (s).
    pub busy_seconds: f64,
}

enum Command {
    Collect {
        policy: Arc<GaussianMlp>,
        n_steps: usize,
    },
    Shutdown,
}

enum Reply {
    Ready {
        backend: String,
        state: EnvState,
        physics_steps: u64,
    },
    Segment(Box<Segment>),
}

struct Worker {
    tx: Sender<Command>,
    rx: Receiver<Result<Reply, TrainError>>,
    handle: Option<JoinHandle<()>>,
}

/// How the environments start.
#[derive(Debug, Clone)]
pub enum Start {
    /// Fresh episodes (episode 0 of every environment).
    Fresh,
    /// The saved states of a checkpoint, one per environment.
    Restore(Vec<EnvState>),
}

/// What a started pool reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Started {
    /// Backend name (`PhysicsBackend::name`).
    pub backend: String,
    /// Every environment's state.
    pub states: Vec<EnvState>,
    /// Physics steps simulated by fresh resets (0 when restoring: replayed steps were counted by
    /// the run that made the checkpoint).
    pub physics_steps: u64,
}

/// K environments on K worker threads.
pub struct EnvPool<B: PhysicsBackend + 'static> {
    workers: Vec<Worker>,
    _backend: PhantomData<fn() -> B>,
}

impl<B: PhysicsBackend + 'static> std::fmt::Debug for EnvPool<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EnvPool")
            .field("num_envs", &self.workers.len())
            .finish()
    }
}

impl<B: PhysicsBackend + 'static> EnvPool<B> {
    /// Starts `num_envs` workers (the length of the states for [`Start::Restore`]); worker `k` builds
    /// its backend with `factory(scene)`, its env with `env_spec`, and starts or restores its
    /// episode. With `expected_backend`, a backend of another name is refused before anything is
    /// replayed.
    ///
    /// # Errors
    /// [`TrainError::Backend`] if a factory fails, [`TrainError::Spec`] if the env cannot be built,
    /// [`CheckpointError::Mismatch`](crate::error::CheckpointError::Mismatch) for an unexpected
    /// backend, [`TrainError::Env`] if a reset fails, [`TrainError::ReplayMismatch`] if a restored episode does not replay
    /// to its saved observation, [`TrainError::WorkerDied`] if a worker panics.
    pub fn start<F>(
        factory: Arc<F>,
        scene: &Scene,
        env_spec: &EnvSpec,
        seed: u64,
        num_envs: usize,
        expected_backend: Option<String>,
        start: Start,
    ) -> Result<(EnvPool<B>, Started), TrainError>
    where
        F: Fn(&Scene) -> Result<B, BackendError> + Send + Sync + 'static,
    {
        Self::start_randomized(
            factory,
            scene,
            env_spec,
            DomainRandomization::default(),
            seed,
            num_envs,
            expected_backend,
            start,
        )
    }

    /// [`EnvPool::start`] with domain randomisation: every episode's scene and IMU noise are
    /// sampled from `randomization` with a salted episode seed, and its backend is rebuilt with
    /// `factory` (see the [module docs](self)). The identity randomisation is [`EnvPool::start`].
    ///
    /// # Errors
    /// As [`EnvPool::start`]; [`TrainError::Spec`] if a sampled scene is invalid.
    #[allow(clippy::too_many_arguments)]
    pub fn start_randomized<F>(
        factory: Arc<F>,
        scene: &Scene,
        env_spec: &EnvSpec,
        randomization: DomainRandomization,
        seed: u64,
        num_envs: usize,
        expected_backend: Option<String>,
        start: Start,
    ) -> Result<(EnvPool<B>, Started), TrainError>
    where
        F: Fn(&Scene) -> Result<B, BackendError> + Send + Sync + 'static,
    {
        randomization.validate()?;
        let states: Vec<Option<EnvState>> = match start {
            Start::Fresh => vec![None; num_envs],
            Start::Restore(s) => s.into_iter().map(Some).collect(),
        };
        let mut workers = Vec::with_capacity(states.len());
        for (k, state) in states.into_iter().enumerate() {
            let (tx, cmd_rx) = channel();
            let (reply_tx, rx) = channel();
            let (f, scene, spec, expected) = (
                factory.clone(),
                scene.clone(),
                env_spec.clone(),
                expected_backend.clone(),
            );
            let handle = std::thread::Builder::new()
                .name(format!("rat-env-{k}"))
                .spawn(move || {
                    worker_main(
                        k,
                        seed,
                        f,
                        scene,
                        spec,
                        randomization,
                        expected,
                        state,
                        cmd_rx,
                        reply_tx,
                    )
                })
                .map_err(|e| TrainError::WorkerDied {
                    env: k,
                    message: format!("cannot spawn the thread: {e}"),
                })?;
            workers.push(Worker {
                tx,
                rx,
                handle: Some(handle),
            });
        }
        let mut pool = EnvPool {
            workers,
            _backend: PhantomData,
        };
        let mut started = Started {
            backend: String::new(),
            states: vec![],
            physics_steps: 0,
        };
        for k in 0..pool.workers.len() {
            match pool.receive(k)? {
                Reply::Ready {
                    backend,
                    state,
                    physics_steps,
                } => {
                    started.backend = backend;
                    started.states.push(state);
                    started.physics_steps += physics_steps;
                }
                Reply::Segment(_) => {
                    return Err(TrainError::WorkerDied {
                        env: k,
                        message: "protocol error: segment before ready".into(),
                    });
                }
            }
        }
        Ok((pool, started))
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.workers.len()
    }

    fn receive(&mut self, k: usize) -> Result<Reply, TrainError> {
        match self.workers[k].rx.recv() {
            Ok(r) => r,
            Err(_) => {
                let message = match self.workers[k].handle.take().map(|h| h.join()) {
                    Some(Err(payload)) => panic_message(payload.as_ref()),
                    _ => "the worker's channel closed".to_string(),
                };
                Err(TrainError::WorkerDied { env: k, message })
            }
        }
    }

    /// Collects `n_steps` transitions in every environment with `policy` (frozen), in parallel.
    /// Returns the segments in environment order.
    ///
    /// # Errors
    /// The first failing environment's [`TrainError`] (in environment order).
    pub fn collect(
        &mut self,
        policy: Arc<GaussianMlp>,
        n_steps: usize,
    ) -> Result<Vec<Segment>, TrainError> {
        for (k, w) in self.workers.iter().enumerate() {
            if w.tx
                .send(Command::Collect {
                    policy: policy.clone(),
                    n_steps,
                })
                .is_err()
            {
                return Err(TrainError::WorkerDied {
                    env: k,
                    message: "the worker's channel closed".into(),
                });
            }
        }
        let mut out = Vec::with_capacity(self.workers.len());
        let mut first_err = None;
        for k in 0..self.workers.len() {
            match self.receive(k) {
                Ok(Reply::Segment(s)) => out.push(*s),
                Ok(Reply::Ready { .. }) => {
                    first_err.get_or_insert(TrainError::WorkerDied {
                        env: k,
                        message: "protocol error: ready during collection".into(),
                    });
                }
                Err(e) => {
                    first_err.get_or_insert(e);
                }
            }
        }
        match first_err {
            Some(e) => Err(e),
            None => Ok(out),
        }
    }
}

impl<B: PhysicsBackend + 'static> Drop for EnvPool<B> {
    fn drop(&mut self) {
        for w in &self.workers {
            let _ = w.tx.send(Command::Shutdown);
        }
        for w in &mut self.workers {
            if let Some(h) = w.handle.take() {
                let _ = h.join();
            }
        }
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        format!("panicked: {s}")
    } else if let Some(s) = payload.downcast_ref::<String>() {
        format!("panicked: {s}")
    } else {
        "panicked".to_string()
    }
}

/// A backend factory behind a trait object, for rebuilding randomised episodes.
type DynFactory<B> = dyn Fn(&Scene) -> Result<B, BackendError> + Send + Sync;

/// What a randomising slot rebuilds its env from at every reset.
struct Randomizer<B> {
    factory: Arc<DynFactory<B>>,
    base: Scene,
    spec: EnvSpec,
    ranges: DomainRandomization,
}

/// Salt of the randomisation seed, so the sampled dynamics are independent of the reset noise
/// drawn from the same episode seed.
const RANDOMIZATION_SALT: u64 = 0x5EED_D0A1_2A4D_0415;

/// One environment's episode bookkeeping inside its worker.
struct Slot<B: PhysicsBackend> {
    k: usize,
    seed: u64,
    env: Env<B>,
    randomizer: Option<Randomizer<B>>,
    rng: ChaCha8Rng,
    episode: u64,
    actions: Vec<f64>,
    obs: Vec<f64>,
    episode_return: f64,
    episode_length: u64,
    /// `info.physics_steps` after the last step or reset (physics steps since the episode's reset).
    episode_physics: u64,
}

impl<B: PhysicsBackend> Slot<B> {
    fn state(&self) -> EnvState {
        EnvState {
            episode: self.episode,
            actions: self.actions.clone(),
            observation: self.obs.clone(),
            episode_return: self.episode_return,
            episode_length: self.episode_length,
            rng: RngState::capture(&self.rng),
        }
    }

    /// Resets to the start of episode `self.episode`; returns the settling physics steps.
    fn reset(&mut self) -> Result<u64, TrainError> {
        let episode_seed = episode_seed(self.seed, self.k, self.episode);
        if let Some(r) = &self.randomizer {
            let (scene, imu) = r.ranges.sample(
                &r.base,
                r.spec.episode.imu,
                episode_seed ^ RANDOMIZATION_SALT,
            )?;
            let backend = (r.factory)(&scene).map_err(|source| TrainError::Backend {
                env: self.k,
                source,
            })?;
            let mut env = Env::new(backend, &scene, &r.spec)?;
            env.set_imu_noise(imu)?;
            self.env = env;
        }
        let (obs, info) = self
            .env
            .reset(episode_seed)
            .map_err(|source| TrainError::Env {
                env: self.k,
                source,
            })?;
        self.obs.clear();
        self.obs.extend_from_slice(&obs);
        self.actions.clear();
        self.episode_return = 0.0;
        self.episode_length = 0;
        self.episode_physics = info.physics_steps;
        Ok(info.physics_steps)
    }

    fn restore(&mut self, state: EnvState) -> Result<(), TrainError> {
        let act_dim = self.env.action_space().action_dim();
        self.episode = state.episode;
        self.reset()?;
        let steps = state.actions.len() / act_dim;
        for a in state.actions.chunks_exact(act_dim) {
            let out = self.env.step(a).map_err(|source| TrainError::Env {
                env: self.k,
                source,
            })?;
            self.episode_physics = out.info.physics_steps;
            self.obs.clear();
            self.obs.extend_from_slice(&out.observation);
        }
        let same = self.obs.len() == state.observation.len()
            && self
                .obs
                .iter()
                .zip(&state.observation)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        if !same || !state.actions.len().is_multiple_of(act_dim) {
            return Err(TrainError::ReplayMismatch {
                env: self.k,
                episode: state.episode,
                steps: steps as u64,
                expected: state.observation,
                got: self.obs.clone(),
            });
        }
        self.actions = state.actions;
        self.episode_return = state.episode_return;
        self.episode_length = state.episode_length;
        self.rng =
            state
                .rng
                .restore()
                .ok_or_else(|| crate::error::CheckpointError::Inconsistent {
                    path: "<checkpoint>".into(),
                    field: format!("envs[{}].rng", self.k),
                    reason: "malformed generator state".into(),
                })?;
        Ok(())
    }

    fn collect(
        &mut self,
        policy: &GaussianMlp,
        n_steps: usize,
        scratch: &mut ActScratch,
    ) -> Result<Segment, TrainError> {
        let t0 = Instant::now();
        let (od, ad) = (policy.observation_dim(), policy.action_dim());
        let k = self.k;
        let mut seg = Segment {
            obs: vec![0.0; n_steps * od],
            raw_obs: Vec::with_capacity(n_steps * od),
            actions: vec![0.0; n_steps * ad],
            log_probs: Vec::with_capacity(n_steps),
            values: Vec::with_capacity(n_steps),
            rewards: Vec::with_capacity(n_steps),
            terminated: Vec::with_capacity(n_steps),
            truncated: Vec::with_capacity(n_steps),
            terminal_values: Vec::with_capacity(n_steps),
            last_value: 0.0,
            episodes: vec![],
            physics_steps: 0,
            state: self.state(),
            busy_seconds: 0.0,
        };
        for t in 0..n_steps {
            seg.raw_obs.extend_from_slice(&self.obs);
            let (norm, action) = (
                &mut seg.obs[t * od..(t + 1) * od],
                &mut seg.actions[t * ad..(t + 1) * ad],
            );
            let out = policy
                .sample(&self.obs, &mut self.rng, scratch, norm, action)
                .map_err(|source| TrainError::Policy { env: k, source })?;
            seg.log_probs.push(out.log_prob);
            seg.values.push(out.value);
            let step = self
                .env
                .step(action)
                .map_err(|source| TrainError::Env { env: k, source })?;
            seg.physics_steps += step.info.physics_steps.saturating_sub(self.episode_physics);
            self.episode_physics = step.info.physics_steps;
            self.actions.extend_from_slice(action);
            self.episode_return += step.reward;
            self.episode_length += 1;
            seg.rewards.push(step.reward);
            seg.terminated.push(step.terminated);
            seg.truncated.push(step.truncated);
            seg.terminal_values.push(if step.truncated {
                policy
                    .value(&step.observation, scratch)
                    .map_err(|source| TrainError::Policy { env: k, source })?
            } else {
                0.0
            });
            if step.terminated || step.truncated {
                seg.episodes.push(EpisodeRecord {
                    env: k,
                    episode: self.episode,
                    episode_return: self.episode_return,
                    length: self.episode_length,
                    distance_m: step.info.forward_distance_m,
                    passed: step.info.passed,
                    terminated: step.terminated,
                });
                self.episode += 1;
                seg.physics_steps += self.reset()?;
            } else {
                self.obs.clear();
                self.obs.extend_from_slice(&step.observation);
            }
        }
        seg.last_value = policy
            .value(&self.obs, scratch)
            .map_err(|source| TrainError::Policy { env: k, source })?;
        seg.state = self.state();
        seg.busy_seconds = t0.elapsed().as_secs_f64();
        Ok(seg)
    }
}

#[allow(clippy::too_many_arguments)]
fn worker_main<B, F>(
    k: usize,
    seed: u64,
    factory: Arc<F>,
    scene: Scene,
    spec: EnvSpec,
    randomization: DomainRandomization,
    expected_backend: Option<String>,
    state: Option<EnvState>,
    commands: Receiver<Command>,
    replies: Sender<Result<Reply, TrainError>>,
) where
    B: PhysicsBackend + 'static,
    F: Fn(&Scene) -> Result<B, BackendError> + Send + Sync + 'static,
{
    let start = || -> Result<(Slot<B>, u64), TrainError> {
        let backend = factory(&scene).map_err(|source| TrainError::Backend { env: k, source })?;
        if let Some(expected) = expected_backend
            .as_ref()
            .filter(|e| backend.name() != e.as_str())
        {
            return Err(TrainError::Checkpoint(
                crate::error::CheckpointError::Mismatch {
                    field: "backend".into(),
                    checkpoint: expected.clone(),
                    requested: backend.name().into(),
                },
            ));
        }
        let env = Env::new(backend, &scene, &spec)?;
        let randomizer = (!randomization.is_identity()).then(|| Randomizer {
            factory: factory.clone() as Arc<DynFactory<B>>,
            base: scene.clone(),
            spec: spec.clone(),
            ranges: randomization,
        });
        let mut slot = Slot {
            k,
            seed,
            env,
            randomizer,
            rng: stream(seed, STREAM_ENV0 + k as u64),
            episode: 0,
            actions: vec![],
            obs: vec![],
            episode_return: 0.0,
            episode_length: 0,
            episode_physics: 0,
        };
        let physics = match state {
            None => slot.reset()?,
            Some(s) => {
                slot.restore(s)?;
                0
            }
        };
        Ok((slot, physics))
    };
    let mut slot = match start() {
        Ok((slot, physics_steps)) => {
            let ready = Reply::Ready {
                backend: slot.env.backend().name().to_string(),
                state: slot.state(),
                physics_steps,
            };
            if replies.send(Ok(ready)).is_err() {
                return;
            }
            slot
        }
        Err(e) => {
            let _ = replies.send(Err(e));
            return;
        }
    };
    let mut scratch = ActScratch::default();
    while let Ok(cmd) = commands.recv() {
        match cmd {
            Command::Collect { policy, n_steps } => {
                let r = slot
                    .collect(&policy, n_steps, &mut scratch)
                    .map(|s| Reply::Segment(Box::new(s)));
                let failed = r.is_err();
                if replies.send(r).is_err() || failed {
                    return;
                }
            }
            Command::Shutdown => return,
        }
    }
}
