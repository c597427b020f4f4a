//! K environments, each on its own worker thread, collecting rollouts in parallel.
//!
//! Each worker builds its own backend with the user's factory (inside its thread, so a backend
//! never moves between threads after construction; a backend that is itself a proxy to a worker
//! process, as PyBullet's, works the same way), wraps it in an [`Env`](rat_core::env::Env), and
//! keeps its episode going across collections ([`factory`] is the only code that calls the
//! factory). For a collection the trainer lends every worker a frozen copy of the policy and its
//! environment's [`Segment`] of the rollout buffer; each worker then runs `n_steps` transitions on
//! its own (the policy's forward pass included, so the workers do not synchronise per step), writes
//! them into the segment and sends it back with a [`Collected`] report. The trainer receives the
//! segments in environment order.
//!
//! # Determinism
//!
//! A worker's transitions depend only on the policy it was sent, its environment's state and its
//! own random stream (`STREAM_ENV0 + k` of the run seed, see [`rng`](crate::rng)); episode reset
//! seeds are [`episode_seed`](crate::rng::episode_seed)`(seed, k, episode)`. No result depends on
//! which thread finishes first.
//!
//! # Domain randomisation
//!
//! With a non-identity [`DomainRandomization`](rat_core::randomization::DomainRandomization) every
//! reset samples a perturbed scene and IMU from the episode seed (salted), builds a fresh backend
//! for it with the factory and a fresh env; episodes stay a function of (run seed, environment,
//! episode number), so randomised training is as reproducible and resumable as plain training.
//!
//! # Resuming an episode
//!
//! Engine states are not serialisable in general, so an environment's [`EnvState`] stores its
//! current episode instead: the episode number and every action since the reset. Restoring resets
//! the env with the episode's seed and replays the actions; since backends are deterministic (a
//! conformance requirement), this reproduces the state bit for bit, which is checked against the
//! saved observation ([`TrainError::ReplayMismatch`] otherwise).

pub(crate) mod factory;
mod slot;

use crate::buffer::{RolloutBuffer, Segment};
use crate::error::{NetworkError, TrainError};
use crate::gaussian::GaussianMlp;
use crate::state::{EnvState, EpisodeRecord};
use factory::EnvBuilder;
use rat_core::backend::PhysicsBackend;
use rat_core::spec::Scene;
use slot::{WorkerStart, worker_main};
use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SendError, Sender, channel};
use std::thread::JoinHandle;

/// What happened in one environment during a collection, besides the transitions written into its
/// segment.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Collected {
    /// Episodes finished during the collection.
    pub(crate) episodes: Vec<EpisodeRecord>,
    /// Physics steps simulated (settling after resets included).
    pub(crate) physics_steps: u64,
    /// The environment's state after the collection.
    pub(crate) state: EnvState,
    /// Wall-clock time the worker spent on the collection (s).
    pub(crate) busy_seconds: f64,
}

enum Command {
    Collect {
        policy: Arc<GaussianMlp>,
        segment: Box<Segment>,
    },
    Shutdown,
}

enum Reply {
    Ready {
        backend: String,
        state: EnvState,
        physics_steps: u64,
    },
    Collected {
        segment: Box<Segment>,
        report: Collected,
    },
}

struct Worker {
    tx: Sender<Command>,
    rx: Receiver<Result<Reply, TrainError>>,
    handle: Option<JoinHandle<()>>,
}

/// How the environments start.
#[derive(Debug, Clone)]
pub(crate) enum Start {
    /// Fresh episodes (episode 0 of every environment).
    Fresh,
    /// The saved states of a checkpoint, one per environment.
    Restore(Vec<EnvState>),
}

/// What a started pool reports.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Started {
    /// Backend name (`PhysicsBackend::name`).
    pub(crate) backend: String,
    /// Every environment's state.
    pub(crate) states: Vec<EnvState>,
    /// Physics steps simulated by fresh resets (0 when restoring: replayed steps were counted by
    /// the run that made the checkpoint).
    pub(crate) physics_steps: u64,
}

