//! Criterion benches: one physics step of the backend per terrain (servo command, `stepSimulation`,
//! joint/base/contact read-back), the bare `stepSimulation` through pyo3, and the same work as
//! pure Python loops in the same interpreter, which is what the Rust-to-Python layer is measured
//! against; compiling a scene (URDF text, terrain primitives, friction values: Rust only) against
//! instantiating a simulation of it (a pybullet client built from the model, in this process).
//!
//! Every batch starts from the same settled standing state (a snapshot), and times are the
//! thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`, Python's `time.thread_time`): on a shared machine
//! other processes' load does not enter.
//!
//! ```sh
//! cargo bench -p rat-pybullet --bench step
//! ```
use criterion::{Criterion, criterion_group, criterion_main};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::scene::CompiledScene;
use rat_core::spec::TerrainSpec;
use rat_pybullet::{PyBulletBackend, PyBulletOptions, PyBulletSnapshot, ServoMode};
use std::ffi::CString;
use std::time::Duration;

fn thread_cpu() -> Duration {
    Duration::from_secs_f64(
        rat_core::timing::thread_cpu_seconds().expect("the thread CPU clock is available"),
    )
}

/// A settled standing robot on `terrain` and a snapshot of that state.
fn standing(terrain: &str, servo: ServoMode) -> (Env<PyBulletBackend>, PyBulletSnapshot) {
    let scene = CompiledScene::shipped(terrain).unwrap();
    let options = PyBulletOptions {
        servo,
        ..Default::default()
    };
    let mut env = Env::new(
        PyBulletBackend::with_options(&scene, options).unwrap(),
        &scene,
    );
    env.reset(0).unwrap();
    let snap = env.backend_mut().snapshot().unwrap();
    (env, snap)
}

/// Python that times `n` iterations of the backend's per-step pybullet calls in `ImplicitPd` mode
/// (servo command, step, joint states, base pose and velocity, contacts), or of the bare
/// `stepSimulation` with `full = False`, with cached functions and positional arguments.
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
    t = time.thread_time()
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
    return time.thread_time() - t
"#;

fn python_loop(env: &Env<PyBulletBackend>, n: u64, full: bool) -> Duration {
    let b = env.backend();
    let robot = b.robot_body();
    b.with_pybullet(|py, p, cid| {
        let g = PyDict::new(py);
        py.run(&CString::new(PY_LOOP).unwrap(), Some(&g), None)
            .unwrap();
        let f = g.get_item("pure_python_loop").unwrap().unwrap();
        let joints = b.joint_indices().to_vec();
        let dt = b.model().timestep_s;
        let (pg, vg): (Vec<f64>, Vec<f64>) =
            b.servos().iter().map(|s| s.implicit_gains(dt)).unzip();
        let targets = env.initial_state(0).joint_targets.to_vec();
        let secs: f64 = f
            .call1((p, robot, joints, cid, n, full, targets, pg, vg))
            .unwrap()
            .extract()
            .unwrap();
        Duration::from_secs_f64(secs)
    })
    .unwrap()
}

/// Times `n` calls of `f` on the backend restored to `snap`, in thread CPU time.
fn timed(
    env: &mut Env<PyBulletBackend>,
    snap: &PyBulletSnapshot,
    n: u64,
    mut f: impl FnMut(&mut PyBulletBackend),
) -> Duration {
    let targets = env.initial_state(0).joint_targets;
    let b = env.backend_mut();
    b.restore(snap).unwrap();
    b.set_joint_targets(&targets);
    let t0 = thread_cpu();
    for _ in 0..n {
        f(b);
    }
    thread_cpu() - t0
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("physics_step");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    for name in TerrainSpec::NAMES {
        let (mut env, snap) = standing(name, ServoMode::Emulated);
        g.bench_function(format!("backend_step/{name}"), |b| {
            b.iter_custom(|n| timed(&mut env, &snap, n, |be| be.step().unwrap()))
        });
    }
    let (mut env, snap) = standing("flat", ServoMode::ImplicitPd);
    g.bench_function("backend_step_implicit_pd/flat", |b| {
        b.iter_custom(|n| timed(&mut env, &snap, n, |be| be.step().unwrap()))
    });
    g.bench_function("full_step_pure_python/flat", |b| {
        b.iter_custom(|n| {
            env.backend_mut().restore(&snap).unwrap();
            python_loop(&env, n, true)
        })
    });
    g.bench_function("raw_step_rust/flat", |b| {
        b.iter_custom(|n| timed(&mut env, &snap, n, |be| be.raw_step().unwrap()))
    });
    g.bench_function("raw_step_pure_python/flat", |b| {
        b.iter_custom(|n| {
            env.backend_mut().restore(&snap).unwrap();
            python_loop(&env, n, false)
        })
    });
    g.finish();
}

/// Compiling a scene into the engine's model against instantiating a simulation of it, and the
/// model of a domain-randomisation sample from the base model (`Engine::recompile`) against
/// compiling the sample.
fn engine(c: &mut Criterion) {
    use rat_core::engine::Engine;
    use rat_core::randomization::{DomainRandomization, Range};
    use std::hint::black_box;
    use std::sync::Arc;
    let engine = rat_pybullet::PyBulletEngine::default();
    let scene = CompiledScene::shipped("planks").expect("shipped terrain");
    let model = Arc::new(engine.compile(&scene).expect("compile"));
    let dr = DomainRandomization {
        mass_scale: Range::new(0.85, 1.15),
        friction_scale: Range::new(0.6, 1.3),
        kp_scale: Range::new(0.7, 1.3),
        torque_limit_scale: Range::new(0.8, 1.2),
        ..DomainRandomization::default()
    };
    let (sample, _) = dr
        .sample(scene.scene(), scene.env().episode.imu, 1)
        .expect("sample");
    let sample = CompiledScene::new(sample, scene.env().clone()).expect("sample scene");
    let mut group = c.benchmark_group("engine_planks");
    group.sample_size(20);
    group.bench_function("compile", |bench| {
        bench.iter(|| black_box(engine.compile(&scene).expect("compile")))
    });
    group.bench_function("instantiate", |bench| {
        bench.iter(|| black_box(engine.instantiate(&scene, &model).expect("instantiate")))
    });
    group.bench_function("recompile_sample", |bench| {
        bench.iter(|| black_box(engine.recompile(&model, &sample).expect("recompile")))
    });
    group.finish();
}

criterion_group!(benches, bench, engine);
criterion_main!(benches);
