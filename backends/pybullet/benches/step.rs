//! Criterion benches: one physics step of the backend per terrain (servo command, `stepSimulation`,
//! joint/base/contact read-back), the bare `stepSimulation` through pyo3, and the same work as
//! pure Python loops in the same interpreter, which is what the Rust-to-Python layer is measured
//! against.
//!
//! ```sh
//! cargo bench -p rat-pybullet --bench step
//! ```
use criterion::{criterion_group, criterion_main, Criterion};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::spec::{EnvSpec, Scene, TerrainSpec};
use rat_pybullet::PyBulletBackend;
use std::ffi::CString;
use std::time::Duration;

/// A standing robot on `terrain`, after settling.
fn standing(terrain: &str) -> Env<PyBulletBackend> {
    let scene = Scene::shipped(terrain).unwrap();
    let mut env = Env::new(PyBulletBackend::new(&scene).unwrap(), &scene, &EnvSpec::shipped()).unwrap();
    env.reset(0).unwrap();
    env
}

/// Python that times `n` iterations of the backend's per-step pybullet calls (or of the bare
/// `stepSimulation` with `full = False`), with cached functions and positional arguments: the
/// `ImplicitPd` servo command, the step, joint states, base pose and velocity, contacts.
const PY_LOOP: &str = r#"
import time
def pure_python_loop(p, robot, joints, cid, n, full, targets, pg, vg):
    step = p.stepSimulation
    js = p.getJointStates
    smc = p.setJointMotorControlArray
    pose = p.getBasePositionAndOrientation
    vel = p.getBaseVelocity
    contacts = p.getContactPoints
    mode = p.POSITION_CONTROL
    forces = (0.4,) * 8
    zeros = (0.0,) * 8
    t = time.perf_counter()
    if full:
        for _ in range(n):
            smc(robot, joints, mode, targets, zeros, forces, pg, vg, cid)
            step(cid)
            js(robot, joints, cid)
            pose(robot, cid)
            vel(robot, cid)
            contacts(robot, -1, -2, -2, cid)
    else:
        for _ in range(n):
            step(cid)
    return time.perf_counter() - t
"#;

fn python_loop(env: &Env<PyBulletBackend>, n: u64, full: bool) -> Duration {
    let b = env.backend();
    let robot = b.robot_body();
    b.with_pybullet(|py, p, cid| {
        let g = PyDict::new(py);
        py.run(&CString::new(PY_LOOP).unwrap(), Some(&g), None).unwrap();
        let f = g.get_item("pure_python_loop").unwrap().unwrap();
        let joints = b.joint_indices().to_vec();
        let dt = b.timestep();
        let (pg, vg): (Vec<f64>, Vec<f64>) = b.servos().iter().map(|s| s.implicit_gains(dt)).unzip();
        let targets = env.initial_state(0).joint_targets.to_vec();
        let secs: f64 = f.call1((p, robot, joints, cid, n, full, targets, pg, vg)).unwrap().extract().unwrap();
        Duration::from_secs_f64(secs)
    })
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("physics_step");
    g.sample_size(20).measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_secs(1));
    for name in TerrainSpec::NAMES {
        let mut env = standing(name);
        let targets = env.initial_state(0).joint_targets;
        g.bench_function(format!("backend_step/{name}"), |b| {
            b.iter(|| {
                let be = env.backend_mut();
                be.set_joint_targets(&targets);
                be.step().unwrap();
            })
        });
    }
    let mut env = standing("flat");
    g.bench_function("raw_step_rust/flat", |b| b.iter(|| env.backend_mut().raw_step().unwrap()));
    let env = standing("flat");
    // The pure-Python full loop sends the ImplicitPd command; compare it with this one.
    let mut implicit = {
        let scene = Scene::shipped("flat").unwrap();
        let options = rat_pybullet::PyBulletOptions { servo: rat_pybullet::ServoMode::ImplicitPd, ..Default::default() };
        let mut e = Env::new(PyBulletBackend::with_options(&scene, options).unwrap(), &scene, &EnvSpec::shipped()).unwrap();
        e.reset(0).unwrap();
        e
    };
    let targets = implicit.initial_state(0).joint_targets;
    g.bench_function("backend_step_implicit_pd/flat", |b| {
        b.iter(|| {
            let be = implicit.backend_mut();
            be.set_joint_targets(&targets);
            be.step().unwrap();
        })
    });
    g.bench_function("raw_step_pure_python/flat", |b| b.iter_custom(|n| python_loop(&env, n, false)));
    g.bench_function("full_step_pure_python/flat", |b| b.iter_custom(|n| python_loop(&env, n, true)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
