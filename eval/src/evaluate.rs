//! Deterministic evaluation of policies (trained ones in mean mode, or the open-loop trot) over
//! seeded noisy starts, with the obstacle crossing time ([`crossing`](crate::crossing)).
//!
//! Every episode starts from `reset(seed)` for seeds `first_seed..first_seed + episodes` with the
//! evaluation start noise ([`InitNoiseSpec::evaluation`]: up to 2 mm of position, 0.02 rad of yaw,
//! 0.01 rad per joint), as the main job and the transfer report do, in the env spec the policy was
//! trained in (the trot: the configuration's env spec).
//!
//! ```
//! use rat_core::engine::EngineId;
//! use rat_core::spec::{EnvSpec, Scene};
//! use rat_eval::evaluate::{EvalConfig, evaluate};
//! use rat_eval::policy::PolicySource;
//! let registry = rat_eval::registry::builtin();
//! let cfg = EvalConfig {
//!     engine: EngineId::Rapier,
//!     scene: Scene::shipped("flat").unwrap(),
//!     env: EnvSpec::shipped(),
//!     episodes: 2,
//!     first_seed: 0,
//!     rl_steps: Some(8),
//!     threads: 2,
//! };
//! let rows = evaluate(&registry, &[PolicySource::trot()], &cfg).unwrap();
//! assert_eq!(rows[0].per_episode.len(), 2);
//! assert!(rows[0].mean_distance_m > 0.0);
//! ```

use crate::crossing::{Crossing, crossing, gait_start_s};
use crate::error::EvalError;
use crate::jobs::{self, Engines};
use crate::policy::PolicySource;
use crate::stats::{mean_if_any, mean_std, rate};
use rat_core::backend::PhysicsBackend;
use rat_core::engine::{EngineId, Registry};
use rat_core::env::Env;
use rat_core::rollout::{EpisodeEnd, rollout};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, InitNoiseSpec, Scene};
use serde::Serialize;

/// One evaluated episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalEpisode {
    /// Reset seed.
    pub seed: u64,
    /// Crossed the finish line.
    pub passed: bool,
    /// Ended in a fall.
    pub fell: bool,
    /// Forward distance (m).
    pub distance_m: f64,
    /// Sum of rewards.
    pub episode_return: f64,
    /// Mean forward speed, distance over simulated time (m/s).
    pub mean_speed_mps: f64,
    /// Simulated seconds of walking (s).
    pub sim_seconds: f64,
    /// RL steps.
    pub rl_steps: u64,
    /// Obstacle contacts (terrains with obstacles).
    pub crossing: Option<Crossing>,
}

/// The figures of one policy over its episodes on one engine and terrain.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalStats {
    /// Policy label.
    pub policy: String,
    /// RL steps of training behind it (`None` for the trot).
    pub trained_rl_steps: Option<u64>,
    /// Engine.
    pub backend: EngineId,
    /// Terrain.
    pub terrain: String,
    /// Episodes (their seeds are in `per_episode`).
    pub episodes: usize,
    /// Fraction that crossed the finish line.
    pub pass_rate: f64,
    /// Fraction that fell.
    pub fall_rate: f64,
    /// Mean forward distance (m).
    pub mean_distance_m: f64,
    /// Its population standard deviation over episodes (m).
    pub std_distance_m: f64,
    /// Mean return.
    pub mean_return: f64,
    /// Its population standard deviation over episodes.
    pub std_return: f64,
    /// Mean crossing time of the passing episodes (s), if any passed and touched an obstacle.
    pub mean_crossing_s: Option<f64>,
    /// Longest crossing time of the passing episodes (s).
    pub max_crossing_s: Option<f64>,
    /// Every episode.
    pub per_episode: Vec<EvalEpisode>,
}

impl EvalStats {
    /// Mean of the episodes' mean speeds (m/s).
    pub fn mean_speed_mps(&self) -> f64 {
        crate::stats::mean(
            &self
                .per_episode
                .iter()
                .map(|e| e.mean_speed_mps)
                .collect::<Vec<_>>(),
        )
    }

    /// Every episode's forward distance (m).
    pub fn distances_m(&self) -> Vec<f64> {
        self.per_episode.iter().map(|e| e.distance_m).collect()
    }
}

