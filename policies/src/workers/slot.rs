//! One environment inside its worker thread: its episode bookkeeping, resets, the replay of a
//! checkpointed episode, and the collection of a segment.

use super::factory::EnvBuilder;
use super::{Collected, Command, Reply};
use crate::buffer::Segment;
use crate::error::{CheckpointError, NetworkError, TrainError};
use crate::gaussian::{ActScratch, GaussianMlp};
use crate::rng::{RngState, STREAM_ENV0, episode_seed, stream};
use crate::state::{EnvState, EpisodeRecord};
use rand_chacha::ChaCha8Rng;
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::spec::Scene;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender};
use std::time::Instant;

/// One environment's episode bookkeeping inside its worker.
struct Slot<B: PhysicsBackend> {
    k: usize,
    seed: u64,
    env: Env<B>,
    builder: Arc<EnvBuilder<B>>,
    /// The scene randomised episodes are sampled around.
    base: Scene,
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
        if let Some(env) = self.builder.randomized(self.k, &self.base, episode_seed)? {
            self.env = env;
        }
        let (obs, info) = self
            .env
            .reset(episode_seed)
            .map_err(|source| TrainError::Env {
                env: self.k,
                episode: self.episode,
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
                episode: self.episode,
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
        self.rng = state
            .rng
            .restore()
            .ok_or_else(|| CheckpointError::Inconsistent {
                path: "<checkpoint>".into(),
                field: format!("envs[{}].rng", self.k),
                reason: "malformed generator state".into(),
            })?;
        Ok(())
    }

    /// Fills `seg` with its `n_steps` transitions under `policy` and reports what happened.
    fn collect(
        &mut self,
        policy: &GaussianMlp,
        seg: &mut Segment,
        scratch: &mut ActScratch,
    ) -> Result<Collected, TrainError> {
        let t0 = Instant::now();
        let (od, ad, n_steps) = (policy.observation_dim(), policy.action_dim(), seg.n_steps());
        if seg.obs.len() != n_steps * od || seg.actions.len() != n_steps * ad {
            return Err(NetworkError::InputShape {
                expected: n_steps * od,
                got: seg.obs.len(),
            }
            .into());
        }
        let k = self.k;
        let (mut episodes, mut physics_steps) = (vec![], 0);
        for t in 0..n_steps {
            seg.raw_obs[t * od..(t + 1) * od].copy_from_slice(&self.obs);
            let (norm, action) = (
                &mut seg.obs[t * od..(t + 1) * od],
                &mut seg.actions[t * ad..(t + 1) * ad],
            );
            let out = policy
                .sample(&self.obs, &mut self.rng, scratch, norm, action)
                .map_err(|source| TrainError::Policy { env: k, source })?;
            seg.log_probs[t] = out.log_prob;
            seg.values[t] = out.value;
            let step = self.env.step(action).map_err(|source| TrainError::Env {
                env: k,
                episode: self.episode,
                source,
            })?;
            physics_steps += step.info.physics_steps.saturating_sub(self.episode_physics);
            self.episode_physics = step.info.physics_steps;
            self.actions.extend_from_slice(action);
            self.episode_return += step.reward;
            self.episode_length += 1;
            seg.rewards[t] = step.reward;
            seg.terminated[t] = step.terminated;
            seg.truncated[t] = step.truncated;
            seg.terminal_values[t] = if step.truncated {
                policy
                    .value(&step.observation, scratch)
                    .map_err(|source| TrainError::Policy { env: k, source })?
            } else {
                0.0
            };
            if step.terminated || step.truncated {
                episodes.push(EpisodeRecord {
                    env: k,
                    episode: self.episode,
                    episode_return: self.episode_return,
                    length: self.episode_length,
                    distance_m: step.info.forward_distance_m,
                    passed: step.info.passed,
                    terminated: step.terminated,
                });
                self.episode += 1;
                physics_steps += self.reset()?;
            } else {
                self.obs.clear();
                self.obs.extend_from_slice(&step.observation);
            }
        }
        seg.last_value = policy
            .value(&self.obs, scratch)
            .map_err(|source| TrainError::Policy { env: k, source })?;
        Ok(Collected {
            episodes,
            physics_steps,
            state: self.state(),
            busy_seconds: t0.elapsed().as_secs_f64(),
        })
    }
}

/// What a worker thread is started with.
pub(super) struct WorkerStart<B> {
    pub(super) k: usize,
    pub(super) seed: u64,
    pub(super) builder: Arc<EnvBuilder<B>>,
    pub(super) scene: Scene,
    pub(super) expected_backend: Option<String>,
    pub(super) state: Option<EnvState>,
}

/// The body of environment `start.k`'s worker thread: builds the env, starts or restores its
/// episode, reports ready, then serves collections until shut down or the first error.
pub(super) fn worker_main<B: PhysicsBackend + 'static>(
    start: WorkerStart<B>,
    commands: Receiver<Command>,
    replies: Sender<Result<Reply, TrainError>>,
) {
    let WorkerStart {
        k,
        seed,
        builder,
        scene,
        expected_backend,
        state,
    } = start;
    let begin = || -> Result<(Slot<B>, u64), TrainError> {
        let env = builder.build(k, &scene, expected_backend.as_deref())?;
        let mut slot = Slot {
            k,
            seed,
            env,
            builder: builder.clone(),
            base: scene.clone(),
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
    let mut slot = match begin() {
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
            Command::Collect {
                policy,
                mut segment,
            } => {
                let r = slot
                    .collect(&policy, &mut segment, &mut scratch)
                    .map(|report| Reply::Collected { segment, report });
                let failed = r.is_err();
                if replies.send(r).is_err() || failed {
                    return;
                }
            }
            Command::Shutdown => return,
        }
    }
}
