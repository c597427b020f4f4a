//! `rat-bench evaluate`: deterministic evaluation of policies (trained ones in mean mode, or the
//! open-loop trot) over seeded noisy starts, with the obstacle crossing time.
//!
//! Every episode starts from `reset(seed)` for seeds `0..episodes` (or from `--first-seed`) with the evaluation start noise
//! ([`InitNoiseSpec::evaluation`]: up to 2 mm of position, 0.02 rad of yaw, 0.01 rad per joint), as
//! `rat-bench report --episodes` and `rat-bench transfer` do, in the env spec the policy was
//! trained in.
//!
//! # Crossing time
//!
//! The paper reports that its learned gait passes the planks in under 6 s from touching them. Here
//! the crossing is measured from the physics trace of the episode:
//!
//! - a foot **touches an obstacle** at a physics step where the backend reports it in contact with
//!   the terrain and its end point (the foot point of the leg kinematics, placed in the world with
//!   the body pose) lies within [`CONTACT_MARGIN_M`] of the `x` range where the obstacle stands
//!   above the ground (at `y = 0`). There the ground is covered by the obstacle, so the contact is
//!   with the obstacle;
//! - `first_touch_s` is the first such step, `last_touch_s` the last one, both in seconds since the
//!   gait started (the end of settling);
//! - the **crossing time** is `last_touch_s - first_touch_s`, reported only for episodes that
//!   crossed the finish line (which lies past the last obstacle on planks and logs, so the last
//!   touch is the last foot leaving the last plank or log);
//! - `finish_s` is the time the IMU crossed the finish line.
//!
//! On terrains whose obstacles do not end before the finish line (uphill, stairs: the robot is
//! still on them when it passes) the last touch is just the last step before the episode ended, so
//! the crossing time is only meaningful on planks and logs.

use crate::backends::BackendKind;
use crate::error::BenchError;
use crate::with_backend;
use rat_core::backend::PhysicsBackend;
use rat_core::env::{Env, TraceSample};
use rat_core::model::RobotModel;
use rat_core::policy::Policy;
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, InitNoiseSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;
use rat_policies::checkpoint::PolicyFile;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// How far (m) beyond an obstacle's above-ground `x` range a foot end point in contact still counts
/// as touching the obstacle: the foot capsule's radius (2 mm) plus 1 mm.
pub const CONTACT_MARGIN_M: f64 = 0.003;

/// A policy to evaluate: the open-loop trot or a policy file.
#[derive(Debug, Clone)]
pub struct EvalPolicy {
    /// Label: `trot` or the file's path.
    pub label: String,
    /// The policy file (`None` for the trot).
    pub file: Option<PolicyFile>,
}

impl EvalPolicy {
    /// The open-loop trot (`a = 1`).
    pub fn trot() -> Self {
        EvalPolicy {
            label: "trot".into(),
            file: None,
        }
    }

    /// A policy file.
    ///
    /// # Errors
    /// [`BenchError::Checkpoint`] if it cannot be loaded.
    pub fn load(path: &Path) -> Result<Self, BenchError> {
        Ok(EvalPolicy {
            label: path.display().to_string(),
            file: Some(PolicyFile::load(path)?),
        })
    }

    /// RL steps of training behind the policy (`None` for the trot).
    pub fn trained_rl_steps(&self) -> Option<u64> {
        self.file.as_ref().map(|f| f.trained.rl_steps)
    }

    fn instantiate(&self) -> Box<dyn Policy> {
        match &self.file {
            Some(f) => Box::new(f.to_policy()),
            None => Box::new(OpenLoopTrot::default()),
        }
    }

    fn env_spec(&self) -> EnvSpec {
        self.file
            .as_ref()
            .map(|f| f.env_spec.clone())
            .unwrap_or_else(EnvSpec::shipped)
    }
}

