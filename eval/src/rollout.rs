//! One timed episode ([`rollout_report`]) and the env's cost over raw engine steps
//! ([`bench_step`]), on any compiled engine.

use crate::error::EvalError;
use crate::posture::{PostureFigures, PostureRecorder};
use rat_core::backend::PhysicsBackend;
use rat_core::engine::{DynCompiled, EngineId};
use rat_core::policy::Policy;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::timing::Stopwatch;
use serde::Serialize;
use std::time::Instant;

/// The JSON object `rat-bench rollout --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct RolloutReport {
    /// Engine.
    pub backend: EngineId,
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
    /// Clearance and posture while trotting (from the second gait cycle on; `None` for an episode
    /// shorter than that): foot heights, IMU height, pitch, roll, tendon at its limit.
    pub posture: Option<PostureFigures>,
}

/// Runs one episode of `policy` from seed `seed` on a new simulation of `compiled` (its scene's
/// env spec, start noise included) and reports it, with the trot's clearance and posture
/// ([`PostureRecorder`]: the wall time includes reading the bodies' poses at every physics step);
/// `policy_label` names the policy in the report.
///
/// # Errors
/// [`EvalError`] from the engine, env or policy.
pub fn rollout_report<P: Policy + ?Sized>(
    compiled: &dyn DynCompiled,
    policy: &mut P,
    policy_label: &str,
    seed: u64,
) -> Result<RolloutReport, EvalError> {
    let mut env = compiled.env()?;
    env.add_observer(PostureRecorder::new(compiled.scene()));
    let t0 = Instant::now();
    let summary = rollout(&mut env, policy, seed, None)?;
    let wall = t0.elapsed().as_secs_f64();
    let posture = env
        .remove_observer::<PostureRecorder>()
        .map(|r| r.figures())
        .transpose()?
        .flatten();
    Ok(RolloutReport {
        backend: compiled.id(),
        terrain: compiled.scene().terrain().name.clone(),
        policy: policy_label.to_string(),
        wall_seconds: wall,
        physics_steps_per_second: summary.physics_steps as f64 / wall.max(1e-12),
        summary,
        posture,
    })
}

/// The clock a rate is measured with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Clock {
    /// The measuring thread's CPU time (robust on a shared machine; work in other processes, such
    /// as a PyBullet worker, is not counted). Serialised as `thread_cpu`.
    ThreadCpu,
}

/// The JSON object `rat-bench bench-step --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct StepBenchReport {
    /// Engine.
    pub backend: EngineId,
    /// Terrain name.
    pub terrain: String,
    /// Physics steps timed in each phase.
    pub physics_steps: u64,
    /// Bare engine steps per second ([`PhysicsBackend::raw_step`], fixed targets, no sensing;
    /// thread CPU time, see `clock`).
    pub raw_steps_per_second: f64,
    /// Physics steps per second through the env (mapping, IK, sensing, filter, reward included;
    /// thread CPU time).
    pub env_steps_per_second: f64,
    /// `raw_steps_per_second / env_steps_per_second`: 1.0 means the env costs nothing.
    pub overhead_ratio: f64,
    /// `(overhead_ratio - 1) * 100`: the env's cost over raw stepping (%).
    pub overhead_percent: f64,
    /// The clock of the two rates above (`thread_cpu`).
    pub clock: Clock,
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
/// The episodes run in `compiled`'s scene; give it a large `episode.max_rl_steps` so that the
/// time limit does not cut the rounds short.
///
/// # Errors
/// [`EvalError`] from the engine or env.
pub fn bench_step(
    compiled: &dyn DynCompiled,
    physics_steps: u64,
) -> Result<StepBenchReport, EvalError> {
    let scene = compiled.scene().clone();
    let mut env = compiled.env()?;
    let n_step = u64::from(env.physics_steps_per_step());
    let clusters = (physics_steps / n_step).max(1);
    let rounds = 16u64;
    let per_round = clusters.div_ceil(rounds);
    // The targets the env sends at gait steps 0.., computed before any timing.
    let mapper = env.mapper().clone();
    let targets = (0..per_round * n_step)
        .map(|k| mapper.map(k, [1.0; 4]).map(|m| m.targets))
        .collect::<Result<Vec<_>, _>>()?;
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
        backend: compiled.id(),
        terrain: scene.terrain().name.clone(),
        physics_steps: env_n,
        raw_steps_per_second: raw,
        env_steps_per_second: envr,
        overhead_ratio: raw / envr,
        overhead_percent: (raw / envr - 1.0) * 100.0,
        clock: Clock::ThreadCpu,
        raw_steps_per_wall_second: raw_n as f64 / raw_w.max(1e-12),
        env_steps_per_wall_second: env_n as f64 / env_w.max(1e-12),
    })
}
