//! Bit-identical rollouts for the same seed, and snapshots that carry between backends.

use rat_core::backend::{PhysicsBackend, SensorFrame};
use rat_core::engine::{Compiled, Engine};
use rat_core::env::Env;
use rat_core::error::BackendError;
use rat_core::randomization::{DomainRandomization, Range};
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_policies::OpenLoopTrot;
use rat_rapier::RapierBackend;
use std::sync::Arc;

fn env(terrain: &str, spec: &EnvSpec) -> Env<RapierBackend> {
    let scene = CompiledScene::new(Scene::shipped(terrain).unwrap(), spec.clone()).unwrap();
    Env::new(RapierBackend::new(&scene).unwrap(), &scene)
}

fn bits(s: &RolloutSummary) -> Vec<u64> {
    let mut v = vec![
        s.distance_m.to_bits(),
        s.episode_return.to_bits(),
        s.mechanical_energy_j.to_bits(),
        s.physics_steps,
    ];
    v.extend(
        s.trajectory
            .iter()
            .flat_map(|p| p.iter().map(|x| x.to_bits())),
    );
    v
}

#[test]
fn rollouts_with_the_same_seed_are_bit_identical() {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = 60;
    // Some initial-state noise, so that the seed matters.
    spec.episode.init_noise.position_xy_m = 0.002;
    spec.episode.init_noise.joint_rad = 0.01;
    for terrain in ["logs", "stairs"] {
        let a = rollout(
            &mut env(terrain, &spec),
            &mut OpenLoopTrot::default(),
            7,
            None,
        )
        .unwrap();
        let mut reused = env(terrain, &spec);
        let other = rollout(&mut reused, &mut OpenLoopTrot::default(), 8, None).unwrap();
        let b = rollout(&mut reused, &mut OpenLoopTrot::default(), 7, None).unwrap();
        assert_eq!(
            bits(&a),
            bits(&b),
            "{terrain}: a reused backend repeats a fresh one"
        );
        assert_eq!(a, b);
        assert_ne!(
            bits(&a),
            bits(&other),
            "{terrain}: another seed gives another rollout"
        );
    }
}

#[test]
fn a_snapshot_continues_identically_in_another_backend() {
    let spec = EnvSpec::shipped();
    let mut a = env("logs", &spec);
    a.reset(0).unwrap();
    for _ in 0..5 {
        a.step(&[1.0; 4]).unwrap();
    }
    let snap = a.backend_mut().snapshot().unwrap();
    let mut b = env("logs", &spec);
    b.backend_mut().restore(&snap).unwrap();
    for k in 0..300 {
        let m = a
            .mapper()
            .map(300 + k, [0.9, 1.0, 1.0, 0.8])
            .unwrap()
            .targets;
        for e in [&mut a, &mut b] {
            e.backend_mut().set_joint_targets(&m);
            e.backend_mut().step().unwrap();
        }
        let (fa, fb) = (
            a.backend_mut().sensors().unwrap(),
            b.backend_mut().sensors().unwrap(),
        );
        assert_eq!(format!("{fa:?}"), format!("{fb:?}"), "step {k}");
    }
    // A snapshot of another scene is refused.
    let mut c = env("flat", &spec);
    assert!(matches!(
        c.backend_mut().restore(&snap),
        Err(BackendError::Snapshot { .. })
    ));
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
    let compiled = Compiled::new(Arc::new(rat_rapier::RapierEngine::default()), &base).unwrap();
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
