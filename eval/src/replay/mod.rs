//! Replays: one policy's rollout on several engines, recorded at a fixed frame rate and written as
//! one self-contained HTML page that plays them in 3D (the viewer of `viewer/`, its recording
//! format `rat-replay/1` as `viewer/README.md` documents it).
//!
//! - [`record`] runs the episode of seed `seed` (the evaluation start noise, as
//!   [`evaluate`](crate::evaluate) has it) on each engine with a [`Recorder`] observing the env:
//!   every body's world pose ([`PhysicsBackend::body_poses`](rat_core::backend::PhysicsBackend::body_poses)),
//!   the contact points where the engine reports them, foot heights, the IMU position, the forward
//!   distance and the actions. The recorder only reads the backend, so the recorded episode is the
//!   one an unrecorded rollout gives, bit for bit.
//! - [`page`] writes the recording in the `rat-replay/1` format, with the robot's collider shapes
//!   from the compiled [`RobotModel`](rat_core::model::RobotModel) and the terrain from its spec,
//!   into the page template (`viewer/replay.html`), atomically.
//!
//! ```
//! use rat_core::engine::EngineId;
//! use rat_core::spec::{EnvSpec, Scene};
//! use rat_eval::policy::PolicySource;
//! use rat_eval::replay::{ReplayConfig, record};
//! let cfg = ReplayConfig {
//!     engines: vec![EngineId::Rapier],
//!     rl_steps: Some(8),
//!     ..ReplayConfig::new(Scene::shipped("flat")?, EnvSpec::shipped(), PolicySource::trot())
//! };
//! let rec = record(&rat_eval::registry::builtin(), &cfg)?;
//! let run = &rec.runs[0];
//! // 8 RL steps of 47 physics steps of 2 ms: 0.752 s, a frame every 40 ms from 0.
//! assert_eq!(run.frames(), 19);
//! assert_eq!(run.body_poses.len(), 19 * rec.scene.model().bodies.len());
//! assert!(run.forward_distance_m[18] > 0.0);
//! let page = rat_eval::replay::page::html(&rec);
//! assert!(page.contains("\"format\":\"rat-replay/1\""));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod page;
mod record;

pub use record::{Recorder, ReplayEvent, RunRecording};

use crate::error::EvalError;
use crate::evaluate::episode_scene;
use crate::policy::PolicySource;
use rat_core::engine::{EngineId, Registry};
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_core::timing::Stopwatch;
use std::sync::Arc;

/// The frame rate of a replay unless told otherwise (Hz): a frame every 20 physics steps of 2 ms.
pub const DEFAULT_FRAME_RATE_HZ: f64 = 25.0;

/// What [`record`] records.
#[derive(Debug, Clone)]
pub struct ReplayConfig {
    /// The robot and terrain.
    pub scene: Scene,
    /// The env spec of the trot (a policy file acts in its own).
    pub env: EnvSpec,
    /// The policy.
    pub policy: PolicySource,
    /// The engines, one run each, in this order.
    pub engines: Vec<EngineId>,
    /// Reset seed (with the evaluation start noise).
    pub seed: u64,
    /// RL steps of the episode (`None`: the env spec's limit).
    pub rl_steps: Option<u32>,
    /// Requested frame rate (Hz): frames are taken every `round(1 / (rate * dt))` physics steps,
    /// so the recorded rate is `1 / (stride * dt)` (exactly this for 25 Hz and 2 ms).
    pub frame_rate_hz: f64,
}

impl ReplayConfig {
    /// `policy` on `scene` with `env` on every engine of the shipped order (MuJoCo, Rapier,
    /// PyBullet), seed 0, the env spec's episode length, [`DEFAULT_FRAME_RATE_HZ`].
    pub fn new(scene: Scene, env: EnvSpec, policy: PolicySource) -> ReplayConfig {
        ReplayConfig {
            scene,
            env,
            policy,
            engines: EngineId::BUILTIN.to_vec(),
            seed: 0,
            rl_steps: None,
            frame_rate_hz: DEFAULT_FRAME_RATE_HZ,
        }
    }
}