/// Expands command-line policy arguments: `trot`, a policy file, or a directory, which stands for
/// its `policy.json` and every `snapshots/policy-*.json` (a training run), sorted by training RL
/// steps.
///
/// # Errors
/// [`BenchError::UnknownPolicy`] for a path that does not exist, [`BenchError::Io`] for an
/// unreadable directory, [`BenchError::Checkpoint`] for a bad policy file.
pub fn expand_policies(args: &[String]) -> Result<Vec<EvalPolicy>, BenchError> {
    let mut out = vec![];
    for a in args {
        let p = Path::new(a);
        if a == "trot" {
            out.push(EvalPolicy::trot());
        } else if p.is_file() {
            out.push(EvalPolicy::load(p)?);
        } else if p.is_dir() {
            let mut files: Vec<PathBuf> = vec![];
            let snaps = p.join("snapshots");
            if snaps.is_dir() {
                let io = |source| BenchError::Io {
                    path: snaps.display().to_string(),
                    source,
                };
                for e in std::fs::read_dir(&snaps).map_err(io)? {
                    let f = e.map_err(io)?.path();
                    if f.extension().is_some_and(|x| x == "json") {
                        files.push(f);
                    }
                }
            }
            if p.join("policy.json").is_file() {
                files.push(p.join("policy.json"));
            }
            let mut loaded = files
                .iter()
                .map(|f| EvalPolicy::load(f))
                .collect::<Result<Vec<_>, _>>()?;
            loaded.sort_by_key(|e| (e.trained_rl_steps(), e.label.clone()));
            // The final policy.json duplicates the last snapshot when the run ended on one.
            loaded.dedup_by(|b, a| {
                a.trained_rl_steps() == b.trained_rl_steps()
                    && a.file.as_ref().map(|f| &f.policy.params)
                        == b.file.as_ref().map(|f| &f.policy.params)
            });
            if loaded.is_empty() {
                return Err(BenchError::UnknownPolicy(format!(
                    "{a} (a directory without policy.json or snapshots/*.json)"
                )));
            }
            out.extend(loaded);
        } else {
            return Err(BenchError::UnknownPolicy(a.clone()));
        }
    }
    Ok(out)
}

/// Where an obstacle stands above the ground along `x` at `y = 0` (m), `[lo, hi]`.
pub fn obstacle_x_ranges(terrain: &TerrainSpec) -> Vec<(f64, f64)> {
    const STEP: f64 = 0.0005;
    let mut out = vec![];
    for o in &terrain.obstacles {
        let c = o.position_m[0];
        // Search window: the obstacle's bounding sphere.
        let r = match o.shape {
            rat_core::spec::TerrainShape::Box { half_extents_m: h } => {
                (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt()
            }
            rat_core::spec::TerrainShape::Cylinder {
                radius_m,
                half_length_m,
            } => (radius_m * radius_m + half_length_m * half_length_m).sqrt(),
        };
        let n = (2.0 * r / STEP).ceil() as usize;
        let mut range: Option<(f64, f64)> = None;
        for i in 0..=n {
            let x = c - r + i as f64 * STEP;
            if o.top_at(x, 0.0).is_some_and(|z| z > 1e-9) {
                range = Some(match range {
                    None => (x, x),
                    Some((lo, _)) => (lo, x),
                });
            }
        }
        if let Some(r) = range {
            out.push(r);
        }
    }
    out
}

/// Foot end points in the world for one trace sample (m), LF, RF, LH, RH.
pub fn feet_in_world(model: &RobotModel, s: &TraceSample) -> [rat_core::nalgebra::Vector3<f64>; 4] {
    let origin = s.body_position_m - s.orientation * model.imu_position;
    model
        .feet_in_trunk(&s.joint_positions)
        .map(|f| origin + s.orientation * f)
}

/// When the feet touched obstacles during an episode (s since the gait start).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Crossing {
    /// First foot contact on an obstacle.
    pub first_touch_s: f64,
    /// Last foot contact on an obstacle.
    pub last_touch_s: f64,
    /// `last_touch_s - first_touch_s` when the episode crossed the finish line, else `None`.
    pub crossing_s: Option<f64>,
    /// When the IMU crossed the finish line, if it did.
    pub finish_s: Option<f64>,
}

