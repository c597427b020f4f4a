//! The cross-backend transfer report: every policy (trained on engine X, terrain T) and the
//! open-loop trot, evaluated on every engine and terrain with seeded start noise, compared with
//! the same policy on its source engine.

use crate::backends::BackendKind;
use crate::error::BenchError;
use crate::plot::{self, Series};
use crate::with_backend;
use rat_core::backend::PhysicsBackend;
use rat_core::env::{Env, foot_in_hip_plane};
use rat_core::leg::Leg;
use rat_core::policy::Policy;
use rat_core::rollout::{RolloutSummary, rollout_observed};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, InitNoiseSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;
use rat_policies::checkpoint::{PolicyFile, atomic_write};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// A policy under evaluation.
#[derive(Debug, Clone)]
pub struct PolicySource {
    /// Short label (`"trot"`, `"ppo-mujoco-planks"`).
    pub label: String,
    /// The engine it was trained on (`None` for the open-loop trot).
    pub source_backend: Option<String>,
    /// The terrain it was trained on.
    pub train_terrain: Option<String>,
    /// The policy file, for trained policies.
    pub file: Option<PolicyFile>,
    /// Where it was loaded from.
    pub path: Option<PathBuf>,
}

impl PolicySource {
    /// The open-loop trot (a = 1).
    pub fn trot() -> Self {
        PolicySource {
            label: "trot".into(),
            source_backend: None,
            train_terrain: None,
            file: None,
            path: None,
        }
    }

    /// A trained policy file.
    ///
    /// # Errors
    /// [`BenchError::Checkpoint`] if the file is missing, corrupt or inconsistent.
    pub fn load(path: &Path) -> Result<Self, BenchError> {
        let file = PolicyFile::load(path)?;
        let label = format!(
            "ppo-{}-{}-s{}{}",
            file.trained.backend,
            file.trained.terrain,
            file.trained.seed,
            if file.trained.config.randomization.is_identity() {
                ""
            } else {
                "-dr"
            }
        );
        Ok(PolicySource {
            label,
            source_backend: Some(file.trained.backend.clone()),
            train_terrain: Some(file.trained.terrain.clone()),
            file: Some(file),
            path: Some(path.to_path_buf()),
        })
    }

    /// A fresh instance of the policy (deterministic mode for trained ones).
    pub fn instantiate(&self) -> Box<dyn Policy> {
        match &self.file {
            Some(f) => Box::new(f.to_policy()),
            None => Box::new(OpenLoopTrot::default()),
        }
    }

    /// The env spec the policy acts in.
    pub fn env_spec(&self) -> EnvSpec {
        self.file
            .as_ref()
            .map(|f| f.env_spec.clone())
            .unwrap_or_else(EnvSpec::shipped)
    }
}

/// Every policy file under `dir`: `dir/*.json` and `dir/*/policy.json`, sorted by path.
///
/// # Errors
/// [`BenchError::Io`] if `dir` cannot be read, [`BenchError::Checkpoint`] for a bad policy file.
pub fn discover_policies(dir: &Path) -> Result<Vec<PolicySource>, BenchError> {
    let io = |e: std::io::Error| BenchError::Io {
        path: dir.display().to_string(),
        source: e,
    };
    let mut paths = vec![];
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let p = entry.map_err(io)?.path();
        if p.is_dir() {
            let f = p.join("policy.json");
            if f.is_file() {
                paths.push(f);
            }
        } else if p.extension().is_some_and(|e| e == "json") {
            paths.push(p);
        }
    }
    paths.sort();
    paths.iter().map(|p| PolicySource::load(p)).collect()
}

/// One evaluated episode.
#[derive(Debug, Clone)]
pub struct EpisodeRecord {
    /// The rollout summary (trajectory included).
    pub summary: RolloutSummary,
    /// Filtered IMU velocity (3, m/s) and gyro (3, rad/s) of every RL step (from the observation).
    pub imu: Vec<[f64; 6]>,
    /// For the first episode of a cell: `(t, LF foot x, LF foot z, LH foot x, LH foot z)` per
    /// physics step, in each hip's leg plane (m).
    pub feet: Option<Vec<[f64; 5]>>,
}

