//! `rat-bench train` end to end on the treadmill test backend (no physics engine is needed): the
//! output files, the JSON summary, resuming a stopped run, and the errors a person can act on.

use rat_bench::BenchError;
use rat_bench::train::{TrainOptions, TrainSummary, train};
use rat_core::engine::{EngineId, FromFn};
use rat_core::env::Env;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::scene::CompiledScene;
use rat_core::spec::{ActionSpace, EnvSpec, Scene};
use rat_policies::checkpoint::{Checkpoint, PolicyFile};
use rat_policies::error::{CheckpointError, TrainError};
use rat_policies::testing::Treadmill;
use rat_policies::trainer::ProgressRow;
use rat_policies::{PpoConfig, TrainSetup};
use std::path::Path;
use std::process::Command;
use std::sync::Arc;

fn setup(seed: u64, envs: usize) -> TrainSetup {
    // SB3's defaults (network output 0 at the start): the treadmill's mechanics tests were written
    // for them; the shipped config's initial action is the trot's a = 1.
    let mut config = PpoConfig::sb3();
    config.n_steps = 64;
    config.n_epochs = 2;
    let mut env_spec = EnvSpec::shipped();
    env_spec.episode.max_rl_steps = 40;
    env_spec.episode.settle_steps = 50;
    TrainSetup {
        scene: Scene::shipped("flat").unwrap(),
        env_spec,
        config,
        seed,
        num_envs: envs,
    }
}

fn opts(out: &Path, rl_steps: u64) -> TrainOptions {
    TrainOptions {
        rl_steps,
        out: out.to_path_buf(),
        resume: false,
        checkpoint_every: 1,
        max_updates: None,
        progress: false,
        snapshot_every: None,
    }
}

fn run(s: TrainSetup, o: &TrainOptions) -> Result<TrainSummary, BenchError> {
    train(
        s,
        Arc::new(FromFn::new(EngineId::Custom("treadmill"), Treadmill::build)),
        o,
    )
}

/// CSV rows without the wall-clock columns (the only ones allowed to differ between runs).
fn csv_without_times(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let skip: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| h.ends_with("_seconds"))
        .map(|(i, _)| i)
        .collect();
    text.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !skip.contains(i))
                .map(|(_, v)| v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

fn timeless(c: Checkpoint) -> Checkpoint {
    c.without_wall_clock()
}

#[test]
fn training_writes_every_output_and_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let s = run(setup(1, 2), &opts(&out, 300)).unwrap();
    // Whole updates of 64 * 2 steps until at least 300.
    assert_eq!((s.rl_steps, s.updates), (384, 3));
    assert!(
        s.physics_steps > s.rl_steps * 47,
        "settling included: {}",
        s.physics_steps
    );
    assert!(s.rl_steps_per_second > 0.0 && s.physics_steps_per_second > s.rl_steps_per_second);
    assert!(
        s.peak_rss_mb.is_some_and(|m| m > 1.0 && m < 300.0),
        "{:?}",
        s.peak_rss_mb
    );
    assert!(s.final_mean_return.is_some() && s.final_mean_distance_m.is_some());
    assert_eq!(
        (s.backend.name(), s.terrain.as_str(), s.action_space.name()),
        ("treadmill", "flat", "hierarchical")
    );
    let json = serde_json::to_value(&s).unwrap();
    for key in [
        "rl_steps",
        "physics_steps",
        "wall_seconds",
        "rl_steps_per_second",
        "physics_steps_per_second",
        "peak_rss_mb",
        "final_mean_return",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }

    let csv = std::fs::read_to_string(&s.files.progress_csv).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], ProgressRow::CSV_HEADER);
    for col in [
        "rl_steps",
        "physics_steps",
        "wall_seconds",
        "mean_return",
        "std_return",
        "mean_distance_m",
        "policy_std",
        "policy_loss",
        "value_loss",
        "entropy_loss",
        "approx_kl",
        "clip_fraction",
    ] {
        assert!(lines[0].split(',').any(|h| h == col), "{col}");
    }
    assert_eq!(lines.len(), 4);
    assert!(lines[3].starts_with("2,384,"));
    let svg = std::fs::read_to_string(&s.files.curve_svg).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("<polyline"));
    let ck = Checkpoint::load(&s.files.checkpoint).unwrap();
    assert_eq!(ck.counters.rl_steps, 384);
    let policy = PolicyFile::load(&s.files.policy).unwrap();
    assert_eq!(policy.trained.rl_steps, 384);
    assert_eq!(policy.policy.params, ck.policy.params);
    // Only the four outputs: no temporary file is left behind.
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 4);
}

#[test]
fn a_stopped_run_resumes_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let full = run(setup(5, 2), &opts(&a, 512)).unwrap();
    // Stop after 2 of the 4 updates, then resume.
    let first = run(
        setup(5, 2),
        &TrainOptions {
            max_updates: Some(2),
            ..opts(&b, 512)
        },
    )
    .unwrap();
    assert_eq!(first.rl_steps, 256);
    let second = run(
        setup(5, 2),
        &TrainOptions {
            resume: true,
            ..opts(&b, 512)
        },
    )
    .unwrap();
    assert!(second.resumed);
    assert_eq!((second.start_rl_steps, second.rl_steps), (256, 512));
    assert_eq!(
        timeless(Checkpoint::load(b.join("checkpoint.json")).unwrap()),
        timeless(Checkpoint::load(a.join("checkpoint.json")).unwrap())
    );
    assert_eq!(
        PolicyFile::load(b.join("policy.json")).unwrap(),
        PolicyFile::load(a.join("policy.json")).unwrap()
    );
    assert_eq!(
        csv_without_times(&b.join("progress.csv")),
        csv_without_times(&a.join("progress.csv"))
    );
    assert_eq!(full.final_mean_return, second.final_mean_return);
    // Resuming a finished run changes nothing.
    let again = run(
        setup(5, 2),
        &TrainOptions {
            resume: true,
            ..opts(&b, 512)
        },
    )
    .unwrap();
    assert_eq!(again.rl_steps, 512);
}

