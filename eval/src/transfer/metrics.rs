//! The figures of a transfer cell (a policy on an engine and terrain) against the same policy on
//! its reference engine, and the comparisons across cells.
//!
//! Statistics are [`stats`](crate::stats)' (population standard deviation; NaN for no values).

use super::{CellKey, EpisodeRecord, TransferConfig};
use crate::stats::{mean, mean_if_any, mean_std, rate};
use rat_core::engine::EngineId;
use rat_core::nalgebra::Vector3;
use rat_core::rollout::EpisodeEnd;
use serde::Serialize;

/// Aggregated figures of one policy on one engine and terrain.
#[derive(Debug, Clone, Serialize)]
pub struct CellMetrics {
    /// Policy label.
    pub policy: String,
    /// Engine the policy was trained on (`null` for the trot).
    pub source_backend: Option<EngineId>,
    /// Terrain the policy was trained on.
    pub train_terrain: Option<String>,
    /// Engine evaluated on.
    pub target_backend: EngineId,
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
    /// Mean cost of transport `E / (m g d)` over episodes with forward progress (dimensionless).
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
    /// axes and episodes; dimensionless).
    pub imu_velocity_correlation: Option<f64>,
    /// Pearson correlation of the filtered gyro with the reference engine's.
    pub imu_gyro_correlation: Option<f64>,
    /// The engine the comparisons refer to (the source engine, or MuJoCo for the trot; the first
    /// engine of the report when that one is not evaluated).
    pub reference_backend: EngineId,
}

/// Pearson correlation of two series over their common length; `None` if either is constant or
/// shorter than 3.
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

