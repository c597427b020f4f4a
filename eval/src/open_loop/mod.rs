//! The open-loop trot with the definitions of the authors' reference harness
//! (`scripts/authors_reference.py`), on any engine: what the faithful twin is checked against
//! (`models/reference/authors-open-loop.json`).
//!
//! One episode ([`open_loop_episode`]): the start state of the reset seed (the scene's start
//! noise), `settle_steps` physics steps on the stand command, then `rl_steps` clusters of `n_step`
//! physics steps with `a = 1` on every leg. Distance is the IMU's forward progress from the end of
//! the settle; fallen means the IMU is below `fall_height_m` above the terrain at the end of a
//! cluster; passed means the IMU crossed the terrain's finish line; stuck is neither. Unlike the
//! env's episode, nothing ends the episode at the finish line: the harness walks all clusters.
//! Posture samples ([`PostureSampler`]) are taken at every physics step from the second gait
//! cycle on.
//!
//! [`authors_placement`] moves every obstacle and the finish line 0.045 m farther, which puts them
//! where the authors' scenes have them relative to the robot's start (`docs/authors-model.md`,
//! section 16.4).
//!
//! ```
//! use rat_core::scene::CompiledScene;
//! use rat_eval::open_loop::{OpenLoopStatus, open_loop_episode};
//! // The rigid twin on Rapier (the default engine).
//! let scene = CompiledScene::shipped("flat").unwrap();
//! let compiled = rat_eval::registry::builtin()
//!     .compile(rat_core::engine::EngineId::Rapier, &scene)
//!     .unwrap();
//! let mut env = compiled.env().unwrap();
//! let ep = open_loop_episode(&mut env, 0, 20).unwrap();
//! // 20 clusters (1.9 s) walk forward but do not reach the finish line.
//! assert_eq!(ep.status, OpenLoopStatus::Stuck);
//! assert!(ep.distance_m > 0.1, "{} m", ep.distance_m);
//! // Posture samples from the second gait cycle on: every physics step, four feet.
//! let p = rat_eval::posture::PostureFigures::of(&ep.samples).unwrap();
//! assert_eq!(ep.samples.front_z.len() + ep.samples.hind_z.len(), 4 * p.samples);
//! assert!(p.hind_foot_height_m.p95 > 0.0 && p.hind_foot_height_m.p95 < 0.05);
//! ```

use crate::error::EvalError;
use crate::posture::{PostureFigures, PostureSampler, PostureSamples};
use rat_core::backend::PhysicsBackend;
use rat_core::engine::{EngineId, Registry};
use rat_core::env::Env;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, InitNoiseSpec, RobotSpec, Scene, TerrainSpec};
use serde::Serialize;

pub mod reference;
pub mod table;
pub mod targets;
pub use reference::AuthorsReference;
pub use table::{OpenLoopCell, OpenLoopPlan, OpenLoopTable};

/// Offset of the authors' obstacles relative to the shipped terrains' (m).
pub const AUTHORS_OFFSET_M: f64 = 0.045;

/// Settle steps averaged for the standing IMU height.
pub const STAND_SAMPLES: usize = 100;

/// `terrain` with every obstacle and the finish line moved [`AUTHORS_OFFSET_M`] farther.
pub fn authors_placement(mut terrain: TerrainSpec) -> TerrainSpec {
    for o in &mut terrain.obstacles {
        o.position_m[0] += AUTHORS_OFFSET_M;
    }
    terrain.finish_line_x_m += AUTHORS_OFFSET_M;
    terrain
}

/// Which digital twin of the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Twin {
    /// The tendon-driven, spring-legged twin of the authors' model (`models/robot/rat-faithful.toml`,
    /// `models/env-faithful.toml`).
    Faithful,
    /// The rigid-legged twin (`models/robot/rat.toml`, `models/env.toml`).
    Rigid,
}

impl Twin {
    /// Both twins, faithful first.
    pub const ALL: [Twin; 2] = [Twin::Faithful, Twin::Rigid];

    /// The name used on the command line and in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Twin::Faithful => "faithful",
            Twin::Rigid => "rigid",
        }
    }

    /// The twin named `name`, if any.
    pub fn parse(name: &str) -> Option<Twin> {
        Twin::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Its shipped robot and env specs.
    pub fn specs(self) -> (RobotSpec, EnvSpec) {
        match self {
            Twin::Faithful => (RobotSpec::faithful(), EnvSpec::faithful()),
            Twin::Rigid => (RobotSpec::shipped(), EnvSpec::shipped()),
        }
    }
}