/// The obstacle contacts of a trace, per the module's definition; `None` if no foot touched an
/// obstacle. `gait_start_s` is the simulated time at the end of settling.
pub fn crossing(
    model: &RobotModel,
    terrain: &TerrainSpec,
    trace: &[TraceSample],
    gait_start_s: f64,
) -> Option<Crossing> {
    let ranges = obstacle_x_ranges(terrain);
    let mut first = None;
    let mut last = None;
    let mut finish = None;
    for s in trace.iter().filter(|s| s.rl_step > 0) {
        if finish.is_none() && s.body_position_m.x >= terrain.finish_line_x_m {
            finish = Some(s.sim_time_s - gait_start_s);
        }
        let Some(contacts) = s.foot_contacts else {
            continue;
        };
        let feet = feet_in_world(model, s);
        let touching = (0..4).any(|k| {
            contacts[k]
                && ranges.iter().any(|&(lo, hi)| {
                    feet[k].x >= lo - CONTACT_MARGIN_M && feet[k].x <= hi + CONTACT_MARGIN_M
                })
        });
        if touching {
            let t = s.sim_time_s - gait_start_s;
            first.get_or_insert(t);
            last = Some(t);
        }
    }
    let (first, last) = (first?, last?);
    Some(Crossing {
        first_touch_s: first,
        last_touch_s: last,
        crossing_s: finish.map(|_| last - first),
        finish_s: finish,
    })
}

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
    /// Simulated seconds of walking.
    pub sim_seconds: f64,
    /// RL steps.
    pub rl_steps: u64,
    /// Obstacle contacts (terrains with obstacles).
    pub crossing: Option<Crossing>,
}

/// The figures of one policy over the episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalStats {
    /// Policy label.
    pub policy: String,
    /// RL steps of training behind it (`None` for the trot).
    pub trained_rl_steps: Option<u64>,
    /// Engine.
    pub backend: String,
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
    /// Its standard deviation over episodes (m).
    pub std_distance_m: f64,
    /// Mean return.
    pub mean_return: f64,
    /// Its standard deviation over episodes.
    pub std_return: f64,
    /// Mean crossing time of the passing episodes (s), if any passed and touched an obstacle.
    pub mean_crossing_s: Option<f64>,
    /// Longest crossing time of the passing episodes (s).
    pub max_crossing_s: Option<f64>,
    /// Every episode.
    pub per_episode: Vec<EvalEpisode>,
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// Summarises episodes.
pub fn stats(
    policy: &EvalPolicy,
    backend: &str,
    terrain: &str,
    eps: Vec<EvalEpisode>,
) -> EvalStats {
    let n = eps.len().max(1) as f64;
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
        backend: backend.to_string(),
        terrain: terrain.to_string(),
        episodes: eps.len(),
        pass_rate: eps.iter().filter(|e| e.passed).count() as f64 / n,
        fall_rate: eps.iter().filter(|e| e.fell).count() as f64 / n,
        mean_distance_m: md,
        std_distance_m: sd,
        mean_return: mr,
        std_return: sr,
        mean_crossing_s: (!c.is_empty()).then(|| mean_std(&c).0),
        max_crossing_s: c.iter().copied().reduce(f64::max),
        per_episode: eps,
    }
}

/// Simulated time at the end of settling, where the gait starts (s): the last sample of RL step 0
/// in `trace` (0 for an empty trace).
pub fn gait_start_s(trace: &[TraceSample]) -> f64 {
    trace
        .iter()
        .take_while(|s| s.rl_step == 0)
        .last()
        .map(|s| s.sim_time_s)
        .unwrap_or(0.0)
}

/// The scene an evaluation of `policy` runs in: `scene` with the policy's env spec, the
/// evaluation start noise and, if given, `rl_steps` per episode.
///
/// # Errors
/// [`BenchError::Spec`] when the env spec is invalid.
pub fn episode_scene(
    scene: &Scene,
    policy: &EvalPolicy,
    rl_steps: Option<u32>,
) -> Result<CompiledScene, BenchError> {
    let mut spec = policy.env_spec();
    spec.episode.init_noise = InitNoiseSpec::evaluation();
    if let Some(n) = rl_steps {
        spec.episode.max_rl_steps = n;
    }
    Ok(CompiledScene::new(scene.clone(), spec)?)
}

