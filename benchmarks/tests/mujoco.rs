//! rat-bench with the `mujoco` feature: the CLI's library paths on the MuJoCo backend (and the
//! package's build.rs RUNPATH for its test binaries).
#![cfg(feature = "mujoco")]

use rat_bench::run::{bench_step, rollout_report};
use rat_bench::{BackendKind, BenchError, with_backend};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_policies::OpenLoopTrot;

#[test]
fn rollout_report_runs_the_mujoco_trot() -> Result<(), BenchError> {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = 16;
    let scene = CompiledScene::new(Scene::shipped("flat").unwrap(), spec).unwrap();
    let kind = BackendKind::parse_compiled("mujoco").unwrap();
    let mut policy = OpenLoopTrot::default();
    let report = with_backend!(kind, &scene, |b| rollout_report(
        b,
        &scene,
        &mut policy,
        "trot",
        0
    ))?;
    assert_eq!(report.backend, "mujoco");
    assert_eq!(report.summary.rl_steps, 16);
    assert!(
        report.summary.distance_m > 0.05,
        "{}",
        report.summary.distance_m
    );
    Ok(())
}

#[test]
fn bench_step_reports_both_rates() {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = u32::MAX;
    let scene = CompiledScene::new(Scene::shipped("flat").unwrap(), spec).unwrap();
    let b = rat_mujoco::MujocoBackend::new(&scene)
        .map_err(BenchError::from)
        .unwrap();
    let r = bench_step(b, &scene, 2_000).unwrap();
    assert!(r.raw_steps_per_second > 0.0 && r.env_steps_per_second > 0.0);
    assert!((r.overhead_ratio - r.raw_steps_per_second / r.env_steps_per_second).abs() < 1e-12);
}
