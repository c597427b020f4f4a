//! Real divergences end in typed errors; the process survives and the backend is usable again.
use rat_core::env::Termination;
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_core::{Env, PhysicsBackend};
use rat_mujoco::MujocoBackend;

fn standing(scene: &CompiledScene) -> Env<MujocoBackend> {
    let mut env = Env::new(MujocoBackend::new(scene).unwrap(), scene);
    let init = env.initial_state(0);
    env.backend_mut().reset(&init).unwrap();
    env.backend_mut().set_joint_targets(&init.joint_targets);
    env
}

#[test]
fn nan_in_qvel_is_a_divergence_then_the_backend_recovers() {
    let scene = CompiledScene::shipped("flat").unwrap();
    let mut env = standing(&scene);
    let b = env.backend_mut();
    for _ in 0..50 {
        b.step().unwrap();
    }
    b.data_mut().qvel_mut()[7] = f64::NAN;
    match b.step().unwrap_err() {
        BackendError::Diverged {
            backend,
            reason: DivergenceReason::EngineWarning { message },
            ..
        } => {
            assert_eq!(backend, "mujoco");
            assert!(message.contains("qvel"), "{message}");
        }
        e => panic!("expected a divergence, got {e}"),
    }
    // A second injected fault is reported too (the warning counter was cleared).
    b.data_mut().qpos_mut()[2] = f64::INFINITY;
    assert!(matches!(b.step(), Err(BackendError::Diverged { .. })));
    // Reset makes it usable again.
    let init = env.initial_state(0);
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    for _ in 0..100 {
        b.step().unwrap();
    }
    assert!(b.sensors().unwrap().non_finite().is_none());
}

/// The stiffest servos a robot spec accepts (kp 1e5 N m/rad, 1e3 N m), without armature or
/// damping: the explicit position gain is far past the stability limit at 2 ms and the simulation
/// blows up (the spec's bounds keep the gains below what overflows, not below what is unstable).
#[test]
fn absurd_gains_diverge_with_a_reason_and_end_the_episode() {
    let mut scene = Scene::shipped("flat").unwrap();
    scene.robot.legs.front.kp_nm_per_rad = 1e5;
    scene.robot.legs.hind.kp_nm_per_rad = 1e5;
    scene.robot.servo.torque_limit_nm = 1e3;
    scene.robot.servo.armature_kgm2 = 0.0;
    scene.robot.servo.kd_nms_per_rad = 0.0;
    scene.robot.servo.joint_damping_nms_per_rad = 0.0;
    let scene = CompiledScene::new(scene, EnvSpec::shipped()).unwrap();
    let mut env = Env::new(MujocoBackend::new(&scene).unwrap(), &scene);
    // The settling phase already diverges: reset reports it as a backend error.
    match env.reset(0).unwrap_err() {
        rat_core::EnvError::Backend(BackendError::Diverged {
            reason, sim_time_s, ..
        }) => {
            assert!(sim_time_s > 0.0);
            let text = reason.to_string();
            assert!(
                text.contains("qacc")
                    || text.contains("qvel")
                    || text.contains("qpos")
                    || text.contains("non-finite"),
                "{text}"
            );
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
    // Driven step by step through the env, a divergence ends the episode with its reason.
    let mut spec = EnvSpec::shipped();
    spec.episode.settle_steps = 0;
    let scene = scene.with_env(spec).unwrap();
    let mut env = Env::new(MujocoBackend::new(&scene).unwrap(), &scene);
    env.reset(0).unwrap();
    let mut ended = None;
    for _ in 0..20 {
        let out = env.step(&[1.0; 4]).unwrap();
        if out.terminated {
            ended = out.info.termination;
            break;
        }
    }
    assert!(
        matches!(ended, Some(Termination::Diverged { .. })),
        "{ended:?}"
    );
}

#[test]
fn snapshots_do_not_cross_models() {
    let mut a = MujocoBackend::new(&CompiledScene::shipped("flat").unwrap()).unwrap();
    let mut b = MujocoBackend::new(&CompiledScene::shipped("planks").unwrap()).unwrap();
    let s = a.snapshot().unwrap();
    assert!(matches!(b.restore(&s), Err(BackendError::Snapshot { .. })));
    a.restore(&s).unwrap();
}