/// RMS distance between two trajectories sampled at the same RL steps, up to the shorter one (m).
pub fn rms_distance(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Option<f64> {
    let n = a.len().min(b.len());
    (n > 0).then(|| ((0..n).map(|i| (a[i] - b[i]).norm_squared()).sum::<f64>() / n as f64).sqrt())
}

/// The reference engine of a policy: its source engine (MuJoCo for the trot) if evaluated, else
/// the first engine of the report.
pub fn reference_engine(source: Option<EngineId>, engines: &[EngineId]) -> Option<EngineId> {
    let want = source.unwrap_or(EngineId::Mujoco);
    engines
        .iter()
        .copied()
        .find(|e| *e == want)
        .or_else(|| engines.first().copied())
}

/// Trajectory RMS and IMU correlations of episodes against the reference engine's, episode by
/// episode (same seeds): `(rms, velocity correlations, gyro correlations)` of the episodes where
/// they are defined.
fn against_reference(
    eps: &[EpisodeRecord],
    reference: &[EpisodeRecord],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut rms, mut cv, mut cg) = (vec![], vec![], vec![]);
    for (e, re) in eps.iter().zip(reference) {
        if let Some(x) = rms_distance(&e.summary.trajectory, &re.summary.trajectory) {
            rms.push(x);
        }
        let ch = |ep: &EpisodeRecord, c: usize| ep.imu.iter().map(|v| v[c]).collect::<Vec<f64>>();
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
    (rms, cv, cg)
}

/// The metrics of every cell of `keys` from its episodes (`records`, in the order of `keys`),
/// without [`CellMetrics::best_here_retention`] ([`fill_best_here`] sets it).
pub fn cell_metrics(
    cfg: &TransferConfig,
    keys: &[CellKey],
    records: &[Vec<EpisodeRecord>],
) -> Vec<CellMetrics> {
    let mut cells = vec![];
    for (key, eps) in keys.iter().zip(records) {
        let source = &cfg.policies[key.policy];
        let refb = reference_engine(source.source_engine(), &cfg.engines);
        let ref_eps = refb
            .and_then(|rb| {
                keys.iter().position(|k| {
                    k.policy == key.policy && k.engine == rb && k.terrain == key.terrain
                })
            })
            .map(|i| &records[i]);
        let d: Vec<f64> = eps.iter().map(|e| e.summary.distance_m).collect();
        let (md, sd) = mean_std(&d);
        let cots: Vec<f64> = eps
            .iter()
            .filter_map(|e| e.summary.cost_of_transport)
            .collect();
        let (rms, cv, cg) = ref_eps
            .map(|r| against_reference(eps, r))
            .unwrap_or_default();
        let ref_mean =
            ref_eps.map(|r| mean(&r.iter().map(|e| e.summary.distance_m).collect::<Vec<_>>()));
        let ended = |f: fn(&EpisodeEnd) -> bool| {
            rate(
                eps.iter()
                    .filter(|e| e.summary.termination.as_ref().is_some_and(f))
                    .count(),
                eps.len(),
            )
        };
        cells.push(CellMetrics {
            policy: source.label.clone(),
            source_backend: source.source_engine(),
            train_terrain: source.train_terrain().map(str::to_string),
            target_backend: key.engine,
            terrain: cfg.specs.terrains[key.terrain].name.clone(),
            episodes: eps.len(),
            pass_rate: rate(eps.iter().filter(|e| e.summary.passed).count(), eps.len()),
            fall_rate: ended(EpisodeEnd::is_fall),
            divergence_rate: ended(EpisodeEnd::is_divergence),
            mean_distance_m: md,
            std_distance_m: sd,
            mean_speed_mps: mean(
                &eps.iter()
                    .map(|e| e.summary.mean_speed_mps)
                    .collect::<Vec<_>>(),
            ),
            cost_of_transport: mean_if_any(&cots),
            distance_retention: ref_mean.filter(|m| m.abs() > 1e-6).map(|m| md / m),
            reference_distance_m: ref_mean,
            best_here_retention: None,
            rms_position_vs_reference_m: mean_if_any(&rms),
            imu_velocity_correlation: mean_if_any(&cv),
            imu_gyro_correlation: mean_if_any(&cg),
            reference_backend: refb.unwrap_or(key.engine),
        });
    }
    cells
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
    pub source_backend: EngineId,
    /// Engine evaluated on.
    pub target_backend: EngineId,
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
    let find = |policy: &str, engine: EngineId, terrain: &str| {
        cells
            .iter()
            .find(|c| c.policy == policy && c.target_backend == engine && c.terrain == terrain)
    };
    for plain in cells.iter().filter(|c| {
        c.train_terrain.as_deref() == Some(c.terrain.as_str()) && !c.policy.ends_with("-dr")
    }) {
        let Some(src) = plain.source_backend.filter(|s| *s != plain.target_backend) else {
            continue;
        };
        let dr_label = format!("{}-dr", plain.policy);
        let (Some(dr), Some(plain_src), Some(dr_src)) = (
            find(&dr_label, plain.target_backend, &plain.terrain),
            find(&plain.policy, src, &plain.terrain),
            find(&dr_label, src, &plain.terrain),
        ) else {
            continue;
        };
        out.push(RandomizationPair {
            policy: plain.policy.clone(),
            source_backend: src,
            target_backend: plain.target_backend,
            terrain: plain.terrain.clone(),
            source_distance_m: [plain_src.mean_distance_m, dr_src.mean_distance_m],
            source_pass_rate: [plain_src.pass_rate, dr_src.pass_rate],
            distance_retention: [plain.distance_retention, dr.distance_retention],
            target_pass_rate: [plain.pass_rate, dr.pass_rate],
        });
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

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
    fn the_reference_is_the_source_engine_or_mujoco_or_the_first() {
        let all = [EngineId::Mujoco, EngineId::Rapier, EngineId::Pybullet];
        assert_eq!(
            reference_engine(Some(EngineId::Rapier), &all),
            Some(EngineId::Rapier)
        );
        assert_eq!(reference_engine(None, &all), Some(EngineId::Mujoco));
        assert_eq!(
            reference_engine(None, &[EngineId::Pybullet, EngineId::Rapier]),
            Some(EngineId::Pybullet)
        );
        assert_eq!(reference_engine(None, &[]), None);
    }

    /// A cell of `policy` (trained on MuJoCo planks) on `target` and `terrain`.
    pub(crate) fn cell(
        policy: &str,
        target: EngineId,
        terrain: &str,
        dist: f64,
        pass: f64,
    ) -> CellMetrics {
        CellMetrics {
            policy: policy.into(),
            source_backend: Some(EngineId::Mujoco),
            train_terrain: Some("planks".into()),
            target_backend: target,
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
            reference_backend: EngineId::Mujoco,
        }
    }

    #[test]
    fn randomization_pairs_match_plain_and_dr_policies_on_their_own_terrain() {
        use EngineId::{Mujoco, Rapier};
        let p = "ppo-mujoco-planks-s0";
        let d = "ppo-mujoco-planks-s0-dr";
        let cells = vec![
            cell(p, Mujoco, "planks", 3.0, 0.9),
            cell(p, Rapier, "planks", 1.5, 0.5),
            cell(p, Rapier, "flat", 2.0, 1.0),
            cell(d, Mujoco, "planks", 2.0, 0.8),
            cell(d, Rapier, "planks", 1.8, 0.7),
            // A policy without a randomised twin is left out.
            cell("ppo-mujoco-planks-s1", Rapier, "planks", 1.0, 0.1),
        ];
        let pairs = randomization_pairs(&cells);
        assert_eq!(pairs.len(), 1, "{pairs:?}");
        let q = &pairs[0];
        assert_eq!((q.policy.as_str(), q.target_backend), (p, Rapier));
        assert_eq!(q.source_distance_m, [3.0, 2.0]);
        assert_eq!(q.source_pass_rate, [0.9, 0.8]);
        assert_eq!(q.target_pass_rate, [0.5, 0.7]);
        assert_eq!(q.distance_retention, [Some(0.5), Some(0.9)]);
    }

    #[test]
    fn best_here_is_the_farthest_gait_on_the_engine_over_the_reference_distance() {
        use EngineId::{Mujoco, Rapier};
        let p = "ppo-mujoco-planks-s0";
        let mut cells = vec![
            cell(p, Mujoco, "planks", 3.0, 0.9),
            cell(p, Rapier, "planks", 1.5, 0.5),
            // The farthest gait on rapier planks: 2.1 m.
            cell("ppo-rapier-planks-s0", Rapier, "planks", 2.1, 0.9),
            // Other terrains and engines do not count.
            cell("trot", Rapier, "flat", 9.0, 1.0),
            cell("trot", Mujoco, "planks", 5.0, 1.0),
        ];
        cells[2].source_backend = Some(Rapier);
        cells[2].reference_distance_m = Some(2.1);
        cells[2].distance_retention = Some(1.0);
        fill_best_here(&mut cells);
        // 2.1 m / p's 3 m on mujoco.
        assert!((cells[1].best_here_retention.unwrap() - 0.7).abs() < 1e-12);
        assert!((cells[0].best_here_retention.unwrap() - 5.0 / 3.0).abs() < 1e-12);
        assert!((cells[2].best_here_retention.unwrap() - 1.0).abs() < 1e-12);
    }
}
