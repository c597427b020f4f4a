//! The transfer report's episodes: one job per episode of every cell on the shared runner.
//!
//! An episode runs on its worker's env of the cell's engine and scene (reset per episode), so a
//! cell's episodes may run on different workers and backends; the results are the same as on one
//! fresh backend per cell (see [`crate::jobs`]).

use super::{CellKey, TransferConfig};
use crate::error::EvalError;
use crate::jobs::{self, Engines};
use crate::policy::PolicySource;
use rat_core::backend::PhysicsBackend;
use rat_core::engine::Registry;
use rat_core::env::{Env, foot_in_hip_plane};
use rat_core::leg::Leg;
use rat_core::rollout::{RolloutSummary, rollout_observed};
use rat_core::scene::CompiledScene;

/// One evaluated episode.
#[derive(Debug, Clone)]
pub struct EpisodeRecord {
    /// The rollout summary (trajectory included).
    pub summary: RolloutSummary,
    /// Filtered IMU velocity (3, m/s) and gyro (3, rad/s) of every RL step, as the policy observed
    /// them ([`Observation::filtered_imu`](rat_core::env::Observation::filtered_imu)).
    pub imu: Vec<[f64; 6]>,
    /// For the first episode of a cell (seed 0): `(t, LF foot x, LF foot z, LH foot x, LH foot z)`
    /// per physics step, in each hip's leg plane (s, m).
    pub feet: Option<Vec<[f64; 5]>>,
}

/// One episode of `source` from `seed` on `env`; the first episode of a cell (seed 0) is traced
/// for the foot plots.
///
/// # Errors
/// [`EvalError`] from the env or the policy.
pub fn run_episode<B: PhysicsBackend>(
    env: &mut Env<B>,
    source: &PolicySource,
    seed: u64,
) -> Result<EpisodeRecord, EvalError> {
    env.set_tracing(seed == 0);
    let mut policy = source.instantiate();
    let mut imu = vec![];
    let summary = rollout_observed(env, policy.as_mut(), seed, None, |s| {
        imu.push(s.observation.filtered_imu().to_array());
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
    Ok(EpisodeRecord { summary, imu, feet })
}

/// Runs every episode of every cell of `keys` (seeds `0..cfg.episodes`), the scenes given as
/// `scenes[policy][terrain]`; the episodes of each cell in seed order, cells in the order of
/// `keys`.
///
/// # Errors
/// [`EvalError`] from an engine, env or policy (the first failing episode in cell order).
pub fn run_cells(
    registry: &Registry,
    cfg: &TransferConfig,
    scenes: &[Vec<CompiledScene>],
    keys: &[CellKey],
) -> Result<Vec<Vec<EpisodeRecord>>, EvalError> {
    let episodes = cfg.episodes as u64;
    let jobs: Vec<(usize, u64)> = (0..keys.len())
        .flat_map(|k| (0..episodes).map(move |seed| (k, seed)))
        .collect();
    let engines = Engines::new(registry);
    let done = jobs::run(&engines, cfg.threads, &jobs, |w, _, &(k, seed)| {
        let key = keys[k];
        let env = w.env(key.engine, &scenes[key.policy][key.terrain])?;
        let policy = &cfg.policies[key.policy];
        run_episode(env, policy, seed).map_err(|source| EvalError::Episode {
            policy: policy.label.clone(),
            engine: key.engine,
            terrain: env.terrain().name.clone(),
            seed,
            source: Box::new(source),
        })
    })?;
    let mut records: Vec<Vec<EpisodeRecord>> = keys.iter().map(|_| vec![]).collect();
    for (record, &(k, _)) in done.into_iter().zip(&jobs) {
        records[k].push(record);
    }
    Ok(records)
}
