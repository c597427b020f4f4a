//! rat-eval with the `mujoco` feature: rollouts and the step benchmark on MuJoCo (and the
//! package's build.rs RUNPATH for its test binaries).
#![cfg(feature = "mujoco")]

use rat_core::engine::EngineId;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_eval::EvalError;
use rat_eval::registry::builtin;
use rat_eval::rollout::{bench_step, rollout_report};
use rat_policies::OpenLoopTrot;

#[test]
fn rollout_report_runs_the_mujoco_trot() -> Result<(), EvalError> {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = 16;
    let scene = CompiledScene::new(Scene::shipped("flat")?, spec)?;
    let compiled = builtin().compile(EngineId::Mujoco, &scene)?;
    let report = rollout_report(compiled.as_ref(), &mut OpenLoopTrot::default(), "trot", 0)?;
    assert_eq!(report.backend, EngineId::Mujoco);
    assert_eq!(report.summary.rl_steps, 16);
    assert!(
        report.summary.distance_m > 0.05,
        "{}",
        report.summary.distance_m
    );
    Ok(())
}

#[test]
fn bench_step_reports_both_rates() -> Result<(), EvalError> {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = rat_core::limits::MAX_RL_STEPS;
    let scene = CompiledScene::new(Scene::shipped("flat")?, spec)?;
    let compiled = builtin().compile(EngineId::Mujoco, &scene)?;
    let r = bench_step(compiled.as_ref(), 2_000)?;
    assert!(r.raw_steps_per_second > 0.0 && r.env_steps_per_second > 0.0);
    assert!((r.overhead_ratio - r.raw_steps_per_second / r.env_steps_per_second).abs() < 1e-12);
    Ok(())
}