impl std::fmt::Display for Twin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// `twin` on the shipped terrain `terrain` in the authors' placement, with the evaluation start
/// noise: the scene of the reference figures.
///
/// # Errors
/// [`EvalError::Spec`] for a terrain that is not shipped.
pub fn reference_scene(twin: Twin, terrain: &str) -> Result<CompiledScene, EvalError> {
    let (robot, mut env) = twin.specs();
    env.episode.init_noise = InitNoiseSpec::evaluation();
    Ok(CompiledScene::new(
        Scene {
            robot,
            terrain: authors_placement(TerrainSpec::named(terrain)?),
        },
        env,
    )?)
}

/// `starts` open-loop episodes (seeds `0..starts`) of `rl_steps` clusters on `scene` with
/// `engine`, compiled once; a new simulation per episode.
///
/// # Errors
/// [`EvalError`] from the registry (engine not built, model not supported) or an episode.
pub fn open_loop_episodes(
    registry: &Registry,
    engine: EngineId,
    scene: &CompiledScene,
    starts: u64,
    rl_steps: u32,
) -> Result<Vec<OpenLoopEpisode>, EvalError> {
    let compiled = registry.compile(engine, scene)?;
    episodes_on(scene, starts, rl_steps, || compiled.backend())
}

/// `starts` open-loop episodes (seeds `0..starts`) of `rl_steps` clusters on `scene`, each on a
/// new simulation from `new_backend` (an engine's own constructor, for its tests).
///
/// # Errors
/// [`EvalError`] from `new_backend` or an episode.
pub fn episodes_on<B: PhysicsBackend, E: Into<EvalError>>(
    scene: &CompiledScene,
    starts: u64,
    rl_steps: u32,
    mut new_backend: impl FnMut() -> Result<B, E>,
) -> Result<Vec<OpenLoopEpisode>, EvalError> {
    (0..starts)
        .map(|seed| {
            let mut env = Env::new(new_backend().map_err(Into::into)?, scene);
            open_loop_episode(&mut env, seed, rl_steps)
        })
        .collect()
}

/// How an open-loop episode ended (see the [module](self)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OpenLoopStatus {
    /// The IMU crossed the finish line and the robot did not fall.
    Passed,
    /// Neither passed nor fallen: standing somewhere before the finish line.
    Stuck,
    /// The IMU came below the fall height at the end of a cluster.
    Fallen,
}

impl std::fmt::Display for OpenLoopStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            OpenLoopStatus::Passed => "passed",
            OpenLoopStatus::Stuck => "stuck",
            OpenLoopStatus::Fallen => "fallen",
        })
    }
}

/// One open-loop episode's outcome and posture samples.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenLoopEpisode {
    /// Reset seed.
    pub seed: u64,
    /// IMU forward progress from the end of the settle (m).
    pub distance_m: f64,
    /// Distance over the gait's simulated time (m/s).
    pub speed_mps: f64,
    /// Mean IMU height over the last [`STAND_SAMPLES`] settle steps (m).
    pub imu_stand_m: f64,
    /// How it ended.
    pub status: OpenLoopStatus,
    /// Posture samples from the second gait cycle on.
    pub samples: PostureSamples,
}