/// Summarises the episodes of `policy` on `engine` and `terrain` (see [`stats`](crate::stats) for
/// empty input).
pub fn stats(
    policy: &PolicySource,
    engine: EngineId,
    terrain: &str,
    eps: Vec<EvalEpisode>,
) -> EvalStats {
    let d: Vec<f64> = eps.iter().map(|e| e.distance_m).collect();
    let r: Vec<f64> = eps.iter().map(|e| e.episode_return).collect();
    let (md, sd) = mean_std(&d);
    let (mr, sr) = mean_std(&r);
    let c: Vec<f64> = eps
        .iter()
        .filter_map(|e| e.crossing.and_then(|c| c.crossing_s))
        .collect();
    EvalStats {
        policy: policy.label.clone(),
        trained_rl_steps: policy.trained_rl_steps(),
        backend: engine,
        terrain: terrain.to_string(),
        episodes: eps.len(),
        pass_rate: rate(eps.iter().filter(|e| e.passed).count(), eps.len()),
        fall_rate: rate(eps.iter().filter(|e| e.fell).count(), eps.len()),
        mean_distance_m: md,
        std_distance_m: sd,
        mean_return: mr,
        std_return: sr,
        mean_crossing_s: mean_if_any(&c),
        max_crossing_s: c.iter().copied().reduce(f64::max),
        per_episode: eps,
    }
}

/// The scene an evaluation of a policy runs in: `scene` with the env spec `env` (the policy's,
/// [`PolicySource::env_spec`]), the evaluation start noise and, if given, `rl_steps` per episode.
///
/// # Errors
/// [`EvalError::Spec`] when the specs are invalid.
pub fn episode_scene(
    scene: &Scene,
    mut env: EnvSpec,
    rl_steps: Option<u32>,
) -> Result<CompiledScene, EvalError> {
    env.episode.init_noise = InitNoiseSpec::evaluation();
    if let Some(n) = rl_steps {
        env.episode.max_rl_steps = n;
    }
    Ok(CompiledScene::new(scene.clone(), env)?)
}

/// Runs one traced episode of `policy` from seed `seed` on `env` (built from a scene of
/// [`episode_scene`]); the trace stays in `env` for the caller ([`gait`](crate::gait)).
///
/// # Errors
/// [`EvalError`] from the env or the policy.
pub fn run_episode<B: PhysicsBackend>(
    env: &mut Env<B>,
    policy: &PolicySource,
    seed: u64,
) -> Result<EvalEpisode, EvalError> {
    env.set_tracing(true);
    let mut p = policy.instantiate();
    let summary = rollout(env, p.as_mut(), seed, None)?;
    let trace = env.trace().unwrap_or(&[]);
    let crossing = if env.terrain().obstacles.is_empty() {
        None
    } else {
        crossing(env.model(), env.terrain(), trace, gait_start_s(trace))
    };
    Ok(EvalEpisode {
        seed,
        passed: summary.passed,
        fell: summary
            .termination
            .as_ref()
            .is_some_and(EpisodeEnd::is_fall),
        distance_m: summary.distance_m,
        episode_return: summary.episode_return,
        mean_speed_mps: summary.mean_speed_mps,
        sim_seconds: summary.sim_seconds,
        rl_steps: summary.rl_steps,
        crossing,
    })
}

/// [`run_episode`] on `env` (of `engine`), its error naming the policy, engine, terrain and seed
/// ([`EvalError::Episode`]).
///
/// # Errors
/// [`EvalError::Episode`] around [`run_episode`]'s error.
pub(crate) fn run_named_episode<B: PhysicsBackend>(
    env: &mut Env<B>,
    engine: EngineId,
    policy: &PolicySource,
    seed: u64,
) -> Result<EvalEpisode, EvalError> {
    run_episode(env, policy, seed).map_err(|source| EvalError::Episode {
        policy: policy.label.clone(),
        engine,
        terrain: env.terrain().name.clone(),
        seed,
        source: Box::new(source),
    })
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    /// Engine.
    pub engine: EngineId,
    /// Robot and terrain.
    pub scene: Scene,
    /// The env spec of the trot (policy files bring their own).
    pub env: EnvSpec,
    /// Episodes per policy (seeds `first_seed..first_seed + episodes`), at least 1.
    pub episodes: usize,
    /// The first reset seed (0 by default; a disjoint range, e.g. 1000, selects a snapshot
    /// without looking at the seeds it is then reported on).
    pub first_seed: u64,
    /// RL steps per episode (`None`: the policy's env spec, 200).
    pub rl_steps: Option<u32>,
    /// Worker threads.
    pub threads: usize,
}