/// Runs one episode of `policy` from seed `seed` on `backend`, built from `scene` (see
/// [`episode_scene`]).
///
/// # Errors
/// [`BenchError`] from the env or the policy.
pub fn run_episode<B: PhysicsBackend>(
    backend: B,
    scene: &CompiledScene,
    policy: &EvalPolicy,
    seed: u64,
) -> Result<(EvalEpisode, Env<B>), BenchError> {
    let mut env = Env::new(backend, scene);
    env.set_tracing(true);
    let mut p = policy.instantiate();
    let summary = rollout(&mut env, p.as_mut(), seed, None)?;
    let trace = env.trace().unwrap_or(&[]);
    let gait_start = gait_start_s(trace);
    let crossing = if scene.terrain().obstacles.is_empty() {
        None
    } else {
        crossing(env.model(), scene.terrain(), trace, gait_start)
    };
    Ok((
        EvalEpisode {
            seed,
            passed: summary.passed,
            fell: summary.termination.as_deref() == Some("fell"),
            distance_m: summary.distance_m,
            episode_return: summary.episode_return,
            mean_speed_mps: summary.mean_speed_mps,
            sim_seconds: summary.sim_seconds,
            rl_steps: summary.rl_steps,
            crossing,
        },
        env,
    ))
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    /// Engine.
    pub backend: BackendKind,
    /// Terrain name.
    pub terrain: String,
    /// Episodes per policy (seeds `first_seed..first_seed + episodes`).
    pub episodes: usize,
    /// The first reset seed (0 by default; a disjoint range, e.g. 1000, selects a snapshot
    /// without looking at the seeds it is then reported on).
    pub first_seed: u64,
    /// RL steps per episode (`None`: the policy's env spec, 200).
    pub rl_steps: Option<u32>,
    /// Worker threads.
    pub threads: usize,
}

/// Evaluates every policy; results in the order of `policies`.
///
/// # Errors
/// [`BenchError`] from a backend, env or policy.
pub fn evaluate(policies: &[EvalPolicy], cfg: &EvalConfig) -> Result<Vec<EvalStats>, BenchError> {
    let scene = Scene::shipped(&cfg.terrain)?;
    let jobs: Vec<(usize, u64)> = (0..policies.len())
        .flat_map(|p| (0..cfg.episodes as u64).map(move |s| (p, cfg.first_seed + s)))
        .collect();
    type Slot = Mutex<Option<Result<EvalEpisode, BenchError>>>;
    let results: Vec<Slot> = jobs.iter().map(|_| Mutex::new(None)).collect();
    let next = Mutex::new(0usize);
    std::thread::scope(|s| {
        for _ in 0..cfg.threads.clamp(1, jobs.len().max(1)) {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap_or_else(|p| p.into_inner());
                        *n += 1;
                        *n - 1
                    };
                    let Some(&(p, seed)) = jobs.get(i) else { break };
                    let run = || -> Result<EvalEpisode, BenchError> {
                        let scene = episode_scene(&scene, &policies[p], cfg.rl_steps)?;
                        with_backend!(cfg.backend, &scene, |b| run_episode(
                            b,
                            &scene,
                            &policies[p],
                            seed
                        )
                        .map(|(e, _)| e))
                    };
                    let r = run();
                    *results[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
                }
            });
        }
    });
    let mut eps: Vec<Vec<EvalEpisode>> = vec![vec![]; policies.len()];
    for (slot, &(p, _)) in results.into_iter().zip(&jobs) {
        let r = slot
            .into_inner()
            .unwrap_or_else(|p| p.into_inner())
            .expect("every job ran");
        eps[p].push(r?);
    }
    Ok(policies
        .iter()
        .zip(eps)
        .map(|(p, e)| stats(p, cfg.backend.name(), &cfg.terrain, e))
        .collect())
}

