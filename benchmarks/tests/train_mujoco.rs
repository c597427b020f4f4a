//! `rat-bench train` on the MuJoCo backend (feature `mujoco`): outputs, a stopped and resumed run
//! that is bit-identical to an uninterrupted one on real physics (2 workers, episodes in progress
//! at the checkpoint), and the trained policy file rolled out deterministically.
#![cfg(feature = "mujoco")]

use rat_bench::BenchError;
use rat_bench::train::{TrainOptions, TrainSummary, train};
use rat_core::engine::AnyEngine;
use rat_core::engine::EngineId;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_eval::registry::builtin;
use rat_eval::rollout::rollout_report;
use rat_policies::checkpoint::{Checkpoint, PolicyFile};
use rat_policies::{PpoConfig, TrainSetup};
use std::path::Path;
use std::sync::Arc;

fn setup() -> TrainSetup {
    let mut config = PpoConfig::shipped();
    config.n_steps = 96;
    config.n_epochs = 2;
    let mut env_spec = EnvSpec::shipped();
    env_spec.episode.max_rl_steps = 40;
    TrainSetup {
        scene: Scene::shipped("planks").unwrap(),
        env_spec,
        config,
        seed: 9,
        num_envs: 2,
    }
}

fn run(out: &Path, max_updates: Option<u64>, resume: bool) -> Result<TrainSummary, BenchError> {
    let opts = TrainOptions {
        rl_steps: 576,
        out: out.to_path_buf(),
        resume,
        checkpoint_every: 1,
        max_updates,
        progress: false,
        snapshot_every: None,
    };
    let engine = builtin().get(EngineId::Mujoco)?.clone();
    train(setup(), Arc::new(AnyEngine(engine)), &opts)
}

fn timeless(c: Checkpoint) -> Checkpoint {
    c.without_wall_clock()
}

#[test]
fn mujoco_training_resumes_bit_identically_and_its_policy_rolls_out() -> Result<(), BenchError> {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let full = run(&a, None, false)?;
    assert_eq!(
        (full.backend, full.rl_steps, full.updates),
        (EngineId::Mujoco, 576, 3)
    );
    assert!(full.physics_steps > 576 * 47 && full.peak_rss_mb.is_some());
    assert_eq!(run(&b, Some(1), false)?.rl_steps, 192);
    let resumed = run(&b, None, true)?;
    assert_eq!((resumed.start_rl_steps, resumed.rl_steps), (192, 576));
    let ck = Checkpoint::load(b.join("checkpoint.json")).unwrap();
    assert!(
        ck.envs.iter().any(|e| e.episode_length > 0),
        "episodes in progress at the checkpoint"
    );
    assert_eq!(
        timeless(ck),
        timeless(Checkpoint::load(a.join("checkpoint.json")).unwrap())
    );

    let file = PolicyFile::load(a.join("policy.json")).unwrap();
    let mut spec = file.env_spec.clone();
    spec.episode.max_rl_steps = 40;
    let scene = CompiledScene::new(Scene::shipped("planks").unwrap(), spec)?;
    let compiled = builtin().compile(EngineId::Mujoco, &scene)?;
    let mut distances = vec![];
    for _ in 0..2 {
        let r = rollout_report(compiled.as_ref(), &mut file.to_policy(), "policy.json", 0)?;
        // The barely trained policy may fall on the planks before the 40 RL steps.
        assert!(r.summary.rl_steps == 40 || r.summary.terminated);
        distances.push((r.summary.rl_steps, r.summary.distance_m));
    }
    assert_eq!(distances[0], distances[1], "deterministic evaluation");
    Ok(())
}