/// Runs one open-loop episode of `rl_steps` clusters from `seed` on `env`'s backend (see the
/// [module](self)); the env's own loop, observers and IMU pipeline are not used.
///
/// # Errors
/// [`EvalError::Backend`] when the engine fails or diverges, [`EvalError::Kinematics`] for a foot
/// target the leg cannot reach.
pub fn open_loop_episode<B: PhysicsBackend>(
    env: &mut Env<B>,
    seed: u64,
    rl_steps: u32,
) -> Result<OpenLoopEpisode, EvalError> {
    let scene = env.scene().clone();
    let init = env.initial_state(seed);
    let mapper = scene.mapper().clone();
    let stand = scene.stand();
    let settle = scene.env().episode.settle_steps as usize;
    let n_cycle = u64::from(scene.cluster().steps_per_cycle());
    let n_step = scene.cluster().n_step();
    let terrain = scene.terrain().clone();
    let fall = scene.env().episode.fall_height_m;
    let mut sampler = PostureSampler::new(&scene);
    let b = env.backend_mut();
    b.reset(&init)?;
    b.set_joint_targets(&stand);
    let mut stand_z = 0.0;
    for i in 0..settle {
        b.step()?;
        if i + STAND_SAMPLES >= settle {
            stand_z += b.sensors()?.imu_position_world.z;
        }
    }
    let start = b.sensors()?.imu_position_world;
    let (mut k, mut last, mut passed, mut fallen) = (0u64, start, false, false);
    for _ in 0..rl_steps {
        for _ in 0..n_step {
            let m = mapper.map(k, [1.0; 4])?;
            b.set_joint_targets(&m.targets);
            b.step()?;
            k += 1;
            let f = b.sensors()?;
            last = f.imu_position_world;
            passed |= last.x >= terrain.finish_line_x_m;
            if k >= n_cycle {
                sampler.sample(b, &f)?;
            }
        }
        if last.z - terrain.height_at(last.x, last.y) < fall {
            fallen = true;
            break;
        }
    }
    let status = match (fallen, passed) {
        (true, _) => OpenLoopStatus::Fallen,
        (false, true) => OpenLoopStatus::Passed,
        (false, false) => OpenLoopStatus::Stuck,
    };
    let distance_m = last.x - start.x;
    Ok(OpenLoopEpisode {
        seed,
        distance_m,
        speed_mps: distance_m / (k as f64 * scene.timestep_s()).max(f64::MIN_POSITIVE),
        imu_stand_m: stand_z / STAND_SAMPLES.min(settle).max(1) as f64,
        status,
        samples: sampler.samples,
    })
}

/// The figures of a set of open-loop episodes on one terrain.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OpenLoopSummary {
    /// Terrain name.
    pub terrain: String,
    /// Episodes.
    pub starts: usize,
    /// Episodes passed.
    pub passed: usize,
    /// Episodes stuck.
    pub stuck: usize,
    /// Episodes fallen.
    pub fallen: usize,
    /// Mean distance (m).
    pub distance_mean_m: f64,
    /// Smallest distance (m).
    pub distance_min_m: f64,
    /// Largest distance (m).
    pub distance_max_m: f64,
    /// Mean speed (m/s).
    pub speed_mean_mps: f64,
    /// Mean standing IMU height (m).
    pub imu_stand_mean_m: f64,
    /// Posture figures of all episodes' samples pooled; `None` when nothing was sampled.
    pub posture: Option<PostureFigures>,
}

impl OpenLoopSummary {
    /// The summary of `episodes` on `terrain`; `None` for no episodes.
    pub fn of(terrain: &str, episodes: &[OpenLoopEpisode]) -> Option<OpenLoopSummary> {
        if episodes.is_empty() {
            return None;
        }
        let n = episodes.len() as f64;
        let count = |s| episodes.iter().filter(|e| e.status == s).count();
        let d = episodes.iter().map(|e| e.distance_m);
        let mut pooled = PostureSamples::default();
        for e in episodes {
            pooled.extend(&e.samples);
        }
        Some(OpenLoopSummary {
            terrain: terrain.to_string(),
            starts: episodes.len(),
            passed: count(OpenLoopStatus::Passed),
            stuck: count(OpenLoopStatus::Stuck),
            fallen: count(OpenLoopStatus::Fallen),
            distance_mean_m: d.clone().sum::<f64>() / n,
            distance_min_m: d.clone().fold(f64::INFINITY, f64::min),
            distance_max_m: d.fold(f64::NEG_INFINITY, f64::max),
            speed_mean_mps: episodes.iter().map(|e| e.speed_mps).sum::<f64>() / n,
            imu_stand_mean_m: episodes.iter().map(|e| e.imu_stand_m).sum::<f64>() / n,
            posture: PostureFigures::of(&pooled),
        })
    }

    /// The summary as the reference tables print it (lengths in mm, angles in degrees): one line,
    /// plus the posture line when there are samples.
    pub fn describe(&self) -> String {
        let mut out = format!(
            "{}: {} starts, passed {} stuck {} fallen {}; distance mean {:.3} m ({:.3} to {:.3}); speed {:.4} m/s; IMU standing {:.2} mm",
            self.terrain,
            self.starts,
            self.passed,
            self.stuck,
            self.fallen,
            self.distance_mean_m,
            self.distance_min_m,
            self.distance_max_m,
            self.speed_mean_mps,
            1e3 * self.imu_stand_mean_m,
        );
        if let Some(p) = &self.posture {
            out += "\n  ";
            out += &p.describe();
        }
        out
    }
}