/// Aggregated figures of one policy on one engine and terrain.
#[derive(Debug, Clone, Serialize)]
pub struct CellMetrics {
    /// Policy label.
    pub policy: String,
    /// Engine the policy was trained on (`null` for the trot).
    pub source_backend: Option<String>,
    /// Terrain the policy was trained on.
    pub train_terrain: Option<String>,
    /// Engine evaluated on.
    pub target_backend: String,
    /// Terrain evaluated on.
    pub terrain: String,
    /// Episodes.
    pub episodes: usize,
    /// Fraction that crossed the finish line.
    pub pass_rate: f64,
    /// Fraction that fell.
    pub fall_rate: f64,
    /// Fraction whose simulation diverged.
    pub divergence_rate: f64,
    /// Mean forward distance (m).
    pub mean_distance_m: f64,
    /// Standard deviation of the distance (m).
    pub std_distance_m: f64,
    /// Mean speed (m/s).
    pub mean_speed_mps: f64,
    /// Mean cost of transport `E / (m g d)` over episodes with forward progress.
    pub cost_of_transport: Option<f64>,
    /// Mean distance here / mean distance on the reference engine.
    pub distance_retention: Option<f64>,
    /// Mean distance of this policy on its reference engine, same terrain and seeds (m).
    pub reference_distance_m: Option<f64>,
    /// The farthest mean distance any evaluated gait (every policy and the trot) walks on this
    /// engine and terrain, over this policy's reference distance: the retention this policy would
    /// have if it walked here like the best gait the report knows for this engine. A lower bound
    /// on what the engine allows in this action space, so a `distance_retention` short of the
    /// aim with `best_here_retention` short of it too is the engine's limit, not the policy's.
    pub best_here_retention: Option<f64>,
    /// RMS distance between this engine's and the reference engine's body trajectories (same seed,
    /// per RL step), averaged over episodes (m).
    pub rms_position_vs_reference_m: Option<f64>,
    /// Pearson correlation of the filtered IMU velocity with the reference engine's (mean over
    /// axes and episodes).
    pub imu_velocity_correlation: Option<f64>,
    /// Pearson correlation of the filtered gyro with the reference engine's.
    pub imu_gyro_correlation: Option<f64>,
    /// The engine the comparisons refer to (the source engine, or MuJoCo for the trot).
    pub reference_backend: String,
}

/// The whole transfer report.
#[derive(Debug, Clone, Serialize)]
pub struct TransferReport {
    /// Engines evaluated.
    pub backends: Vec<String>,
    /// Terrains evaluated.
    pub terrains: Vec<String>,
    /// Episodes per cell.
    pub episodes: usize,
    /// The start noise of the episodes.
    pub init_noise: InitNoiseSpec,
    /// Every cell.
    pub cells: Vec<CellMetrics>,
    /// A short reading of the results.
    pub reading: Vec<String>,
    /// Policies evaluated both without and with domain randomisation (labels `X` and `X-dr`).
    pub randomization: Vec<RandomizationPair>,
    /// Wall time of the evaluation (s).
    pub wall_seconds: f64,
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct TransferConfig {
    /// Policies (the trot included if wanted).
    pub policies: Vec<PolicySource>,
    /// Engines.
    pub backends: Vec<BackendKind>,
    /// Terrains.
    pub terrains: Vec<String>,
    /// Episodes per cell (seeds `0..episodes`).
    pub episodes: usize,
    /// RL steps per episode (`None`: the policy's env spec, 200).
    pub rl_steps: Option<u32>,
    /// Worker threads.
    pub threads: usize,
}

fn run_cell<B: PhysicsBackend>(
    backend: B,
    scene: &CompiledScene,
    source: &PolicySource,
    episodes: usize,
) -> Result<Vec<EpisodeRecord>, BenchError> {
    let mut env = Env::new(backend, scene);
    let mut out = Vec::with_capacity(episodes);
    for seed in 0..episodes as u64 {
        env.set_tracing(seed == 0);
        let mut policy = source.instantiate();
        let mut imu = vec![];
        let summary = rollout_observed(&mut env, policy.as_mut(), seed, None, |s| {
            let o = s.observation.as_slice();
            let n = o.len();
            imu.push([o[n - 6], o[n - 5], o[n - 4], o[n - 3], o[n - 2], o[n - 1]]);
        })?;
        let feet = env.trace().map(|trace| {
            trace
                .iter()
                .filter(|t| t.rl_step > 0)
                .map(|t| {
                    let lf = foot_in_hip_plane(env.model(), &t.joint_positions, Leg::LF);
                    let lh = foot_in_hip_plane(env.model(), &t.joint_positions, Leg::LH);
                    [t.sim_time_s, lf.x, lf.z, lh.x, lh.z]
                })
                .collect()
        });
        out.push(EpisodeRecord { summary, imu, feet });
    }
    Ok(out)
}

struct Job {
    policy: usize,
    backend: BackendKind,
    terrain: String,
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Pearson correlation of two equally long series; `None` if either is constant or too short.
pub fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len().min(b.len());
    if n < 3 {
        return None;
    }
    let (a, b) = (&a[..n], &b[..n]);
    let (ma, mb) = (mean(a), mean(b));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (x, y) = (a[i] - ma, b[i] - mb);
        sab += x * y;
        saa += x * x;
        sbb += y * y;
    }
    (saa > 1e-18 && sbb > 1e-18).then(|| sab / (saa * sbb).sqrt())
}