/// A recorded replay: the scene and one run per engine.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The scene the runs ran in (robot, terrain, the policy's env spec with the evaluation start
    /// noise and the episode length).
    pub scene: CompiledScene,
    /// The policy's label.
    pub policy: String,
    /// Reset seed.
    pub seed: u64,
    /// Physics steps per frame.
    pub stride: u64,
    /// The recorded frame rate (Hz): `1 / (stride * dt)`.
    pub frame_rate_hz: f64,
    /// One run per engine, in the configuration's order.
    pub runs: Vec<RunRecording>,
}

/// Records the episode of `cfg.policy` from `cfg.seed` on every engine of `cfg.engines`, the
/// engines in parallel threads (one each; the runs are independent, so the recording does not
/// depend on the threads).
///
/// # Errors
/// [`EvalError::Config`] for no engine or a frame rate that is not positive and finite, or one
/// faster than the physics; [`EvalError`] from the registry, an engine, the env or the policy.
pub fn record(registry: &Registry, cfg: &ReplayConfig) -> Result<Recording, EvalError> {
    if cfg.engines.is_empty() {
        return Err(EvalError::Config {
            field: "engines",
            value: "[]".into(),
            reason: "at least one engine",
        });
    }
    let scene = episode_scene(&cfg.scene, cfg.policy.env_spec(&cfg.env), cfg.rl_steps)?;
    let dt = scene.timestep_s();
    if !(cfg.frame_rate_hz.is_finite() && cfg.frame_rate_hz > 0.0 && cfg.frame_rate_hz * dt <= 1.0)
    {
        return Err(EvalError::Config {
            field: "frame_rate_hz",
            value: cfg.frame_rate_hz.to_string(),
            reason: "a positive rate (Hz) at most 1 / timestep",
        });
    }
    let stride = (1.0 / (cfg.frame_rate_hz * dt)).round().max(1.0);
    let stride = stride as u64;
    let model = Arc::new(scene.model().clone());
    let action_dim = scene.env().action_space.action_dim();
    let run = |engine: EngineId| -> Result<RunRecording, EvalError> {
        let compiled = registry.compile(engine, &scene)?;
        let mut env = compiled.env()?;
        env.add_observer(Recorder::new(
            engine,
            model.clone(),
            stride,
            u64::from(scene.env().episode.settle_steps),
            dt,
            scene.terrain().finish_line_x_m,
            action_dim,
        ));
        let mut policy = cfg.policy.instantiate();
        let clock = Stopwatch::start();
        let summary = rollout(&mut env, policy.as_mut(), cfg.seed, None)?;
        let (wall, cpu) = (clock.wall_seconds(), clock.cpu_seconds());
        let recorder = env
            .remove_observer::<Recorder>()
            .expect("the recorder added above");
        Ok(recorder.finish(summary, wall, cpu)?)
    };
    // One thread per engine: the runs are independent, each as it would be alone.
    let runs = std::thread::scope(|s| {
        let handles: Vec<_> = cfg
            .engines
            .iter()
            .map(|&engine| s.spawn(move || run(engine)))
            .collect();
        handles
            .into_iter()
            .enumerate()
            .map(|(job, h)| {
                h.join().unwrap_or_else(|panic| {
                    Err(EvalError::JobPanicked {
                        job,
                        message: panic
                            .downcast_ref::<String>()
                            .cloned()
                            .or_else(|| panic.downcast_ref::<&str>().map(|m| m.to_string()))
                            .unwrap_or_default(),
                    })
                })
            })
            .collect::<Result<Vec<_>, _>>()
    })?;
    Ok(Recording {
        scene,
        policy: cfg.policy.label.clone(),
        seed: cfg.seed,
        stride,
        frame_rate_hz: 1.0 / (stride as f64 * dt),
        runs,
    })
}
