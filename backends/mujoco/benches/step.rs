//! One physics step (`mj_step` plus the divergence checks) per shipped terrain, the robot trotting;
//! compiling a scene (MJCF text and MuJoCo's compiler) against instantiating a simulation of it
//! (one `mjData`).
use criterion::{Criterion, criterion_group, criterion_main};
use rat_core::PhysicsBackend;
use rat_core::env::Env;
use rat_core::scene::CompiledScene;
use rat_core::spec::TerrainSpec;
use rat_mujoco::MujocoBackend;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Physics steps of trot before the timed state is captured (1 s).
const WARMUP: usize = 500;

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("mujoco_step");
    for terrain in TerrainSpec::NAMES {
        let scene = CompiledScene::shipped(terrain).unwrap();
        let mut env = Env::new(MujocoBackend::new(&scene).unwrap(), &scene);
        env.reset(0).unwrap();
        let mapper = env.mapper().clone();
        // Trot for 1 s so that contacts are those of walking, then time single steps.
        let targets: Vec<_> = (0..mapper.cluster().steps_per_cycle() as u64)
            .map(|k| mapper.map(k, [1.0; 4]).unwrap().targets)
            .collect();
        let b = env.backend_mut();
        for t in targets.iter().cycle().take(WARMUP) {
            b.set_joint_targets(t);
            b.step().unwrap();
        }
        let snapshot = b.snapshot().unwrap();
        group.bench_function(terrain, |bench| {
            bench.iter_custom(|iters| {
                // Chunks of at most 1 s of trot from the same walking state, restored untimed, so
                // that every sample times steps of the same gait (not a fallen robot).
                let mut total = Duration::ZERO;
                let mut done = 0u64;
                while done < iters {
                    b.restore(&snapshot).unwrap();
                    let n = (iters - done).min(500);
                    let t = Instant::now();
                    for k in 0..n {
                        b.set_joint_targets(&targets[(WARMUP + k as usize) % targets.len()]);
                        b.step().unwrap();
                    }
                    total += t.elapsed();
                    done += n;
                }
                black_box(b.sensors().unwrap().sim_time_s);
                total
            })
        });
    }
    group.finish();
}

/// The per-step costs the env adds around `mj_step` on the backend's side: reading the sensors
/// and the divergence checks (`step` minus `raw_step`).
fn overhead(c: &mut Criterion) {
    let scene = CompiledScene::shipped("flat").unwrap();
    let mut env = Env::new(MujocoBackend::new(&scene).unwrap(), &scene);
    env.reset(0).unwrap();
    env.step(&[1.0; 4]).unwrap();
    let b = env.backend_mut();
    let mut group = c.benchmark_group("mujoco_backend_overhead");
    group.bench_function("sensors", |bench| {
        bench.iter(|| black_box(b.sensors().unwrap()))
    });
    let snapshot = b.snapshot().unwrap();
    for (name, checked) in [("raw_step", false), ("step", true)] {
        group.bench_function(name, |bench| {
            bench.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                let mut done = 0u64;
                while done < iters {
                    b.restore(&snapshot).unwrap();
                    let n = (iters - done).min(200);
                    let t = Instant::now();
                    for _ in 0..n {
                        if checked {
                            b.step().unwrap();
                        } else {
                            b.raw_step().unwrap();
                        }
                    }
                    total += t.elapsed();
                    done += n;
                }
                total
            })
        });
    }
    group.finish();
}

/// Compiling a scene into the engine's model against instantiating a simulation of it, and the
/// model of a domain-randomisation sample from the base model (`Engine::recompile`) against
/// compiling the sample.
fn engine(c: &mut Criterion) {
    use rat_core::engine::Engine;
    use rat_core::randomization::{DomainRandomization, Range};
    use std::sync::Arc;
    let engine = rat_mujoco::MujocoEngine;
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
    group.sample_size(50);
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

criterion_group!(benches, step, overhead, engine);
criterion_main!(benches);