/// RMS distance between two trajectories sampled at the same RL steps (up to the shorter one).
pub fn rms_distance(
    a: &[rat_core::nalgebra::Vector3<f64>],
    b: &[rat_core::nalgebra::Vector3<f64>],
) -> Option<f64> {
    let n = a.len().min(b.len());
    (n > 0).then(|| ((0..n).map(|i| (a[i] - b[i]).norm_squared()).sum::<f64>() / n as f64).sqrt())
}

/// A cell: index into [`TransferConfig::policies`], engine, terrain.
pub type CellKey = (usize, BackendKind, String);

/// The report, every cell's episodes, and the cells' keys in the same order.
pub type Evaluation = (TransferReport, Vec<Vec<EpisodeRecord>>, Vec<CellKey>);

/// A worker's result slot.
type Slot = Mutex<Option<Result<Vec<EpisodeRecord>, BenchError>>>;

/// Per engine pair: source, target, distance retentions, (source, target) pass rates.
/// Source, target, retentions, (source, target) pass rates, (terrain, best-here retention).
type PairStats = (
    String,
    String,
    Vec<f64>,
    Vec<(f64, f64)>,
    Vec<(String, f64)>,
);

/// Evaluates every policy on every engine and terrain.
///
/// # Errors
/// [`BenchError`] from a backend, env or policy.
pub fn evaluate(cfg: &TransferConfig) -> Result<Evaluation, BenchError> {
    let t0 = std::time::Instant::now();
    let mut jobs = vec![];
    for (p, _) in cfg.policies.iter().enumerate() {
        for &b in &cfg.backends {
            for t in &cfg.terrains {
                jobs.push(Job {
                    policy: p,
                    backend: b,
                    terrain: t.clone(),
                });
            }
        }
    }
    let noise = InitNoiseSpec::evaluation();
    let next = Mutex::new(0usize);
    let results: Vec<Slot> = jobs.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..cfg.threads.max(1) {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap_or_else(|p| p.into_inner());
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(job) = jobs.get(i) else { break };
                    let source = &cfg.policies[job.policy];
                    let run = || -> Result<Vec<EpisodeRecord>, BenchError> {
                        let mut spec = source.env_spec();
                        spec.episode.init_noise = noise;
                        if let Some(n) = cfg.rl_steps {
                            spec.episode.max_rl_steps = n;
                        }
                        let scene = CompiledScene::new(Scene::shipped(&job.terrain)?, spec)?;
                        with_backend!(job.backend, &scene, |b| run_cell(
                            b,
                            &scene,
                            source,
                            cfg.episodes
                        ))
                    };
                    let r = run();
                    *results[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
                }
            });
        }
    });
    let mut records = Vec::with_capacity(jobs.len());
    for r in results {
        let r = r.into_inner().unwrap_or_else(|p| p.into_inner());
        records.push(r.unwrap_or_else(|| {
            Err(BenchError::Argument {
                arg: "transfer",
                message: "a worker stopped".into(),
            })
        })?);
    }
    let keys: Vec<CellKey> = jobs
        .iter()
        .map(|j| (j.policy, j.backend, j.terrain.clone()))
        .collect();
    let reference = |p: &PolicySource| -> Option<BackendKind> {
        let want = p.source_backend.clone().unwrap_or_else(|| "mujoco".into());
        cfg.backends
            .iter()
            .copied()
            .find(|b| b.name() == want)
            .or_else(|| cfg.backends.first().copied())
    };
    let mut cells = vec![];
    for (k, (p, b, t)) in keys.iter().enumerate() {
        let source = &cfg.policies[*p];
        let eps = &records[k];
        let refb = reference(source);
        let ref_eps = refb
            .and_then(|rb| {
                keys.iter()
                    .position(|(p2, b2, t2)| p2 == p && *b2 == rb && t2 == t)
            })
            .map(|i| &records[i]);
        let n = eps.len().max(1) as f64;
        let d: Vec<f64> = eps.iter().map(|e| e.summary.distance_m).collect();
        let md = mean(&d);
        let cots: Vec<f64> = eps
            .iter()
            .filter_map(|e| e.summary.cost_of_transport)
            .collect();
        let (mut rms, mut cv, mut cg) = (vec![], vec![], vec![]);
        if let Some(r) = ref_eps {
            for (e, re) in eps.iter().zip(r) {
                if let Some(x) = rms_distance(&e.summary.trajectory, &re.summary.trajectory) {
                    rms.push(x);
                }
                let ch = |ep: &EpisodeRecord, c: usize| {
                    ep.imu.iter().map(|v| v[c]).collect::<Vec<f64>>()
                };
                let v: Vec<f64> = (0..3)
                    .filter_map(|c| pearson(&ch(e, c), &ch(re, c)))
                    .collect();
                let g: Vec<f64> = (3..6)
                    .filter_map(|c| pearson(&ch(e, c), &ch(re, c)))
                    .collect();
                if !v.is_empty() {
                    cv.push(mean(&v));
                }
                if !g.is_empty() {
                    cg.push(mean(&g));
                }
            }
        }
        let ref_mean =
            ref_eps.map(|r| mean(&r.iter().map(|e| e.summary.distance_m).collect::<Vec<_>>()));
        cells.push(CellMetrics {
            policy: source.label.clone(),
            source_backend: source.source_backend.clone(),
            train_terrain: source.train_terrain.clone(),
            target_backend: b.name().to_string(),
            terrain: t.clone(),
            episodes: eps.len(),
            pass_rate: eps.iter().filter(|e| e.summary.passed).count() as f64 / n,
            fall_rate: eps
                .iter()
                .filter(|e| e.summary.termination.as_deref() == Some("fell"))
                .count() as f64
                / n,
            divergence_rate: eps
                .iter()
                .filter(|e| {
                    e.summary
                        .termination
                        .as_deref()
                        .is_some_and(|s| s.starts_with("diverged"))
                })
                .count() as f64
                / n,
            mean_distance_m: md,
            std_distance_m: (d.iter().map(|x| (x - md).powi(2)).sum::<f64>() / n).sqrt(),
            mean_speed_mps: mean(
                &eps.iter()
                    .map(|e| e.summary.mean_speed_mps)
                    .collect::<Vec<_>>(),
            ),
            cost_of_transport: (!cots.is_empty()).then(|| mean(&cots)),
            distance_retention: ref_mean.filter(|m| m.abs() > 1e-6).map(|m| md / m),
            reference_distance_m: ref_mean,
            best_here_retention: None,
            rms_position_vs_reference_m: (!rms.is_empty()).then(|| mean(&rms)),
            imu_velocity_correlation: (!cv.is_empty()).then(|| mean(&cv)),
            imu_gyro_correlation: (!cg.is_empty()).then(|| mean(&cg)),
            reference_backend: refb.map(|b| b.name().to_string()).unwrap_or_default(),
        });
    }
    fill_best_here(&mut cells);
    let report = TransferReport {
        backends: cfg.backends.iter().map(|b| b.name().to_string()).collect(),
        terrains: cfg.terrains.clone(),
        episodes: cfg.episodes,
        init_noise: noise,
        reading: reading(&cells),
        randomization: randomization_pairs(&cells),
        cells,
        wall_seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((report, records, keys))
}

