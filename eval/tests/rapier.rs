//! rat-eval on the default engine: rollouts, the step benchmark, the trot's tables and the main
//! job itself (both reports).
#![cfg(feature = "rapier")]

use rat_core::engine::EngineId;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene, TerrainSpec};
use rat_eval::EvalError;
use rat_eval::policy::discover_policies;
use rat_eval::registry::builtin;
use rat_eval::render::tables::{main_job_summary, rollout_markdown};
use rat_eval::report::{MainJobConfig, ReportSpecs, main_job, trot_stats, trot_table};
use rat_eval::rollout::{bench_step, rollout_report};
use rat_policies::OpenLoopTrot;

#[test]
fn rapier_is_in_the_default_registry() {
    assert_eq!(builtin().parse("rapier").unwrap(), EngineId::Rapier);
}

#[test]
fn rollout_report_runs_the_trot_on_rapier() -> Result<(), EvalError> {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = 16;
    let scene = CompiledScene::new(Scene::shipped("flat")?, spec)?;
    let compiled = builtin().compile(EngineId::Rapier, &scene)?;
    let r = rollout_report(compiled.as_ref(), &mut OpenLoopTrot::default(), "trot", 0)?;
    assert_eq!(r.backend, EngineId::Rapier);
    assert_eq!(r.summary.rl_steps, 16);
    assert!(r.summary.distance_m > 0.05, "{} m", r.summary.distance_m);
    assert!(!r.summary.terminated);
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["backend"], "rapier");
    assert_eq!(json["termination"], serde_json::Value::Null);
    Ok(())
}

#[test]
fn bench_step_reports_consistent_rates() -> Result<(), EvalError> {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = rat_core::limits::MAX_RL_STEPS;
    let scene = CompiledScene::new(Scene::shipped("flat")?, spec)?;
    let compiled = builtin().compile(EngineId::Rapier, &scene)?;
    let r = bench_step(compiled.as_ref(), 3000)?;
    assert!(r.raw_steps_per_second > 0.0 && r.env_steps_per_second > 0.0);
    assert!((r.overhead_ratio - r.raw_steps_per_second / r.env_steps_per_second).abs() < 1e-9);
    assert!(r.physics_steps >= 3000 - 47 * 8);
    assert_eq!(serde_json::to_value(&r).unwrap()["clock"], "thread_cpu");
    Ok(())
}

#[test]
fn the_main_job_tabulates_every_terrain() {
    let rows = trot_table(&builtin(), &[EngineId::Rapier], &ReportSpecs::shipped(), 8).unwrap();
    assert_eq!(rows.len(), TerrainSpec::NAMES.len());
    for (row, name) in rows.iter().zip(TerrainSpec::NAMES) {
        assert_eq!(row.terrain, name);
        assert_eq!(row.summary.rl_steps, 8);
    }
    let table = rollout_markdown(&rows);
    assert_eq!(table.lines().count(), 2 + rows.len());
    assert!(table.contains("| rapier | planks | trot |"));
}

#[test]
fn the_main_job_writes_both_reports_with_the_trot_and_the_shipped_policies() {
    let out = tempfile::tempdir().unwrap();
    let policies = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/policies");
    let job = main_job(
        &builtin(),
        &MainJobConfig {
            engines: vec![EngineId::Rapier],
            specs: ReportSpecs::shipped(),
            policies: policies.clone(),
            episodes: 1,
            rl_steps: Some(8),
            threads: 2,
            out: out.path().to_path_buf(),
        },
    )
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
        discover_policies(&policies).unwrap().len()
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
    assert_eq!(rapier.backend, EngineId::Rapier);
    // The contact scenes, each within 2 % of its answer (the calibrated mapping).
    assert_eq!(rapier.contact.len(), 6);
    assert!(
        rapier.contact.iter().all(|c| c.relative_error.abs() < 0.02),
        "{:?}",
        rapier.contact
    );
    let md = std::fs::read_to_string(out.path().join("conformance/report.md")).unwrap();
    assert!(md.contains("| rapier | step_edge |"), "{md}");
    let summary = main_job_summary(&job);
    assert!(summary.contains("| trot | rapier |"), "{summary}");
    assert!(summary.contains("| rapier | +0.20 % |"), "{summary}");
}

#[test]
fn the_main_job_refuses_a_corrupt_policy_file_and_zero_episodes() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("bad")).unwrap();
    std::fs::write(dir.path().join("bad/policy.json"), b"{\"env_spec\": 3").unwrap();
    let mut cfg = MainJobConfig {
        engines: vec![EngineId::Rapier],
        specs: ReportSpecs::shipped(),
        policies: dir.path().to_path_buf(),
        episodes: 1,
        rl_steps: Some(2),
        threads: 1,
        out: dir.path().join("out"),
    };
    let err = main_job(&builtin(), &cfg).unwrap_err();
    assert!(matches!(err, EvalError::Checkpoint(_)), "{err:?}");
    cfg.episodes = 0;
    let err = main_job(&builtin(), &cfg).unwrap_err();
    assert!(
        matches!(
            err,
            EvalError::Config {
                field: "episodes",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(!dir.path().join("out").exists(), "nothing written");
}

/// `rat-bench report --trot-only --episodes N`: one row per terrain, each over the reset seeds
/// `0..N` with the evaluation start noise; the row's distances (m) are those of single rollouts
/// from the same seeds, bit for bit, and its figures are their statistics.
#[test]
fn trot_stats_are_the_statistics_of_seeded_noisy_rollouts() -> Result<(), EvalError> {
    let registry = builtin();
    let rows = trot_stats(
        &registry,
        &[EngineId::Rapier],
        &ReportSpecs::shipped(),
        3,
        16,
        2,
    )?;
    assert_eq!(rows.len(), TerrainSpec::NAMES.len());
    let mut spec = EnvSpec::shipped();
    spec.episode.init_noise = rat_core::spec::InitNoiseSpec::evaluation();
    let flat = &rows[0];
    assert_eq!((flat.terrain.as_str(), flat.episodes), ("flat", 3));
    spec.episode.max_rl_steps = 16;
    let scene = CompiledScene::new(Scene::shipped("flat")?, spec)?;
    let compiled = registry.compile(EngineId::Rapier, &scene)?;
    let mut distances = vec![];
    for seed in 0..3 {
        let r = rollout_report(
            compiled.as_ref(),
            &mut OpenLoopTrot::default(),
            "trot",
            seed,
        )?;
        distances.push(r.summary.distance_m);
    }
    assert_eq!(flat.distances_m(), distances);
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