/// A Markdown table of evaluation results.
pub fn markdown(rows: &[EvalStats]) -> String {
    let mut s = String::from(
        "| policy | trained RL steps | terrain | episodes | pass rate | fall rate | distance (m) | return | crossing (s, mean / max) |\n|---|---:|---|---:|---:|---:|---:|---:|---:|\n",
    );
    let o = |v: Option<f64>| v.map(|x| format!("{x:.2}")).unwrap_or_else(|| "-".into());
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} +- {:.2} | {:.1} +- {:.1} | {} / {} |\n",
            r.policy,
            r.trained_rl_steps
                .map(|n| n.to_string())
                .unwrap_or_else(|| "-".into()),
            r.terrain,
            r.episodes,
            r.pass_rate,
            r.fall_rate,
            r.mean_distance_m,
            r.std_distance_m,
            r.mean_return,
            r.std_return,
            o(r.mean_crossing_s),
            o(r.max_crossing_s),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn plank_ranges_are_where_the_planks_stand() {
        let t = TerrainSpec::named("planks").unwrap();
        let r = obstacle_x_ranges(&t);
        assert_eq!(r.len(), 3);
        for (k, &(lo, hi)) in r.iter().enumerate() {
            let c = 0.3 + 0.2 * k as f64;
            assert!(
                (lo - (c - 0.05)).abs() < 1e-3 && (hi - (c + 0.05)).abs() < 1e-3,
                "{lo} {hi}"
            );
        }
        // Logs protrude 1 cm: only +-sqrt(0.1^2 - 0.09^2) = +-43.6 mm of each stands above ground.
        let l = obstacle_x_ranges(&TerrainSpec::named("logs").unwrap());
        assert_eq!(l.len(), 7);
        assert!(((l[0].1 - l[0].0) / 2.0 - 0.0436).abs() < 1e-3);
        assert!(obstacle_x_ranges(&TerrainSpec::named("flat").unwrap()).is_empty());
    }

    fn sample(t: f64, x: f64, contacts: [bool; 4], model: &RobotModel) -> TraceSample {
        // Place the body so that the LF foot end point sits at world x = `x`.
        let q = [0.0; 8];
        let lf = model.feet_in_trunk(&q)[0];
        let origin = Vector3::new(x - lf.x, 0.0, 0.05);
        TraceSample {
            sim_time_s: t,
            rl_step: 1,
            body_position_m: origin + model.imu_position,
            orientation: UnitQuaternion::identity(),
            joint_positions: q,
            joint_targets: q,
            foot_contacts: Some(contacts),
            action: [0.0; 8],
        }
    }

    #[test]
    fn crossing_runs_from_the_first_to_the_last_foot_contact_on_a_plank() {
        let model = RobotModel::compile(&rat_core::spec::RobotSpec::shipped()).unwrap();
        let t = TerrainSpec::named("planks").unwrap();
        let lf_only = [true, false, false, false];
        let trace = vec![
            sample(1.0, 0.10, lf_only, &model), // on the ground before the planks
            sample(1.5, 0.252, lf_only, &model), // front face of plank 1 (margin)
            sample(2.0, 0.40, lf_only, &model), // in the first gap: ground
            sample(3.0, 0.70, [false; 4], &model), // over plank 3 but in the air
            sample(4.0, 0.74, lf_only, &model), // on plank 3
            sample(5.0, 0.90, lf_only, &model), // past the planks
        ];
        let c = crossing(&model, &t, &trace, 0.5).unwrap();
        assert!((c.first_touch_s - 1.0).abs() < 1e-12);
        assert!((c.last_touch_s - 3.5).abs() < 1e-12);
        // The body never reached the finish line (0.95 m): no crossing time.
        assert_eq!(c.crossing_s, None);
        let mut passed = trace.clone();
        passed.push(sample(6.0, 1.2, [false; 4], &model));
        let c = crossing(&model, &t, &passed, 0.5).unwrap();
        assert!((c.crossing_s.unwrap() - 2.5).abs() < 1e-12);
        assert!(c.finish_s.is_some());
        // No contact on a plank at all.
        assert!(crossing(&model, &t, &trace[..1], 0.5).is_none());
    }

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
            &EvalPolicy::trot(),
            "mujoco",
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
        assert!(markdown(&[s]).contains("| trot | - | planks | 3 | 0.67 | 0.33 |"));
    }
}
