//! Domain randomisation in PPO training on real physics (Rapier): every episode samples its own
//! robot and IMU, the samples stay inside the configured ranges, and randomised training is as
//! reproducible and resumable as plain training.
#![cfg(feature = "rapier")]

use rat_locomotion::core::engine::{EngineId, FromFn};
use rat_locomotion::core::randomization::{DomainRandomization, Range};
use rat_locomotion::core::scene::CompiledScene;
use rat_locomotion::core::spec::{EnvSpec, Scene};
use rat_locomotion::rapier::RapierBackend;
use rat_policies::checkpoint::Checkpoint;
use rat_policies::{PpoConfig, TrainSetup, Trainer};
use std::sync::{Arc, Mutex};

/// Mass factor range used below.
const MASS: (f64, f64) = (0.8, 1.2);
/// Servo gain factor range used below.
const KP: (f64, f64) = (0.7, 1.3);

fn setup(seed: u64) -> TrainSetup {
    let mut config = PpoConfig::shipped();
    config.n_steps = 24;
    config.batch_size = 24;
    config.n_epochs = 2;
    config.randomization = DomainRandomization {
        mass_scale: Range::new(MASS.0, MASS.1),
        kp_scale: Range::new(KP.0, KP.1),
        friction_scale: Range::new(0.6, 1.3),
        imu_velocity_std_mps: Range::new(0.0, 0.05),
        imu_latency_steps: Range::new(0.0, 4.0),
        ..DomainRandomization::default()
    };
    let mut env_spec = EnvSpec::shipped();
    env_spec.episode.max_rl_steps = 6;
    env_spec.episode.settle_steps = 20;
    TrainSetup {
        scene: Scene::shipped("flat").unwrap(),
        env_spec,
        config,
        seed,
        num_envs: 2,
    }
}

/// Total robot mass (kg) and LF hip gain (N m/rad) of every scene the factory was asked to build.
type Built = Arc<Mutex<Vec<(f64, f64)>>>;

fn factory(
    built: Built,
) -> Arc<
    FromFn<
        impl Fn(&CompiledScene) -> Result<RapierBackend, rat_locomotion::core::error::BackendError>
        + Send
        + Sync
        + 'static,
    >,
> {
    Arc::new(FromFn::new(
        EngineId::Rapier,
        move |scene: &CompiledScene| {
            built.lock().unwrap().push((
                scene.robot().total_mass_kg(),
                scene.robot().legs.front.kp_nm_per_rad,
            ));
            RapierBackend::new(scene)
        },
    ))
}

fn timeless(c: Checkpoint) -> Checkpoint {
    c.without_wall_clock()
}

fn run(seed: u64, updates: usize) -> (Checkpoint, Vec<(f64, f64)>) {
    let built = Built::default();
    let mut t = Trainer::new(setup(seed), factory(built.clone())).unwrap();
    for _ in 0..updates {
        t.iterate().unwrap();
    }
    let c = timeless(t.checkpoint());
    drop(t);
    let b = built.lock().unwrap().clone();
    (c, b)
}

#[test]
fn every_episode_trains_on_its_own_sampled_robot_inside_the_ranges() {
    let base = Scene::shipped("flat").unwrap();
    let (m0, kp0) = (
        base.robot.total_mass_kg(),
        base.robot.legs.front.kp_nm_per_rad,
    );
    let (ck, built) = run(3, 2);
    // 2 updates x 2 envs x 24 RL steps over 6-step episodes: at least 8 episodes, each rebuilt
    // (plus the worker's first build on the base scene).
    let episodes: u64 = ck.counters.episodes;
    assert!(episodes >= 8, "{episodes} episodes");
    assert!(
        built.len() as u64 >= episodes,
        "{} builds for {episodes} episodes",
        built.len()
    );
    let sampled = &built[2..];
    for &(m, kp) in sampled {
        let (rm, rk) = (m / m0, kp / kp0);
        assert!(
            (MASS.0 - 1e-12..=MASS.1 + 1e-12).contains(&rm),
            "mass factor {rm}"
        );
        assert!(
            (KP.0 - 1e-12..=KP.1 + 1e-12).contains(&rk),
            "kp factor {rk}"
        );
    }
    let spread = |f: fn(&(f64, f64)) -> f64| {
        let v: Vec<f64> = sampled.iter().map(f).collect();
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    };
    // Uniform samples over a 0.4-wide range: 8 or more of them span well over 0.1 of it.
    assert!(
        spread(|x| x.0) / m0 > 0.1,
        "masses barely vary: {sampled:?}"
    );
    assert!(
        spread(|x| x.1) / kp0 > 0.1,
        "gains barely vary: {sampled:?}"
    );
}

#[test]
fn randomised_training_is_bit_identical_and_resumable() {
    let (a, built_a) = run(5, 2);
    let (b, built_b) = run(5, 2);
    assert_eq!(a, b);
    // The same scenes were built (the two worker threads interleave their builds freely).
    let sorted = |mut v: Vec<(f64, f64)>| {
        v.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
        v
    };
    assert_eq!(sorted(built_a), sorted(built_b));
    let (other, _) = run(6, 2);
    assert_ne!(a.policy, other.policy);

    // Kill after one update, resume from the checkpoint: the same run.
    let (one, _) = run(5, 1);
    let mut t = Trainer::resume(one, setup(5), factory(Built::default())).unwrap();
    t.iterate().unwrap();
    assert_eq!(timeless(t.checkpoint()), a);
}

#[test]
fn invalid_ranges_are_typed_errors() {
    let mut s = setup(0);
    s.config.randomization.mass_scale = Range::new(1.2, 0.8);
    let err = Trainer::new(s, factory(Built::default())).unwrap_err();
    assert!(err.to_string().contains("mass_scale"), "{err}");
}