/// `Err` for zero episodes.
pub(crate) fn check_episodes(episodes: usize) -> Result<(), EvalError> {
    if episodes == 0 {
        return Err(EvalError::Config {
            field: "episodes",
            value: "0".into(),
            reason: "at least one episode per policy",
        });
    }
    Ok(())
}

/// Evaluates every policy with the engines of `registry`; one row per policy, in the order of
/// `policies`. Episodes run in parallel on `cfg.threads` workers ([`jobs`]).
///
/// # Errors
/// [`EvalError::Config`] for zero episodes; [`EvalError`] from the engine, env or a policy.
pub fn evaluate(
    registry: &Registry,
    policies: &[PolicySource],
    cfg: &EvalConfig,
) -> Result<Vec<EvalStats>, EvalError> {
    check_episodes(cfg.episodes)?;
    registry.get(cfg.engine)?;
    let scenes = policies
        .iter()
        .map(|p| episode_scene(&cfg.scene, p.env_spec(&cfg.env), cfg.rl_steps))
        .collect::<Result<Vec<_>, _>>()?;
    let jobs: Vec<(usize, u64)> = (0..policies.len())
        .flat_map(|p| (0..cfg.episodes as u64).map(move |s| (p, cfg.first_seed + s)))
        .collect();
    let engines = Engines::new(registry);
    let episodes = jobs::run(&engines, cfg.threads, &jobs, |w, _, &(p, seed)| {
        run_named_episode(
            w.env(cfg.engine, &scenes[p])?,
            cfg.engine,
            &policies[p],
            seed,
        )
    })?;
    let mut per_policy: Vec<Vec<EvalEpisode>> = vec![vec![]; policies.len()];
    for (e, &(p, _)) in episodes.into_iter().zip(&jobs) {
        per_policy[p].push(e);
    }
    Ok(policies
        .iter()
        .zip(per_policy)
        .map(|(p, e)| stats(p, cfg.engine, &cfg.scene.terrain.name, e))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::tables::evaluation_markdown;

    #[test]
    fn stats_aggregate_episodes() {
        let ep = |seed, passed, d: f64, c: Option<f64>| EvalEpisode {
            seed,
            passed,
            fell: !passed,
            distance_m: d,
            episode_return: 10.0 * d,
            mean_speed_mps: d / 18.8,
            sim_seconds: 18.8,
            rl_steps: 200,
            crossing: c.map(|c| Crossing {
                first_touch_s: 1.0,
                last_touch_s: 1.0 + c,
                crossing_s: passed.then_some(c),
                finish_s: None,
            }),
        };
        let s = stats(
            &PolicySource::trot(),
            EngineId::Mujoco,
            "planks",
            vec![
                ep(0, true, 2.0, Some(4.0)),
                ep(1, false, 0.5, Some(9.0)),
                ep(2, true, 1.5, Some(5.0)),
            ],
        );
        assert!((s.pass_rate - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.fall_rate - 1.0 / 3.0).abs() < 1e-12);
        assert!((s.mean_distance_m - 4.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.mean_crossing_s, Some(4.5));
        assert_eq!(s.max_crossing_s, Some(5.0));
        assert_eq!(s.distances_m(), vec![2.0, 0.5, 1.5]);
        assert!((s.mean_speed_mps() - 4.0 / 3.0 / 18.8).abs() < 1e-12);
        assert!(evaluation_markdown(&[s]).contains("| trot | - | planks | 3 | 0.67 | 0.33 |"));
    }

    #[test]
    fn zero_episodes_are_refused() {
        let cfg = EvalConfig {
            engine: EngineId::Rapier,
            scene: Scene::shipped("flat").unwrap(),
            env: EnvSpec::shipped(),
            episodes: 0,
            first_seed: 0,
            rl_steps: None,
            threads: 1,
        };
        let e = evaluate(&Registry::empty(), &[PolicySource::trot()], &cfg).unwrap_err();
        assert!(
            matches!(
                e,
                EvalError::Config {
                    field: "episodes",
                    ..
                }
            ),
            "{e}"
        );
    }
}
