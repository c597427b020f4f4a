//! The process-based backend: conformance, equality with the in-process backend, parallel workers,
//! errors across the pipe.
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::error::BackendError;
use rat_core::rollout::rollout;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Friction, Scene};
use rat_policies::OpenLoopTrot;
use rat_pybullet::{PyBulletBackend, PyBulletModel, PyBulletOptions, PyBulletWorker};
use std::path::Path;

rat_core::conformance_tests!(rat_pybullet::PyBulletEngine {
    placement: rat_pybullet::Placement::Worker,
    ..Default::default()
});

fn trajectory<B: PhysicsBackend>(backend: B, scene: &CompiledScene, rl_steps: u32) -> Vec<u64> {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = rl_steps;
    let scene = scene.with_env(spec).unwrap();
    let mut env = Env::new(backend, &scene);
    let s = rollout(&mut env, &mut OpenLoopTrot::default(), 0, None).unwrap();
    s.trajectory
        .iter()
        .flat_map(|p| p.iter().map(|v| v.to_bits()))
        .chain([s.episode_return.to_bits(), s.mechanical_energy_j.to_bits()])
        .collect()
}

#[test]
fn worker_and_in_process_give_the_same_trajectory() {
    let scene = CompiledScene::shipped("stairs").unwrap();
    let a = trajectory(PyBulletBackend::new(&scene).unwrap(), &scene, 25);
    let b = trajectory(PyBulletWorker::new(&scene).unwrap(), &scene, 25);
    assert_eq!(a, b);
}

#[test]
fn the_test_finds_the_crates_worker_binary() {
    let exe = rat_pybullet::worker::worker_executable().unwrap();
    assert_eq!(exe.file_name().unwrap(), rat_pybullet::worker::WORKER_BIN);
    assert!(Path::new(env!("CARGO_BIN_EXE_rat-pybullet-worker")).is_file());
}

#[test]
fn two_workers_are_two_processes_and_step_concurrently() {
    let scene = CompiledScene::shipped("flat").unwrap();
    let reference = trajectory(PyBulletWorker::new(&scene).unwrap(), &scene, 10);
    let (pids, results): (Vec<u32>, Vec<Vec<u64>>) = std::thread::scope(|s| {
        let handles: Vec<_> = (0..2)
            .map(|_| {
                s.spawn(|| {
                    let w = PyBulletWorker::new(&scene).unwrap();
                    let pid = w.pid();
                    (pid, trajectory(w, &scene, 10))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).unzip()
    });
    assert_ne!(pids[0], pids[1]);
    assert!(pids.iter().all(|p| *p != std::process::id()));
    assert_eq!(results[0], reference);
    assert_eq!(results[1], reference);
}

#[test]
fn worker_errors_come_back_typed() {
    let mut scene = Scene::shipped("planks").unwrap();
    // Obstacles slipperier and grippier than the feet: Bullet's product rule cannot give the max rule.
    scene.terrain.obstacles[0].friction = Some(Friction::sliding(0.2));
    scene.terrain.obstacles[1].friction = Some(Friction::sliding(3.0));
    let scene = CompiledScene::new(scene, EnvSpec::shipped()).unwrap();
    let e = PyBulletWorker::new(&scene).unwrap_err();
    assert!(matches!(e, BackendError::Build { .. }), "{e}");
    let e = PyBulletBackend::new(&scene).unwrap_err();
    assert!(matches!(e, BackendError::Build { .. }), "{e}");
    let bad = PyBulletOptions {
        solver_iterations: 0,
        ..Default::default()
    };
    assert!(matches!(
        PyBulletWorker::with_options(&CompiledScene::shipped("flat").unwrap(), bad),
        Err(BackendError::Invalid { field, .. }) if field == "solver_iterations"
    ));
    // Compile errors arise in this process; what the worker's pybullet rejects comes back typed.
    let mut model =
        PyBulletModel::compile(&CompiledScene::shipped("flat").unwrap(), Default::default())
            .unwrap();
    model.joint_names[3] = "no_such_joint".into();
    match PyBulletWorker::from_model(&model).unwrap_err() {
        BackendError::Build { message, .. } => {
            assert!(message.contains("no_such_joint"), "{message}")
        }
        e => panic!("{e}"),
    }
}

#[test]
fn a_missing_worker_executable_is_a_typed_error() {
    let e = PyBulletWorker::spawn(
        Path::new("/nonexistent/rat-pybullet-worker"),
        &CompiledScene::shipped("flat").unwrap(),
        PyBulletOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, BackendError::Engine { .. }), "{e}");
}

#[test]
fn snapshots_of_another_backend_are_rejected() {
    let scene = CompiledScene::shipped("flat").unwrap();
    let mut a = PyBulletWorker::new(&scene).unwrap();
    let mut b = PyBulletWorker::new(&scene).unwrap();
    let s = a.snapshot().unwrap();
    assert!(matches!(b.restore(&s), Err(BackendError::Snapshot { .. })));
    a.restore(&s).unwrap();
    let mut c = PyBulletBackend::new(&scene).unwrap();
    let mut d = PyBulletBackend::new(&scene).unwrap();
    let s = c.snapshot().unwrap();
    assert!(matches!(d.restore(&s), Err(BackendError::Snapshot { .. })));
    // Non-finite targets are an error, not NaN physics.
    c.set_joint_targets(&[f64::NAN; 8]);
    assert!(matches!(c.step(), Err(BackendError::Engine { .. })));
}
