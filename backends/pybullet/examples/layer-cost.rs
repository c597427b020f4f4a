//! The cost of the Rust-to-Python layer, measured in one run: the same pybullet work driven from
//! Rust (this crate) and from a pure Python loop in the same interpreter, interleaved in rounds so
//! that both see the same machine load, on a standing robot (flat terrain).
//!
//! ```sh
//! cargo run --release -p rat-pybullet --example layer-cost -- [steps per round] [rounds] [iterations] [floating]
//! ```
//!
//! - `bare`: `stepSimulation` only (Rust `raw_step` against `for _ in range(n): step(cid)`);
//! - `full`: the backend's step in [`ServoMode::ImplicitPd`](rat_pybullet::ServoMode) (servo
//!   command, step, joint states, base pose, base velocity, contacts, the sensor frame computed)
//!   against the same five pybullet calls from Python with cached functions and positional
//!   arguments, on the same physics.
//!
//! Times are the thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`, Python's `time.thread_time`), so
//! other processes on a loaded machine do not enter. Prints each round, the best and the median
//! round of each (µs per step) and the layer's share `rust / python - 1`. The optional third
//! argument sets Bullet's solver iterations (default 200); a fourth, `floating`, switches gravity
//! off with the trunk 1 m up (no contacts): the physics is then nearly free and the layer's share
//! as large as it can get.
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::scene::CompiledScene;
use rat_pybullet::PyBulletBackend;
use std::ffi::CString;
use std::time::Duration;

fn thread_cpu() -> Duration {
    Duration::from_secs_f64(
        rat_core::timing::thread_cpu_seconds().expect("the thread CPU clock is available"),
    )
}

fn standing(terrain: &str, iterations: u32) -> Env<PyBulletBackend> {
    let scene = CompiledScene::shipped(terrain).unwrap();
    // ImplicitPd: Rust sends exactly the call the Python loop sends (Emulated adds ~0.1 µs of
    // arithmetic and two 8-tuples per step).
    let options = rat_pybullet::PyBulletOptions {
        solver_iterations: iterations,
        servo: rat_pybullet::ServoMode::ImplicitPd,
        ..Default::default()
    };
    let mut env = Env::new(
        PyBulletBackend::with_options(&scene, options).unwrap(),
        &scene,
    );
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

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000);
    let rounds: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let iterations: u32 = std::env::args()
        .nth(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let floating = std::env::args().nth(4).is_some_and(|a| a == "floating");
    let mut env = standing("flat", iterations);
    if floating {
        // No gravity, trunk 1 m up: no contacts, so the step is nearly free and the layer's share
        // is as large as it can get.
        let mut init = env.initial_state(0);
        init.body_position_m.z = 1.0;
        env.backend_mut().reset(&init).unwrap();
        env.backend()
            .with_pybullet(|_py, p, cid| {
                p.call_method1("setGravity", (0.0, 0.0, 0.0, cid))
                    .map(|_| ())
            })
            .unwrap()
            .unwrap();
    }
    let init = env.initial_state(0);
    let snap = env.backend_mut().snapshot().unwrap();
    let mut all: Vec<[f64; 4]> = vec![];
    for _ in 0..rounds {
        let mut times = [0.0; 4];
        for (k, t) in times.iter_mut().enumerate() {
            env.backend_mut().restore(&snap).unwrap();
            env.backend_mut().set_joint_targets(&init.joint_targets);
            let d = match k {
                0 => {
                    let t0 = thread_cpu();
                    for _ in 0..n {
                        env.backend_mut().raw_step().unwrap();
                    }
                    thread_cpu() - t0
                }
                1 => python_loop(&env, n, false),
                2 => {
                    let t0 = thread_cpu();
                    for _ in 0..n {
                        let b = env.backend_mut();
                        b.set_joint_targets(&init.joint_targets);
                        b.step().unwrap();
                    }
                    thread_cpu() - t0
                }
                _ => python_loop(&env, n, true),
            };
            *t = d.as_secs_f64() * 1e6 / n as f64;
        }
        println!(
            "round: bare rust {:.1} µs, bare python {:.1} µs, full rust {:.1} µs, full python {:.1} µs",
            times[0], times[1], times[2], times[3]
        );
        all.push(times);
    }
    let stat = |k: usize, median: bool| {
        let mut v: Vec<f64> = all.iter().map(|t| t[k]).collect();
        v.sort_by(f64::total_cmp);
        if median { v[v.len() / 2] } else { v[0] }
    };
    let best: [f64; 4] = std::array::from_fn(|k| stat(k, false));
    let med: [f64; 4] = std::array::from_fn(|k| stat(k, true));
    println!(
        "{}median of {rounds} x {n} steps ({iterations} solver iterations): bare {:.2} µs (Rust) vs {:.2} µs (Python): layer {:+.2} %; full step {:.2} µs (Rust) vs {:.2} µs (Python): layer {:+.2} %",
        if floating { "floating robot, " } else { "" },
        med[0],
        med[1],
        (med[0] / med[1] - 1.0) * 100.0,
        med[2],
        med[3],
        (med[2] / med[3] - 1.0) * 100.0
    );
    println!(
        "best of {rounds} x {n} steps ({iterations} solver iterations): bare {:.1} µs (Rust) vs {:.1} µs (Python): layer {:+.2} %; full step {:.1} µs (Rust) vs {:.1} µs (Python): layer {:+.2} %",
        best[0],
        best[1],
        (best[0] / best[1] - 1.0) * 100.0,
        best[2],
        best[3],
        (best[2] / best[3] - 1.0) * 100.0
    );
}
