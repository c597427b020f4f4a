//! Throughput of K worker processes stepped from K threads (one `PyBulletWorker` per thread, as
//! the PPO trainer runs its environments), against one in-process backend.
//!
//! ```sh
//! cargo run --release -p rat-pybullet --example parallel-workers -- [physics steps per env] [max K]
//! ```
//!
//! Each environment trots on flat ground from the settled standing state; the figure is total
//! physics steps per wall-clock second and per CPU core used.
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_pybullet::{PyBulletBackend, PyBulletWorker};
use std::time::Instant;

/// The shipped robot on flat ground with episodes that never truncate.
fn endless_flat() -> CompiledScene {
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = rat_core::limits::MAX_RL_STEPS;
    CompiledScene::new(Scene::shipped("flat").unwrap(), spec).unwrap()
}

fn trot<B: PhysicsBackend>(backend: B, scene: &CompiledScene, clusters: u64) -> u64 {
    let mut env = Env::new(backend, scene);
    env.reset(0).unwrap();
    let mut steps = 0;
    for _ in 0..clusters {
        let out = env.step(&[1.0; 4]).unwrap();
        steps += u64::from(env.physics_steps_per_step());
        if out.terminated || out.truncated {
            env.reset(0).unwrap();
        }
    }
    steps
}

fn main() {
    let steps: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(4700);
    let max_k: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let scene = endless_flat();
    let clusters = (steps / 47).max(1);
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    println!("{cores} cores; {clusters} clusters (x 47 physics steps) per environment");
    let t = Instant::now();
    let n = trot(PyBulletBackend::new(&scene).unwrap(), &scene, clusters);
    println!(
        "in-process, 1 env: {:.0} steps/s",
        n as f64 / t.elapsed().as_secs_f64()
    );
    for k in 1..=max_k {
        // Start the workers first, so process start-up is not timed.
        let workers: Vec<PyBulletWorker> = (0..k)
            .map(|_| PyBulletWorker::new(&scene).unwrap())
            .collect();
        let t = Instant::now();
        let total: u64 = std::thread::scope(|s| {
            let handles: Vec<_> = workers
                .into_iter()
                .map(|w| s.spawn(|| trot(w, &scene, clusters)))
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).sum()
        });
        let rate = total as f64 / t.elapsed().as_secs_f64();
        println!(
            "{k} worker(s) on {k} thread(s): {rate:.0} steps/s total, {:.0} per env",
            rate / k as f64
        );
    }
}
