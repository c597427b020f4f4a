//! Bit-identical rollouts: the same seed twice, in fresh backends and in one backend reset twice.
use rat_core::env::Env;
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_policies::OpenLoopTrot;
use rat_pybullet::PyBulletBackend;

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