#[test]
fn bad_requests_are_errors_a_person_can_act_on() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let e = run(
        setup(1, 1),
        &TrainOptions {
            resume: true,
            ..opts(&out, 64)
        },
    )
    .unwrap_err();
    assert!(
        matches!(e, BenchError::NothingToResume { .. }) && e.exit_code() == 2,
        "{e}"
    );
    assert!(e.to_string().contains("run without --resume"));
    run(setup(1, 1), &opts(&out, 64)).unwrap();
    let e = run(setup(1, 1), &opts(&out, 128)).unwrap_err();
    assert!(
        matches!(e, BenchError::RunExists { .. }) && e.exit_code() == 2,
        "{e}"
    );
    assert!(e.to_string().contains("--resume"));
    // Another seed, another action space: typed mismatches naming the field.
    let e = run(
        setup(2, 1),
        &TrainOptions {
            resume: true,
            ..opts(&out, 128)
        },
    )
    .unwrap_err();
    assert!(
        matches!(&e, BenchError::Train(TrainError::Checkpoint(CheckpointError::Mismatch { field, .. })) if field == "seed"),
        "{e}"
    );
    assert_eq!(e.exit_code(), 3);
    let mut joint = setup(1, 1);
    joint.env_spec.action_space = ActionSpace::Joint;
    let e = run(
        joint,
        &TrainOptions {
            resume: true,
            ..opts(&out, 128)
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("action_space"), "{e}");
    // A damaged checkpoint.
    let ck = out.join("checkpoint.json");
    let mut bytes = std::fs::read(&ck).unwrap();
    let at = bytes.len() - 100;
    bytes[at] ^= 0x01;
    std::fs::write(&ck, &bytes).unwrap();
    let e = run(
        setup(1, 1),
        &TrainOptions {
            resume: true,
            ..opts(&out, 128)
        },
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            BenchError::Checkpoint(CheckpointError::ChecksumMismatch { .. })
        ) && e.exit_code() == 3,
        "{e}"
    );
    let e = run(
        setup(1, 1),
        &TrainOptions {
            checkpoint_every: 0,
            ..opts(&dir.path().join("x"), 64)
        },
    )
    .unwrap_err();
    assert_eq!(e.exit_code(), 2);
}

#[test]
fn a_trained_policy_file_rolls_out_deterministically() {
    let dir = tempfile::tempdir().unwrap();
    let s = run(setup(3, 1), &opts(dir.path(), 128)).unwrap();
    let file = PolicyFile::load(&s.files.policy).unwrap();
    let mut spec = file.env_spec.clone();
    spec.episode.max_rl_steps = 200;
    let scene = CompiledScene::new(Scene::shipped("flat").unwrap(), spec).unwrap();
    let report = |seed| -> RolloutSummary {
        let mut env = Env::new(Treadmill::build(&scene).unwrap(), &scene);
        rollout(&mut env, &mut file.to_policy(), seed, None).unwrap()
    };
    let (a, b) = (report(0), report(0));
    assert_eq!(a.distance_m, b.distance_m);
    assert_eq!(a.rl_steps, 200);
    assert!(a.truncated && a.distance_m > 0.0);
    assert_eq!(
        a.clipped_action_components, 0,
        "the policy's actions are already in range"
    );
}

fn rat_bench(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rat-bench"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_cli_reports_typed_failures_with_exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "n_steps = 0\n").unwrap();
    let r = rat_bench(&[
        "train",
        "--backend",
        "mujoco",
        "--terrain",
        "flat",
        "--rl-steps",
        "10",
        "--out",
        o,
        "--config",
        bad.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(
        r.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(String::from_utf8_lossy(&r.stderr).contains("malformed PPO config"));
    assert!(r.stdout.is_empty(), "stdout carries only the JSON summary");
    let r = rat_bench(&[
        "train",
        "--backend",
        "nosuch",
        "--terrain",
        "flat",
        "--rl-steps",
        "10",
        "--out",
        o,
    ]);
    assert_eq!(r.status.code(), Some(2));
    let r = rat_bench(&[
        "train",
        "--backend",
        "mujoco",
        "--terrain",
        "moon",
        "--rl-steps",
        "10",
        "--out",
        o,
    ]);
    assert_eq!(r.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&r.stderr).contains("unknown terrain"));
    let r = rat_bench(&[
        "train",
        "--backend",
        "mujoco",
        "--terrain",
        "flat",
        "--rl-steps",
        "10",
        "--out",
        o,
        "--action-space",
        "wings",
    ]);
    assert_eq!(
        r.status.code(),
        Some(2),
        "clap rejects an unknown action space"
    );
    let r = rat_bench(&[
        "rollout",
        "--policy",
        dir.path().join("missing.json").to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(3));
    // A damaged policy file is a typed error, not a panic.
    let p = dir.path().join("p.json");
    std::fs::write(&p, "{\"format\":\"rat-ppo-policy\",\"version\":1,\"crc32\":\"00000000\",\"body_bytes\":10,\"body\":\n{}\n}\n").unwrap();
    let r = rat_bench(&["rollout", "--policy", p.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(3));
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("truncated"),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
}
