//! Divergences and bad input are typed errors, never panics.

use rat_core::backend::PhysicsBackend;
use rat_core::env::{Env, Termination};
use rat_core::error::SpecError;
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_rapier::RapierBackend;

fn backend(scene: &Scene) -> (RapierBackend, rat_core::backend::InitialState) {
    let scene = CompiledScene::new(scene.clone(), EnvSpec::shipped()).unwrap();
    let env = Env::new(RapierBackend::new(&scene).unwrap(), &scene);
    let init = env.initial_state(0);
    (env.into_backend(), init)
}

/// The stiffest servos a robot spec accepts (kp 1e5 N m/rad, 1e3 N m), without armature or
/// damping: unstable at 2 ms (the spec's bounds keep values below what overflows an engine, not
/// below what is unstable).
fn stiff_servos(scene: &mut Scene) {
    scene.robot.legs.front.kp_nm_per_rad = 1e5;
    scene.robot.legs.hind.kp_nm_per_rad = 1e5;
    scene.robot.servo.torque_limit_nm = 1e3;
    scene.robot.servo.armature_kgm2 = 0.0;
    scene.robot.servo.kd_nms_per_rad = 0.0;
    scene.robot.servo.joint_damping_nms_per_rad = 0.0;
}

fn out_of_bounds(e: &BackendError) -> Option<(&str, f64, f64)> {
    match e {
        BackendError::Diverged {
            reason:
                DivergenceReason::OutOfBounds {
                    quantity,
                    value,
                    limit,
                },
            ..
        } => Some((quantity, *value, *limit)),
        _ => None,
    }
}

#[test]
fn a_robot_buried_in_the_ground_is_a_penetration_blow_up() {
    let scene = Scene::shipped("flat").unwrap();
    let (mut b, mut init) = backend(&scene);
    init.body_position_m.z = -0.02;
    b.reset(&init).unwrap();
    b.set_joint_targets(&init.joint_targets);
    let e = b.step().unwrap_err();
    let (quantity, value, limit) = out_of_bounds(&e).unwrap_or_else(|| panic!("{e}"));
    assert!(quantity.contains("penetration"), "{e}");
    assert!(value > limit && limit == 0.01, "{e}");
    // The world stays diverged until reset.
    assert_eq!(b.step().unwrap_err(), e);
    let (_, good) = backend(&scene);
    b.reset(&good).unwrap();
    b.step().unwrap();
}

#[test]
fn absurd_speeds_and_non_finite_states_are_divergences() {
    let mut scene = Scene::shipped("flat").unwrap();
    stiff_servos(&mut scene);
    let (mut b, init) = backend(&scene);
    b.reset(&init).unwrap();
    // Every servo commanded 2.5 rad away: the trunk is flung off at hundreds of m/s.
    b.set_joint_targets(&init.joint_targets.map(|t| t + 2.5));
    let e = b.step().unwrap_err();
    let (quantity, value, _) = out_of_bounds(&e).unwrap_or_else(|| panic!("{e}"));
    assert!(quantity.contains("trunk speed") && value > 25.0, "{e}");
    match e {
        BackendError::Diverged { sim_time_s, .. } => assert!((sim_time_s - 0.002).abs() < 1e-12),
        e => panic!("{e}"),
    }

    // Values that would overflow Rapier's own state (where it quarantines the bodies) no longer
    // reach it: the robot spec's bounds reject them, naming the field.
    let mut scene = Scene::shipped("flat").unwrap();
    scene.robot.simulation.gravity_mps2 = 1e200;
    match CompiledScene::new(scene, EnvSpec::shipped()).unwrap_err() {
        SpecError::Invalid { field, .. } => assert_eq!(field, "simulation.gravity_mps2"),
        e => panic!("{e}"),
    }
}

#[test]
fn the_env_ends_a_diverging_episode() {
    let mut scene = Scene::shipped("flat").unwrap();
    stiff_servos(&mut scene);
    let mut spec = EnvSpec::shipped();
    spec.episode.settle_steps = 0;
    let scene = CompiledScene::new(scene, spec.clone()).unwrap();
    let mut env = Env::new(RapierBackend::new(&scene).unwrap(), &scene);
    env.reset(0).unwrap();
    let out = env.step(&[1.0; 4]).unwrap();
    assert!(out.terminated);
    assert!(
        matches!(out.info.termination, Some(Termination::Diverged { .. })),
        "{:?}",
        out.info.termination
    );
    assert_eq!(
        out.reward,
        spec.episode.divergence_penalty + out.info.reward_terms.forward_velocity
    );
}

#[test]
fn bad_input_is_a_typed_error() {
    let scene = Scene::shipped("flat").unwrap();
    let (mut b, init) = backend(&scene);
    b.reset(&init).unwrap();
    let mut t = init.joint_targets;
    t[3] = f64::NAN;
    b.set_joint_targets(&t);
    let e = b.step().unwrap_err();
    assert!(
        matches!(e, BackendError::Engine { .. }) && e.to_string().contains("RF_knee"),
        "{e}"
    );
    // Finite targets again: stepping resumes.
    b.set_joint_targets(&init.joint_targets);
    b.step().unwrap();

    let mut bad = init;
    bad.body_position_m.x = f64::INFINITY;
    assert!(matches!(b.reset(&bad), Err(BackendError::Engine { .. })));
    let mut bad = init;
    bad.joint_angles[1] = 3.0;
    let e = b.reset(&bad).unwrap_err();
    assert!(
        e.to_string().contains("LF_knee") && e.to_string().contains("outside"),
        "{e}"
    );

    // An invalid spec is rejected when the scene is compiled; an invalid setting is named.
    let mut s = scene.clone();
    s.terrain.friction.sliding = -1.0;
    assert!(matches!(
        CompiledScene::new(s, EnvSpec::shipped()),
        Err(SpecError::Invalid { .. })
    ));
    let mut s = scene.clone();
    s.robot.servo.torque_limit_nm = f64::NAN;
    assert!(matches!(
        CompiledScene::new(s, EnvSpec::shipped()),
        Err(SpecError::Invalid { .. })
    ));
    let settings = rat_rapier::RapierSettings {
        substeps: 0,
        ..Default::default()
    };
    let scene = CompiledScene::new(scene, EnvSpec::shipped()).unwrap();
    assert!(matches!(
        RapierBackend::with_settings(&scene, settings),
        Err(BackendError::Invalid { field, value, .. }) if field == "substeps" && value == "0"
    ));
}

#[test]
fn targets_are_clamped_into_the_joint_ranges() {
    let scene = Scene::shipped("flat").unwrap();
    let (mut b, init) = backend(&scene);
    b.reset(&init).unwrap();
    b.set_joint_targets(&[10.0; 8]);
    let model = rat_core::model::RobotModel::compile(&scene.robot).unwrap();
    for (j, t) in b.joint_targets().iter().enumerate() {
        assert_eq!(*t, model.joints[j].range_rad.1);
    }
}
