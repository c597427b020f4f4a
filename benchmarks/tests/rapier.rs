//! The CLI's library on the default backend: rollouts, the step benchmark and the main job's
//! trot table.
#![cfg(feature = "rapier")]

use rat_bench::report::{markdown_table, trot_table};
use rat_bench::run::{bench_step, rollout_report};
use rat_bench::{BackendKind, BenchError, with_backend};
use rat_core::spec::{EnvSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;

#[test]
fn rapier_is_compiled_by_default() {
    assert!(BackendKind::Rapier.is_compiled());
    assert_eq!(
        BackendKind::parse_compiled("rapier").unwrap(),
        BackendKind::Rapier
    );
}

#[test]
fn rollout_report_runs_the_trot_on_rapier() -> Result<(), BenchError> {
    let scene = Scene::shipped("flat")?;
    let mut p = OpenLoopTrot::default();
    let r = with_backend!(BackendKind::Rapier, &scene, |b| rollout_report(
        b,
        &scene,
        &EnvSpec::shipped(),
        &mut p,
        "trot",
        0,
        16
    ))?;
    assert_eq!(r.backend, "rapier");
    assert_eq!(r.summary.rl_steps, 16);
    assert!(r.summary.distance_m > 0.05, "{} m", r.summary.distance_m);
    assert!(!r.summary.terminated);
    Ok(())
}

#[test]
fn bench_step_reports_consistent_rates() -> Result<(), BenchError> {
    let scene = Scene::shipped("flat")?;
    let r = with_backend!(BackendKind::Rapier, &scene, |b| bench_step(
        b,
        &scene,
        &EnvSpec::shipped(),
        3000
    ))?;
    assert!(r.raw_steps_per_second > 0.0 && r.env_steps_per_second > 0.0);
    assert!((r.overhead_ratio - r.raw_steps_per_second / r.env_steps_per_second).abs() < 1e-9);
    assert!(r.physics_steps >= 3000 - 47 * 8);
    Ok(())
}

#[test]
fn the_main_job_tabulates_every_terrain() {
    let rows = trot_table(&[BackendKind::Rapier], 8).unwrap();
    assert_eq!(rows.len(), TerrainSpec::NAMES.len());
    for (row, name) in rows.iter().zip(TerrainSpec::NAMES) {
        assert_eq!(row.terrain, name);
        assert_eq!(row.summary.rl_steps, 8);
    }
    let table = markdown_table(&rows);
    assert_eq!(table.lines().count(), 2 + rows.len());
    assert!(table.contains("| rapier | planks | trot |"));
}
