//! Bit-identical rollouts: the same seed twice, and two simulations of one shared model on two
//! threads.
use rat_core::Env;
use rat_core::backend::{PhysicsBackend, SensorFrame};
use rat_core::engine::{Compiled, Engine};
use rat_core::randomization::{DomainRandomization, Range};
use rat_core::rollout::{RolloutSummary, rollout};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_mujoco::{MujocoBackend, MujocoModel};
use rat_policies::OpenLoopTrot;
use std::sync::Arc;

/// The shipped scene on `terrain` with some initial-state noise, so that the seed matters.
fn noisy(terrain: &str) -> CompiledScene {
    let mut spec = EnvSpec::shipped();
    spec.episode.init_noise.position_xy_m = 0.005;
    spec.episode.init_noise.joint_rad = 0.02;
    CompiledScene::new(Scene::shipped(terrain).unwrap(), spec).unwrap()
}

fn run(
    model: Arc<MujocoModel>,
    scene: &CompiledScene,
    seed: u64,
    rl_steps: u64,
) -> (RolloutSummary, Vec<rat_core::env::TraceSample>) {
    let mut env = Env::new(MujocoBackend::from_model(model).unwrap(), scene);
    env.set_tracing(true);
    let s = rollout(&mut env, &mut OpenLoopTrot::default(), seed, Some(rl_steps)).unwrap();
    (s, env.trace().unwrap().to_vec())
}

fn assert_identical(
    a: &(RolloutSummary, Vec<rat_core::env::TraceSample>),
    b: &(RolloutSummary, Vec<rat_core::env::TraceSample>),
) {
    // Every field of the summary, the trajectory included (`==` on f64 is bitwise here: no NaN).
    assert_eq!(a.0, b.0);
    assert_eq!(a.0.trajectory.len(), b.0.trajectory.len());
    for (x, y) in a.0.trajectory.iter().zip(&b.0.trajectory) {
        assert_eq!(x.map(f64::to_bits), y.map(f64::to_bits));
    }
    assert_eq!(a.1.len(), b.1.len());
    for (k, (x, y)) in a.1.iter().zip(&b.1).enumerate() {
        assert_eq!(format!("{x:?}"), format!("{y:?}"), "physics step {k}");
    }
}

#[test]
fn same_seed_twice_is_bit_identical() {
    let scene = noisy("planks");
    let a = run(Arc::new(MujocoModel::new(&scene).unwrap()), &scene, 11, 40);
    let b = run(Arc::new(MujocoModel::new(&scene).unwrap()), &scene, 11, 40);
    assert_identical(&a, &b);
    assert!(
        a.0.distance_m.abs() > 1e-3,
        "the robot moved: {}",
        a.0.distance_m
    );
    // A different seed gives a different start (the noise is on), so the comparison can fail.
    let c = run(Arc::new(MujocoModel::new(&scene).unwrap()), &scene, 12, 40);
    assert_ne!(a.0.trajectory, c.0.trajectory);
}

#[test]
fn two_threads_sharing_one_model_are_bit_identical() {
    let scene = noisy("logs");
    let model = Arc::new(MujocoModel::new(&scene).unwrap());
    let threads: Vec<_> = (0..2)
        .map(|_| {
            let (m, s) = (model.clone(), scene.clone());
            std::thread::spawn(move || run(m, &s, 3, 40))
        })
        .collect();
    let results: Vec<_> = threads.into_iter().map(|t| t.join().unwrap()).collect();
    assert_identical(&results[0], &results[1]);
    // And equal to a run on this thread.
    assert_identical(&results[0], &run(model, &scene, 3, 40));
}

#[test]
fn the_backend_is_send() {
    fn send<T: Send>() {}
    send::<MujocoBackend>();
    fn sync<T: Send + Sync>() {}
    sync::<MujocoModel>();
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
    let compiled = Compiled::new(Arc::new(rat_mujoco::MujocoEngine), &base).unwrap();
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
