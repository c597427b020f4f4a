//! The library from outside: a downstream engine passes the conformance kit, a function generic
//! over the backend trait is unit-tested with the public mock, and `rat_eval::evaluate` runs a
//! shipped policy on the registered engine exactly as on the built-in Rapier it wraps.

use rat_downstream_example::{COUNTING, CountingEngine, registry_with_counting, settle};
use rat_locomotion::core::backend::{MockBackend, SensorFrame};
use rat_locomotion::core::engine::EngineId;
use rat_locomotion::core::error::{BackendError, DivergenceReason};
use rat_locomotion::core::leg::NUM_JOINTS;
use rat_locomotion::core::spec::{EnvSpec, Scene};
use rat_locomotion::eval::evaluate::{EvalConfig, evaluate};
use rat_locomotion::eval::policy::PolicySource;
use std::path::Path;

// Every check of the kit, each its own #[test], on the downstream engine.
rat_locomotion::core::conformance_tests!(CountingEngine::default());

#[test]
fn settle_steps_the_mock_and_reads_the_imu_once() {
    let mut mock = MockBackend::new();
    let targets = [0.1; NUM_JOINTS];
    mock.expect_set_joint_targets()
        .withf(move |t| *t == targets)
        .times(1)
        .return_const(());
    mock.expect_step().times(5).returning(|| Ok(()));
    mock.expect_sensors().times(1).returning(|| {
        let mut frame = SensorFrame::default();
        frame.imu_position_world.z = 0.064;
        Ok(frame)
    });
    assert_eq!(settle(&mut mock, &targets, 5).unwrap(), 0.064);
}

#[test]
fn settle_stops_at_the_first_failing_step() {
    let mut mock = MockBackend::new();
    mock.expect_set_joint_targets().return_const(());
    let mut n = 0;
    mock.expect_step().times(3).returning(move || {
        n += 1;
        if n == 3 {
            Err(BackendError::Diverged {
                backend: "mock".into(),
                sim_time_s: 0.006,
                reason: DivergenceReason::NonFinite {
                    quantity: "imu_position_world".into(),
                },
            })
        } else {
            Ok(())
        }
    });
    mock.expect_sensors().never();
    assert!(matches!(
        settle(&mut mock, &[0.0; NUM_JOINTS], 10),
        Err(BackendError::Diverged { .. })
    ));
}

#[test]
fn evaluate_runs_a_shipped_policy_on_the_registered_engine() {
    let engine = CountingEngine::default();
    let registry = registry_with_counting(engine.clone()).unwrap();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/policies/flat/policy.json");
    let policy = PolicySource::load(&file).unwrap();
    let run = |id: EngineId| {
        let cfg = EvalConfig {
            engine: id,
            scene: Scene::shipped("flat").unwrap(),
            env: EnvSpec::shipped(),
            episodes: 2,
            first_seed: 0,
            rl_steps: Some(40),
            threads: 2,
        };
        evaluate(&registry, std::slice::from_ref(&policy), &cfg)
            .unwrap()
            .remove(0)
    };
    let counted = run(COUNTING);
    assert_eq!(counted.backend, COUNTING);
    assert_eq!(counted.per_episode.len(), 2);
    // 40 time clusters (3.76 s) of the trained flat gait: it walks, and stays up.
    assert!(
        counted.mean_distance_m > 0.1,
        "{} m",
        counted.mean_distance_m
    );
    assert_eq!(counted.fall_rate, 0.0);
    // Per episode: 500 settling steps after the reset and 40 clusters of 47 steps.
    assert_eq!(engine.physics_steps(), 2 * (500 + 40 * 47));
    // The engine only counts: its episodes are Rapier's, bit for bit.
    let rapier = run(EngineId::Rapier);
    assert_eq!(counted.mean_distance_m, rapier.mean_distance_m);
    assert_eq!(counted.mean_return, rapier.mean_return);
    assert_eq!(counted.per_episode.len(), rapier.per_episode.len());
}
