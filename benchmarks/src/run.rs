//! Rollouts and step benchmarks, generic over the backend.

use crate::error::BenchError;
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::policy::Policy;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::scene::CompiledScene;

use rat_core::timing::Stopwatch;
use serde::Serialize;
use std::time::Instant;

/// The JSON object `rat-bench rollout --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct RolloutReport {
    /// Backend name.
    pub backend: String,
    /// Terrain name.
    pub terrain: String,
    /// Policy name or path.
    pub policy: String,
    /// Wall-clock time of the rollout, settling included (s).
    pub wall_seconds: f64,
    /// Physics steps per wall-clock second.
    pub physics_steps_per_second: f64,
    /// The episode's figures.
    #[serde(flatten)]
    pub summary: RolloutSummary,
}

/// Runs one episode of `policy` on `backend` and reports it.
///
/// # Errors
/// [`BenchError`] from the env, policy or backend.
pub fn rollout_report<B: PhysicsBackend, P: Policy + ?Sized>(
    backend: B,
    scene: &CompiledScene,
    policy: &mut P,
    policy_label: &str,
    seed: u64,
) -> Result<RolloutReport, BenchError> {
    let name = backend.name().to_string();
    let mut env = Env::new(backend, scene);
    let t0 = Instant::now();
    let summary = rollout(&mut env, policy, seed, None)?;
    let wall = t0.elapsed().as_secs_f64();
    Ok(RolloutReport {
        backend: name,
        terrain: scene.terrain().name.clone(),
        policy: policy_label.to_string(),
        wall_seconds: wall,
        physics_steps_per_second: summary.physics_steps as f64 / wall.max(1e-12),
        summary,
    })
}

/// The JSON object `rat-bench bench-step --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct StepBenchReport {
    /// Backend name.
    pub backend: String,
    /// Terrain name.
    pub terrain: String,
    /// Physics steps timed in each phase.
    pub physics_steps: u64,
    /// Bare engine steps per second ([`PhysicsBackend::raw_step`], fixed targets, no sensing).
    pub raw_steps_per_second: f64,
    /// Physics steps per second through the env (mapping, IK, sensing, filter, reward included).
    pub env_steps_per_second: f64,
    /// `raw_steps_per_second / env_steps_per_second`: 1.0 means the env costs nothing.
    pub overhead_ratio: f64,
    /// `(overhead_ratio - 1) * 100`: the env's cost over raw stepping (%).
    pub overhead_percent: f64,
    /// The clock of the rates above: `thread_cpu` (the benchmarking thread's CPU time, robust on
    /// a shared machine; backends stepping in another process are not counted) or `wall`.
    pub clock: String,
    /// Bare engine steps per wall-clock second.
    pub raw_steps_per_wall_second: f64,
    /// Env physics steps per wall-clock second.
    pub env_steps_per_wall_second: f64,
}

/// Times env steps of the open-loop trot against bare engine steps replaying the same joint
/// targets from the same state, alternating blocks so that both see the same machine conditions,
/// and reports the ratio.
///
/// Each round resets the env (untimed), snapshots the backend, times `step` calls of the env
/// (mapping, IK, sensing, filter, reward), restores the snapshot and times
/// [`PhysicsBackend::raw_step`] with the very targets the env sent, set directly. Both phases
/// integrate the same trajectory, so the ratio measures the env's cost, not a difference in
/// contacts.
///
/// # Errors
/// [`BenchError`] from the env or backend.
pub fn bench_step<B: PhysicsBackend>(
    backend: B,
    scene: &CompiledScene,
    physics_steps: u64,
) -> Result<StepBenchReport, BenchError> {
    let name = backend.name().to_string();
    let mut env = Env::new(backend, scene);
    let n_step = u64::from(env.physics_steps_per_step());
    let clusters = (physics_steps / n_step).max(1);
    let rounds = 16u64;
    let per_round = clusters.div_ceil(rounds);
    // The targets the env sends at gait steps 0.., computed before any timing.
    let mapper = env.mapper().clone();
    let targets = (0..per_round * n_step)
        .map(|k| mapper.map(k, [1.0; 4]).map(|m| m.targets))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| BenchError::Env(e.into()))?;
    // Warm up both paths.
    env.reset(0)?;
    for _ in 0..per_round.min(20) {
        if env.step(&[1.0; 4])?.terminated {
            break;
        }
    }
    let (mut raw_s, mut env_s, mut raw_n, mut env_n) = (0.0, 0.0, 0u64, 0u64);
    let (mut raw_w, mut env_w) = (0.0, 0.0);
    for _ in 0..rounds {
        env.reset(0)?;
        let snapshot = env.backend_mut().snapshot()?;
        let t = Stopwatch::start();
        let mut steps = 0u64;
        for _ in 0..per_round {
            let out = env.step(&[1.0; 4])?;
            steps = out.info.physics_steps - u64::from(scene.env().episode.settle_steps);
            if out.terminated {
                break;
            }
        }
        env_s += t.cpu_seconds();
        env_w += t.wall_seconds();
        env_n += steps;
        let b = env.backend_mut();
        b.restore(&snapshot)?;
        let t = Stopwatch::start();
        for target in &targets[..steps as usize] {
            b.set_joint_targets(target);
            b.raw_step()?;
        }
        raw_s += t.cpu_seconds();
        raw_w += t.wall_seconds();
        raw_n += steps;
    }
    let raw = raw_n as f64 / raw_s.max(1e-12);
    let envr = env_n as f64 / env_s.max(1e-12);
    Ok(StepBenchReport {
        backend: name,
        terrain: scene.terrain().name.clone(),
        physics_steps: env_n,
        raw_steps_per_second: raw,
        env_steps_per_second: envr,
        overhead_ratio: raw / envr,
        overhead_percent: (raw / envr - 1.0) * 100.0,
        clock: "thread_cpu".into(),
        raw_steps_per_wall_second: raw_n as f64 / raw_w.max(1e-12),
        env_steps_per_wall_second: env_n as f64 / env_w.max(1e-12),
    })
}
