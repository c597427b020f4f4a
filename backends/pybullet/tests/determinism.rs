//! Bit-identical rollouts: the same seed twice, in fresh backends and in one backend reset twice.
use rat_core::backend::{PhysicsBackend, SensorFrame};
use rat_core::engine::{Compiled, Engine};
use rat_core::env::Env;
use rat_core::randomization::{DomainRandomization, Range};
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_policies::OpenLoopTrot;
use rat_pybullet::PyBulletBackend;
use std::sync::Arc;

fn spec(rl_steps: u32) -> EnvSpec {
    let mut s = EnvSpec::shipped();
    s.episode.max_rl_steps = rl_steps;
    s
}

/// The shipped robot on `terrain` with episodes of `rl_steps`.
fn scene(terrain: &str, rl_steps: u32) -> CompiledScene {
    CompiledScene::new(Scene::shipped(terrain).unwrap(), spec(rl_steps)).unwrap()
}

fn bits(s: &RolloutSummary) -> Vec<u64> {
    s.trajectory
        .iter()
        .flat_map(|p| p.iter().map(|v| v.to_bits()))
        .chain([
            s.distance_m.to_bits(),
            s.episode_return.to_bits(),
            s.mechanical_energy_j.to_bits(),
        ])
        .collect()
}

#[test]
fn same_seed_gives_bit_identical_rollouts() {
    let scene = scene("logs", 30);
    let run = || {
        let mut env = Env::new(PyBulletBackend::new(&scene).unwrap(), &scene);
        rollout(&mut env, &mut OpenLoopTrot::default(), 7, None).unwrap()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.rl_steps, 30);
    assert!(
        a.distance_m.abs() > 1e-3,
        "the robot moved: {}",
        a.distance_m
    );
    assert_eq!(bits(&a), bits(&b), "{a:?}\n{b:?}");
}

#[test]
fn reset_returns_to_the_fresh_state_exactly() {
    let scene = scene("planks", 20);
    let mut env = Env::new(PyBulletBackend::new(&scene).unwrap(), &scene);
    let first = rollout(&mut env, &mut OpenLoopTrot::default(), 3, None).unwrap();
    // A different episode in between leaves contacts and warm-start data behind...
    rollout(&mut env, &mut OpenLoopTrot::new(0.5), 4, None).unwrap();
    // ...which the next reset must not see.
    let again = rollout(&mut env, &mut OpenLoopTrot::default(), 3, None).unwrap();
    assert_eq!(bits(&first), bits(&again));
}

#[test]
fn standing_on_the_start_then_resetting_equals_a_fresh_backend() {
    use rat_core::backend::PhysicsBackend;
    let scene = scene("flat", 15);
    let fresh = {
        let mut env = Env::new(PyBulletBackend::new(&scene).unwrap(), &scene);
        rollout(&mut env, &mut OpenLoopTrot::default(), 0, None).unwrap()
    };
    let mut env = Env::new(PyBulletBackend::new(&scene).unwrap(), &scene);
    // Stand exactly where the episode starts: the contact manifolds stay valid across a reset
    // unless the backend drops them.
    let init = env.initial_state(0);
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    b.set_joint_targets(&init.joint_targets);
    for _ in 0..600 {
        b.step().unwrap();
    }
    let after = rollout(&mut env, &mut OpenLoopTrot::default(), 0, None).unwrap();
    assert_eq!(bits(&fresh), bits(&after));
}

/// 200 physics steps of the trot from the standing pose on a backend of `compiled`.
fn trot_frames<E: Engine>(compiled: &Compiled<E>) -> Vec<SensorFrame> {
    let env = compiled.env().unwrap();
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let mut b = env.into_backend();
    b.reset(&init).unwrap();
    (0..200)
        .map(|k| {
            b.set_joint_targets(&mapper.map(k, [1.0; 4]).unwrap().targets);
            b.step().unwrap();
            b.sensors().unwrap()
        })
        .collect()
}

/// A domain-randomisation sample through `Engine::recompile` from the base model simulates
/// exactly as the sample compiled from scratch.
#[test]
fn a_recompiled_sample_runs_as_a_freshly_compiled_one() {
    let dr = DomainRandomization {
        mass_scale: Range::new(0.85, 1.15),
        friction_scale: Range::new(0.6, 1.3),
        kp_scale: Range::new(0.7, 1.3),
        torque_limit_scale: Range::new(0.8, 1.2),
        ..DomainRandomization::default()
    };
    let base = CompiledScene::shipped("planks").unwrap();
    let compiled = Compiled::new(
        Arc::new(rat_pybullet::PyBulletEngine {
            options: rat_pybullet::PyBulletOptions::default(),
            placement: rat_pybullet::Placement::InProcess,
        }),
        &base,
    )
    .unwrap();
    for seed in 0..2 {
        let (sample, _) = dr
            .sample(base.scene(), base.env().episode.imu, seed)
            .unwrap();
        let sample = CompiledScene::new(sample, base.env().clone()).unwrap();
        let fresh = Compiled::new(compiled.engine().clone(), &sample).unwrap();
        let recompiled = compiled.randomized(&sample).unwrap();
        assert_eq!(trot_frames(&recompiled), trot_frames(&fresh), "seed {seed}");
    }
}