/// K environments on K worker threads.
pub(crate) struct EnvPool<B: PhysicsBackend + 'static> {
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
    /// its env on `scene` with `builder` (see [`factory`]) and starts or restores its episode. With
    /// `expected_backend`, a backend of another name is refused before anything is replayed.
    ///
    /// # Errors
    /// [`TrainError::Backend`] if a factory fails, [`TrainError::Spec`] if the env cannot be built
    /// (or a randomised scene is invalid),
    /// [`CheckpointError::Mismatch`](crate::error::CheckpointError::Mismatch) for an unexpected
    /// backend, [`TrainError::Env`] if a reset fails, [`TrainError::ReplayMismatch`] if a restored
    /// episode does not replay to its saved observation, [`TrainError::WorkerDied`] if a worker
    /// panics.
    pub(crate) fn start(
        builder: EnvBuilder<B>,
        scene: &Scene,
        seed: u64,
        num_envs: usize,
        expected_backend: Option<String>,
        start: Start,
    ) -> Result<(EnvPool<B>, Started), TrainError> {
        let builder = Arc::new(builder);
        let states: Vec<Option<EnvState>> = match start {
            Start::Fresh => vec![None; num_envs],
            Start::Restore(s) => s.into_iter().map(Some).collect(),
        };
        let mut workers = Vec::with_capacity(states.len());
        for (k, state) in states.into_iter().enumerate() {
            let (tx, cmd_rx) = channel();
            let (reply_tx, rx) = channel();
            let start = WorkerStart {
                k,
                seed,
                builder: builder.clone(),
                scene: scene.clone(),
                expected_backend: expected_backend.clone(),
                state,
            };
            let handle = std::thread::Builder::new()
                .name(format!("rat-env-{k}"))
                .spawn(move || worker_main(start, cmd_rx, reply_tx))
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
                Reply::Collected { .. } => {
                    return Err(TrainError::WorkerDied {
                        env: k,
                        message: "protocol error: segment before ready".into(),
                    });
                }
            }
        }
        Ok((pool, started))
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

    /// Collects `buffer.n_steps()` transitions in every environment with `policy` (frozen), in
    /// parallel, into the environment's segment of `buffer`. Returns the reports in environment
    /// order. After an error the buffer keeps its shape, its content is undefined.
    ///
    /// # Errors
    /// The first failing environment's [`TrainError`] (in environment order);
    /// [`TrainError::Network`] if the buffer has another number of environments than the pool.
    pub(crate) fn collect(
        &mut self,
        policy: Arc<GaussianMlp>,
        buffer: &mut RolloutBuffer,
    ) -> Result<Vec<Collected>, TrainError> {
        let n = self.workers.len();
        if buffer.num_envs() != n {
            return Err(NetworkError::InputShape {
                expected: n,
                got: buffer.num_envs(),
            }
            .into());
        }
        let mut first_err = None;
        let mut sent = vec![false; n];
        for (k, w) in self.workers.iter().enumerate() {
            let segment = Box::new(std::mem::take(&mut buffer.segments_mut()[k]));
            let command = Command::Collect {
                policy: policy.clone(),
                segment,
            };
            match w.tx.send(command) {
                Ok(()) => sent[k] = true,
                Err(SendError(command)) => {
                    if let Command::Collect { segment, .. } = command {
                        buffer.segments_mut()[k] = *segment;
                    }
                    first_err.get_or_insert(TrainError::WorkerDied {
                        env: k,
                        message: "the worker's channel closed".into(),
                    });
                }
            }
        }
        let mut out = Vec::with_capacity(n);
        for k in (0..n).filter(|&k| sent[k]) {
            match self.receive(k) {
                Ok(Reply::Collected { segment, report }) => {
                    buffer.segments_mut()[k] = *segment;
                    out.push(report);
                }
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
            Some(e) => {
                // Segments lost with a failed worker are replaced, so that the buffer keeps its shape.
                let (n_steps, empty) = (buffer.n_steps(), buffer.empty_segment());
                for s in buffer.segments_mut() {
                    if s.n_steps() != n_steps {
                        *s = empty.clone();
                    }
                }
                Err(e)
            }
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