/// Sets every cell's [`CellMetrics::best_here_retention`]: the farthest mean distance on the cell's
/// engine and terrain over the cell's reference distance (`None` without a positive reference).
pub fn fill_best_here(cells: &mut [CellMetrics]) {
    let best: Vec<f64> = cells
        .iter()
        .map(|c| {
            cells
                .iter()
                .filter(|o| o.target_backend == c.target_backend && o.terrain == c.terrain)
                .map(|o| o.mean_distance_m)
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    for (c, b) in cells.iter_mut().zip(best) {
        c.best_here_retention = c.reference_distance_m.filter(|m| *m > 1e-6).map(|m| b / m);
    }
}

/// One policy trained without (`X`) and with (`X-dr`) domain randomisation, compared on one other
/// engine, on the terrain it was trained on.
#[derive(Debug, Clone, Serialize)]
pub struct RandomizationPair {
    /// The plain policy's label (`X`).
    pub policy: String,
    /// Engine both were trained on.
    pub source_backend: String,
    /// Engine evaluated on.
    pub target_backend: String,
    /// Terrain both were trained and evaluated on.
    pub terrain: String,
    /// Mean forward distance on the source engine without / with randomisation (m).
    pub source_distance_m: [f64; 2],
    /// Pass rate on the source engine without / with randomisation.
    pub source_pass_rate: [f64; 2],
    /// Distance retention on the target engine without / with randomisation.
    pub distance_retention: [Option<f64>; 2],
    /// Pass rate on the target engine without / with randomisation.
    pub target_pass_rate: [f64; 2],
}

/// Pairs of policies `X` / `X-dr` (see [`RandomizationPair`]) on every engine other than their
/// source, on their training terrain.
pub fn randomization_pairs(cells: &[CellMetrics]) -> Vec<RandomizationPair> {
    let mut out = vec![];
    let find = |policy: &str, engine: &str, terrain: &str| {
        cells
            .iter()
            .find(|c| c.policy == policy && c.target_backend == engine && c.terrain == terrain)
    };
    for plain in cells.iter().filter(|c| {
        c.source_backend
            .as_deref()
            .is_some_and(|s| s != c.target_backend)
            && c.train_terrain.as_deref() == Some(c.terrain.as_str())
            && !c.policy.ends_with("-dr")
    }) {
        let src = plain.source_backend.clone().unwrap_or_default();
        let dr_label = format!("{}-dr", plain.policy);
        let (Some(dr), Some(plain_src), Some(dr_src)) = (
            find(&dr_label, &plain.target_backend, &plain.terrain),
            find(&plain.policy, &src, &plain.terrain),
            find(&dr_label, &src, &plain.terrain),
        ) else {
            continue;
        };
        out.push(RandomizationPair {
            policy: plain.policy.clone(),
            source_backend: src,
            target_backend: plain.target_backend.clone(),
            terrain: plain.terrain.clone(),
            source_distance_m: [plain_src.mean_distance_m, dr_src.mean_distance_m],
            source_pass_rate: [plain_src.pass_rate, dr_src.pass_rate],
            distance_retention: [plain.distance_retention, dr.distance_retention],
            target_pass_rate: [plain.pass_rate, dr.pass_rate],
        });
    }
    out
}

/// The report's reading: which engine pairs transfer, which terrains break transfer.
pub fn reading(cells: &[CellMetrics]) -> Vec<String> {
    let mut out = vec![];
    // Engine pairs, for trained policies on their own terrain.
    let mut pairs: Vec<PairStats> = vec![];
    for c in cells.iter().filter(|c| {
        c.source_backend.is_some() && c.train_terrain.as_deref() == Some(c.terrain.as_str())
    }) {
        let src = c.source_backend.clone().unwrap_or_default();
        if src == c.target_backend {
            continue;
        }
        let own = cells
            .iter()
            .find(|o| o.policy == c.policy && o.terrain == c.terrain && o.target_backend == src);
        let key = (src.clone(), c.target_backend.clone());
        let entry = match pairs
            .iter_mut()
            .position(|p| (p.0.clone(), p.1.clone()) == key)
        {
            Some(i) => &mut pairs[i],
            None => {
                pairs.push((key.0, key.1, vec![], vec![], vec![]));
                pairs.last_mut().expect("just pushed")
            }
        };
        if let Some(r) = c.distance_retention {
            entry.2.push(r);
        }
        if let Some(o) = own {
            entry.3.push((o.pass_rate, c.pass_rate));
        }
        if let Some(b) = c.best_here_retention {
            entry.4.push((c.terrain.clone(), b));
        }
    }
    for (s, t, ret, pass, best) in &pairs {
        let r = mean(ret);
        let (ps, pt) = (
            mean(&pass.iter().map(|p| p.0).collect::<Vec<_>>()),
            mean(&pass.iter().map(|p| p.1).collect::<Vec<_>>()),
        );
        let verdict = if r >= 0.8 && pt >= 0.8 * ps {
            "transfers"
        } else if r >= 0.5 {
            "transfers partly"
        } else {
            "does not transfer"
        };
        let bound = if best.is_empty() {
            String::new()
        } else {
            // Per terrain, the mean over this pair's policies; the terrains where even the best
            // gait on the target engine stays under the aim.
            let mut capped = vec![];
            for terrain in best
                .iter()
                .map(|b| b.0.as_str())
                .collect::<std::collections::BTreeSet<_>>()
            {
                let b = mean(
                    &best
                        .iter()
                        .filter(|x| x.0 == terrain)
                        .map(|x| x.1)
                        .collect::<Vec<_>>(),
                );
                if b < 0.8 {
                    capped.push(format!("{terrain} ({:.0} %)", 100.0 * b));
                }
            }
            format!(
                " The farthest-walking gait evaluated on {t} reaches {:.0} % of the same {s} distances on average{}.",
                100.0 * mean(&best.iter().map(|b| b.1).collect::<Vec<_>>()),
                if capped.is_empty() {
                    String::new()
                } else {
                    format!(
                        "; under 80 % on {}: there no evaluated gait meets the aim, the shortfall is the engine's",
                        capped.join(", ")
                    )
                }
            )
        };
        out.push(format!(
            "{s} -> {t}: {verdict}: trained gaits keep {:.0} % of their forward distance on average (aim: 80 %), pass rate {:.2} on {s} vs {:.2} on {t}.{bound}",
            100.0 * r,
            ps,
            pt
        ));
    }
    // Terrains that break transfer: lowest mean retention over cross-engine cells.
    let mut by_terrain: Vec<(String, f64)> = vec![];
    for t in cells
        .iter()
        .map(|c| c.terrain.clone())
        .collect::<std::collections::BTreeSet<_>>()
    {
        let r: Vec<f64> = cells
            .iter()
            .filter(|c| {
                c.terrain == t
                    && c.source_backend
                        .as_deref()
                        .is_some_and(|s| s != c.target_backend)
            })
            .filter_map(|c| c.distance_retention)
            .collect();
        if !r.is_empty() {
            by_terrain.push((t, mean(&r)));
        }
    }
    by_terrain.sort_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((t, r)) = by_terrain.first() {
        out.push(format!(
            "Hardest terrain for transfer: {t} (cross-engine distance retention {:.0} %); easiest: {} ({:.0} %).",
            100.0 * r,
            by_terrain.last().map(|x| x.0.clone()).unwrap_or_default(),
            100.0 * by_terrain.last().map(|x| x.1).unwrap_or(f64::NAN)
        ));
    }
    // The trot as an engine-only comparison.
    for c in cells.iter().filter(|c| {
        c.policy == "trot" && c.terrain == "flat" && c.target_backend != c.reference_backend
    }) {
        if let (Some(r), Some(cv)) = (c.distance_retention, c.imu_velocity_correlation) {
            out.push(format!(
                "Open-loop trot on flat, {} vs {}: {:.0} % of the distance, IMU velocity correlation {:.2}, trajectories {:.3} m apart (RMS): the engines' contact and servo models alone, no policy feedback.",
                c.target_backend,
                c.reference_backend,
                100.0 * r,
                cv,
                c.rms_position_vs_reference_m.unwrap_or(f64::NAN)
            ));
        }
    }
    // Domain randomisation: mean cross-engine retention without and with it.
    let pairs = randomization_pairs(cells);
    if !pairs.is_empty() {
        let avg = |k: usize| {
            mean(
                &pairs
                    .iter()
                    .filter_map(|p| p.distance_retention[k])
                    .collect::<Vec<_>>(),
            )
        };
        let pass = |k: usize| {
            mean(
                &pairs
                    .iter()
                    .map(|p| p.target_pass_rate[k])
                    .collect::<Vec<_>>(),
            )
        };
        let src = |k: usize| {
            mean(
                &pairs
                    .iter()
                    .map(|p| p.source_distance_m[k])
                    .collect::<Vec<_>>(),
            )
        };
        let kept = pairs
            .iter()
            .filter(|p| p.distance_retention[1].is_some_and(|r| r >= 0.8))
            .count();
        out.push(format!(
            "Domain randomisation ({} policy/engine pairs): cross-engine distance retention {:.0} % without, {:.0} % with; pass rate on the other engines {:.2} without, {:.2} with; distance on the training engine {:.2} m without, {:.2} m with. {} of {} randomised pairs keep at least 80 % of the distance.",
            pairs.len(),
            100.0 * avg(0),
            100.0 * avg(1),
            pass(0),
            pass(1),
            src(0),
            src(1),
            kept,
            pairs.len()
        ));
    }
    out
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

/// The Markdown report.
pub fn markdown(r: &TransferReport) -> String {
    let mut s = format!(
        "# Cross-backend transfer report\n\nEngines: {}. Terrains: {}. {} episodes per cell (seeds 0..{}), start noise: {} m position, {} rad yaw, {} rad per joint. Evaluated in {:.0} s.\n\n",
        r.backends.join(", "),
        r.terrains.join(", "),
        r.episodes,
        r.episodes,
        r.init_noise.position_xy_m,
        r.init_noise.yaw_rad,
        r.init_noise.joint_rad,
        r.wall_seconds
    );
    s.push_str("## Reading\n\n");
    for line in &r.reading {
        s.push_str(&format!("- {line}\n"));
    }
    if !r.randomization.is_empty() {
        s.push_str("\n## With and without domain randomisation\n\nEach policy `X` against `X-dr` (same engine, terrain, seed, config and RL steps; trained with `--randomization`), on the terrain both were trained on. Pairs: without / with.\n\n| policy | terrain | engine | distance on source (m) | pass on source | retention | pass here |\n|---|---|---|---:|---:|---:|---:|\n");
        for p in &r.randomization {
            s.push_str(&format!(
                "| {} | {} | {} | {:.2} / {:.2} | {:.2} / {:.2} | {} / {} | {:.2} / {:.2} |\n",
                p.policy,
                p.terrain,
                p.target_backend,
                p.source_distance_m[0],
                p.source_distance_m[1],
                p.source_pass_rate[0],
                p.source_pass_rate[1],
                fmt_opt(p.distance_retention[0], 2),
                fmt_opt(p.distance_retention[1], 2),
                p.target_pass_rate[0],
                p.target_pass_rate[1]
            ));
        }
    }
    s.push_str("\nRetention and trajectory figures compare each engine with the policy's reference engine (where it was trained; MuJoCo, the paper's engine, for the trot) on the same seeds. \"Best here\" is the farthest mean distance any evaluated gait walks on that engine and terrain over the policy's reference distance: what the policy would keep if it walked there like the best gait known for that engine (below 0.80, no evaluated gait meets the aim on that engine). Cost of transport is the servos' positive mechanical work over m g d.\n");
    for t in &r.terrains {
        s.push_str(&format!("\n## {t}\n\n| policy | engine | pass | falls | distance (m) | speed (m/s) | CoT | retention | best here | RMS traj (m) | IMU vel corr | gyro corr |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"));
        for c in r.cells.iter().filter(|c| &c.terrain == t) {
            s.push_str(&format!(
                "| {} | {} | {:.2} | {:.2} | {:.2} +- {:.2} | {:.3} | {} | {} | {} | {} | {} | {} |\n",
                c.policy,
                c.target_backend,
                c.pass_rate,
                c.fall_rate,
                c.mean_distance_m,
                c.std_distance_m,
                c.mean_speed_mps,
                fmt_opt(c.cost_of_transport, 2),
                fmt_opt(c.distance_retention, 2),
                fmt_opt(c.best_here_retention, 2),
                fmt_opt(c.rms_position_vs_reference_m, 3),
                fmt_opt(c.imu_velocity_correlation, 2),
                fmt_opt(c.imu_gyro_correlation, 2)
            ));
        }
    }
    s
}

/// Writes `report.md`, `report.json` and the SVG plots into `out`.
///
/// # Errors
/// [`BenchError`] for I/O or plotting failures.
pub fn write(
    out: &Path,
    r: &TransferReport,
    cfg: &TransferConfig,
    records: &[Vec<EpisodeRecord>],
    keys: &[CellKey],
) -> Result<(), BenchError> {
    std::fs::create_dir_all(out).map_err(|e| BenchError::Io {
        path: out.display().to_string(),
        source: e,
    })?;
    let json = serde_json::to_string_pretty(r).expect("the report serialises");
    atomic_write(&out.join("report.json"), json.as_bytes())?;
    atomic_write(&out.join("report.md"), markdown(r).as_bytes())?;
    // Pass-rate heatmaps: source engine x target engine, per terrain (trained policies on their
    // own terrain; the trot as its own row).
    for t in &r.terrains {
        let mut rows: Vec<String> = vec![];
        let mut values: Vec<Vec<f64>> = vec![];
        let mut sources: Vec<Option<String>> = r
            .cells
            .iter()
            .filter(|c| &c.terrain == t)
            .map(|c| c.source_backend.clone())
            .collect();
        sources.sort();
        sources.dedup();
        for src in sources {
            rows.push(
                src.clone()
                    .map(|s| format!("trained on {s}"))
                    .unwrap_or_else(|| "trot".into()),
            );
            values.push(
                r.backends
                    .iter()
                    .map(|b| {
                        let v: Vec<f64> = r
                            .cells
                            .iter()
                            .filter(|c| {
                                &c.terrain == t && c.source_backend == src && &c.target_backend == b
                            })
                            .filter(|c| {
                                src.is_none() || c.train_terrain.as_deref() == Some(t.as_str())
                            })
                            .map(|c| c.pass_rate)
                            .collect();
                        mean(&v)
                    })
                    .collect(),
            );
        }
        plot::write_svg(
            &out.join(format!("pass_rate_{t}.svg")),
            plot::heatmap_svg(
                &format!("Pass rate on {t}"),
                &rows,
                &r.backends,
                &values,
                "policy source",
                "target engine",
            ),
        )?;
    }
    // Body trajectory overlays (seed 0) and foot trajectories per policy and terrain it was made for.
    for (p, src) in cfg.policies.iter().enumerate() {
        let cluster = src
            .env_spec()
            .gait
            .time_cluster(rat_core::spec::RobotSpec::shipped().simulation.timestep_s)
            .map_err(|e| BenchError::Argument {
                arg: "policy",
                message: e.to_string(),
            })?;
        let terrains: Vec<String> = match &src.train_terrain {
            Some(t) => vec![t.clone()],
            None => r.terrains.clone(),
        };
        for t in terrains.iter().filter(|t| r.terrains.contains(t)) {
            let mut body = vec![];
            let mut feet = vec![];
            for (k, (pi, b, tt)) in keys.iter().enumerate() {
                if *pi != p || tt != t {
                    continue;
                }
                let Some(e) = records[k].first() else {
                    continue;
                };
                let dt = cluster.cluster_seconds();
                body.push(Series::line(
                    b.name(),
                    e.summary
                        .trajectory
                        .iter()
                        .enumerate()
                        .map(|(i, q)| (i as f64 * dt, q.x))
                        .collect(),
                ));
                if let Some(f) = &e.feet {
                    feet.push(Series::line(
                        format!("{} LF", b.name()),
                        f.iter()
                            .take(4 * cluster.steps_per_cycle() as usize)
                            .map(|v| (v[1], v[2]))
                            .collect(),
                    ));
                }
            }
            let name = format!("{}_{t}", src.label);
            plot::write_svg(
                &out.join(format!("trajectory_{name}.svg")),
                plot::lines_svg(
                    &format!("{}: body x over time on {t} (seed 0)", src.label),
                    "time since gait start (s)",
                    "IMU x (m)",
                    &body,
                ),
            )?;
            if !feet.is_empty() {
                plot::write_svg(
                    &out.join(format!("feet_{name}.svg")),
                    plot::lines_svg(
                        &format!(
                            "{}: LF foot in the hip frame on {t} (first 4 cycles, seed 0)",
                            src.label
                        ),
                        "x forward (m)",
                        "z up (m)",
                        &feet,
                    ),
                )?;
            }
        }
    }
    Ok(())
}

/// The terrain names of a `--terrains` argument (`all` for every shipped one).
///
/// # Errors
/// [`BenchError::Spec`] for an unknown terrain.
pub fn parse_terrains(arg: &str) -> Result<Vec<String>, BenchError> {
    if arg == "all" {
        return Ok(TerrainSpec::NAMES.iter().map(|s| s.to_string()).collect());
    }
    arg.split(',')
        .map(|t| {
            TerrainSpec::named(t.trim())
                .map(|s| s.name)
                .map_err(BenchError::from)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::nalgebra::Vector3;

    #[test]
    fn pearson_and_rms() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((pearson(&a, &[2.0, 4.0, 6.0, 8.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!((pearson(&a, &[4.0, 3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(pearson(&a, &[1.0, 1.0, 1.0, 1.0]), None);
        let p = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0)];
        let q = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 2.0, 0.0)];
        assert!((rms_distance(&p, &q).unwrap() - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn terrains_parse() {
        assert_eq!(parse_terrains("all").unwrap().len(), 5);
        assert!(parse_terrains("planks,lava").is_err());
    }

    fn cell(policy: &str, target: &str, terrain: &str, dist: f64, pass: f64) -> CellMetrics {
        CellMetrics {
            policy: policy.into(),
            source_backend: Some("mujoco".into()),
            train_terrain: Some("planks".into()),
            target_backend: target.into(),
            terrain: terrain.into(),
            episodes: 10,
            pass_rate: pass,
            fall_rate: 1.0 - pass,
            divergence_rate: 0.0,
            mean_distance_m: dist,
            std_distance_m: 0.1,
            mean_speed_mps: dist / 18.8,
            cost_of_transport: None,
            distance_retention: Some(dist / if policy.ends_with("-dr") { 2.0 } else { 3.0 }),
            reference_distance_m: Some(if policy.ends_with("-dr") { 2.0 } else { 3.0 }),
            best_here_retention: None,
            rms_position_vs_reference_m: None,
            imu_velocity_correlation: None,
            imu_gyro_correlation: None,
            reference_backend: "mujoco".into(),
        }
    }

    #[test]
    fn randomization_pairs_match_plain_and_dr_policies_on_their_own_terrain() {
        let p = "ppo-mujoco-planks-s0";
        let d = "ppo-mujoco-planks-s0-dr";
        let cells = vec![
            cell(p, "mujoco", "planks", 3.0, 0.9),
            cell(p, "rapier", "planks", 1.5, 0.5),
            cell(p, "rapier", "flat", 2.0, 1.0),
            cell(d, "mujoco", "planks", 2.0, 0.8),
            cell(d, "rapier", "planks", 1.8, 0.7),
            // A policy without a randomised twin is left out.
            cell("ppo-mujoco-planks-s1", "rapier", "planks", 1.0, 0.1),
        ];
        let pairs = randomization_pairs(&cells);
        assert_eq!(pairs.len(), 1, "{pairs:?}");
        let q = &pairs[0];
        assert_eq!(
            (q.policy.as_str(), q.target_backend.as_str()),
            (p, "rapier")
        );
        assert_eq!(q.source_distance_m, [3.0, 2.0]);
        assert_eq!(q.source_pass_rate, [0.9, 0.8]);
        assert_eq!(q.target_pass_rate, [0.5, 0.7]);
        assert_eq!(q.distance_retention, [Some(0.5), Some(0.9)]);
        let text = reading(&cells).join("\n");
        assert!(text.contains("retention 50 % without, 90 % with"), "{text}");
    }

    #[test]
    fn best_here_is_the_farthest_gait_on_the_engine_over_the_reference_distance() {
        let p = "ppo-mujoco-planks-s0";
        let mut cells = vec![
            cell(p, "mujoco", "planks", 3.0, 0.9),
            cell(p, "rapier", "planks", 1.5, 0.5),
            // The farthest gait on rapier planks: 2.1 m.
            cell("ppo-rapier-planks-s0", "rapier", "planks", 2.1, 0.9),
            // Other terrains and engines do not count.
            cell("trot", "rapier", "flat", 9.0, 1.0),
            cell("trot", "mujoco", "planks", 5.0, 1.0),
        ];
        cells[2].source_backend = Some("rapier".into());
        cells[2].reference_distance_m = Some(2.1);
        cells[2].distance_retention = Some(1.0);
        fill_best_here(&mut cells);
        // 2.1 m / p's 3 m on mujoco.
        assert!((cells[1].best_here_retention.unwrap() - 0.7).abs() < 1e-12);
        assert!((cells[0].best_here_retention.unwrap() - 5.0 / 3.0).abs() < 1e-12);
        assert!((cells[2].best_here_retention.unwrap() - 1.0).abs() < 1e-12);
        let text = reading(&cells).join("\n");
        assert!(
            text.contains("mujoco -> rapier: transfers partly: trained gaits keep 50 %"),
            "{text}"
        );
        assert!(
            text.contains(
                "reaches 70 % of the same mujoco distances on average; under 80 % on planks (70 %): \
                 there no evaluated gait meets the aim"
            ),
            "{text}"
        );
    }
}
