//! The CLI's library on the default backend: rollouts, the step benchmark and the main job's
//! trot table, and the main job itself (both reports).
#![cfg(feature = "rapier")]

use rat_bench::report::{markdown_table, trot_table};
use rat_bench::run::{bench_step, rollout_report};
use rat_bench::{BackendKind, BenchError, with_backend};
use rat_core::scene::CompiledScene;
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
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = 16;
    let scene = CompiledScene::new(Scene::shipped("flat")?, spec)?;
    let mut p = OpenLoopTrot::default();
    let r = with_backend!(BackendKind::Rapier, &scene, |b| rollout_report(
        b, &scene, &mut p, "trot", 0
    ))?;
    assert_eq!(r.backend, "rapier");
    assert_eq!(r.summary.rl_steps, 16);
    assert!(r.summary.distance_m > 0.05, "{} m", r.summary.distance_m);
    assert!(!r.summary.terminated);
    Ok(())
}

#[test]
fn bench_step_reports_consistent_rates() -> Result<(), BenchError> {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = u32::MAX;
    let scene = CompiledScene::new(Scene::shipped("flat")?, spec)?;
    let r = with_backend!(BackendKind::Rapier, &scene, |b| bench_step(b, &scene, 3000))?;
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

#[test]
fn the_main_job_writes_both_reports_with_the_trot_and_the_shipped_policies() {
    use rat_bench::report::{MainJobConfig, main_job, main_job_summary};
    let out = tempfile::tempdir().unwrap();
    let policies = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/policies");
    let job = main_job(&MainJobConfig {
        backends: vec![BackendKind::Rapier],
        policies: policies.clone(),
        episodes: 1,
        rl_steps: Some(8),
        threads: 2,
        out: out.path().to_path_buf(),
    })
    .unwrap();
    for f in [
        "conformance/report.md",
        "conformance/report.json",
        "transfer/report.md",
        "transfer/report.json",
    ] {
        assert!(out.path().join(f).is_file(), "{f} missing");
    }
    // Every policy (trot + shipped) on every terrain, 1 episode of 8 RL steps each.
    let shipped = if policies.is_dir() {
        rat_bench::transfer::discover_policies(&policies)
            .unwrap()
            .len()
    } else {
        0
    };
    assert_eq!(
        job.transfer.cells.len(),
        (1 + shipped) * TerrainSpec::NAMES.len()
    );
    let flat_trot = job
        .transfer
        .cells
        .iter()
        .find(|c| c.policy == "trot" && c.terrain == "flat")
        .unwrap();
    // 8 clusters of 47 x 2 ms (one gait period, 0.752 s) at the twin's ~0.1 m/s: 7.5 cm
    // measured; neither standing still or backwards nor a runaway.
    assert!(
        (0.04..0.2).contains(&flat_trot.mean_distance_m),
        "{} m",
        flat_trot.mean_distance_m
    );
    let rapier = &job.conformance.engines[0];
    assert_eq!(rapier.backend, "rapier");
    let summary = main_job_summary(&job);
    assert!(summary.contains("| trot | rapier |"), "{summary}");
    assert!(summary.contains("| rapier | +0.20 % |"), "{summary}");
}

#[test]
fn the_main_job_refuses_a_corrupt_policy_file() {
    use rat_bench::report::{MainJobConfig, main_job};
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("bad")).unwrap();
    std::fs::write(dir.path().join("bad/policy.json"), b"{\"env_spec\": 3").unwrap();
    let err = main_job(&MainJobConfig {
        backends: vec![BackendKind::Rapier],
        policies: dir.path().to_path_buf(),
        episodes: 1,
        rl_steps: Some(2),
        threads: 1,
        out: dir.path().join("out"),
    })
    .unwrap_err();
    assert!(matches!(err, BenchError::Checkpoint(_)), "{err:?}");
}

/// `rat-bench report --trot-only --episodes N`: one row per terrain, each over the reset seeds
/// `0..N` with the evaluation start noise; the row's distances (m) are those of single rollouts
/// from the same seeds, bit for bit, and its figures are their statistics.
#[test]
fn trot_stats_are_the_statistics_of_seeded_noisy_rollouts() -> Result<(), BenchError> {
    let rows = rat_bench::report::trot_stats(&[BackendKind::Rapier], 3, 16)?;
    assert_eq!(rows.len(), TerrainSpec::NAMES.len());
    let mut spec = EnvSpec::shipped();
    spec.episode.init_noise = rat_core::spec::InitNoiseSpec::evaluation();
    let flat = &rows[0];
    assert_eq!((flat.terrain.as_str(), flat.episodes), ("flat", 3));
    spec.episode.max_rl_steps = 16;
    let scene = CompiledScene::new(Scene::shipped("flat")?, spec)?;
    let mut distances = vec![];
    for seed in 0..3 {
        let mut p = OpenLoopTrot::default();
        let r = with_backend!(BackendKind::Rapier, &scene, |b| rollout_report(
            b, &scene, &mut p, "trot", seed
        ))?;
        distances.push(r.summary.distance_m);
    }
    assert_eq!(flat.distances_m, distances);
    let mean = distances.iter().sum::<f64>() / 3.0;
    assert!((flat.mean_distance_m - mean).abs() < 1e-12, "{flat:?}");
    // The start noise makes the seeds differ (by well under a millimetre to centimetres).
    assert!(distances[0] != distances[1], "{distances:?}");
    assert!(
        flat.std_distance_m > 0.0 && flat.std_distance_m < 0.05,
        "{flat:?}"
    );
    Ok(())
}
