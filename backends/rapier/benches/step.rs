//! Criterion benches of the Rapier backend: one physics step of the trotting robot on every
//! terrain, one sensor read, one snapshot and one restore; compiling a scene into a
//! [`RapierModel`](rat_rapier::RapierModel) against instantiating a simulation of it (a copy of
//! its world) and patching it for a domain-randomisation sample.
//!
//! ```text
//! cargo bench -p rat-rapier --bench step
//! ```
use criterion::{Criterion, criterion_group, criterion_main};
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::scene::CompiledScene;
use rat_core::spec::TerrainSpec;
use rat_rapier::RapierBackend;
use std::hint::black_box;

/// Physics steps after which a bench rewinds to the start of the walk, so that every terrain is
/// timed while the robot walks towards its obstacles.
const REWIND: usize = 3000;

/// A backend that has settled in the standing pose, its snapshot, and one gait cycle of trot
/// targets.
fn walking(terrain: &str) -> (RapierBackend, rat_rapier::RapierSnapshot, Vec<[f64; 8]>) {
    let scene = CompiledScene::shipped(terrain).expect("shipped terrain");
    let spec = scene.env().clone();
    let env = Env::new(RapierBackend::new(&scene).expect("backend"), &scene);
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let cycle = u64::from(env.cluster().steps_per_cycle());
    let targets = (0..cycle)
        .map(|k| mapper.map(k, [1.0; 4]).expect("trot targets").targets)
        .collect();
    let mut b = env.into_backend();
    b.reset(&init).expect("reset");
    b.set_joint_targets(&init.joint_targets);
    for _ in 0..spec.episode.settle_steps {
        b.step().expect("settling");
    }
    let snap = b.snapshot().expect("snapshot");
    (b, snap, targets)
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("physics_step");
    for terrain in TerrainSpec::NAMES {
        let (mut b, snap, targets) = walking(terrain);
        let mut k = 0usize;
        group.bench_function(terrain, |bench| {
            bench.iter(|| {
                if k.is_multiple_of(REWIND) {
                    b.restore(&snap).expect("restore");
                }
                b.set_joint_targets(&targets[k % targets.len()]);
                k += 1;
                black_box(b.step())
            })
        });
    }
    group.finish();
}

fn sensors(c: &mut Criterion) {
    let (mut b, _, targets) = walking("logs");
    b.set_joint_targets(&targets[0]);
    b.step().expect("step");
    c.bench_function("sensors_logs", |bench| {
        bench.iter(|| black_box(b.sensors()))
    });
}

fn snapshot(c: &mut Criterion) {
    let (mut b, _, _) = walking("logs");
    c.bench_function("snapshot_logs", |bench| {
        bench.iter(|| black_box(b.snapshot()))
    });
    let snap = b.snapshot().expect("snapshot");
    c.bench_function("restore_logs", |bench| {
        bench.iter(|| black_box(b.restore(&snap)))
    });
}

fn engine(c: &mut Criterion) {
    use rat_core::engine::Engine;
    use rat_core::randomization::{DomainRandomization, Range};
    use rat_rapier::RapierEngine;
    use std::sync::Arc;
    let engine = RapierEngine::default();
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
    group.bench_function("compile", |bench| {
        bench.iter(|| black_box(engine.compile(&scene)))
    });
    group.bench_function("instantiate", |bench| {
        bench.iter(|| black_box(engine.instantiate(&scene, &model)))
    });
    group.bench_function("recompile_sample", |bench| {
        bench.iter(|| black_box(engine.recompile(&model, &sample)))
    });
    group.bench_function("compile_sample", |bench| {
        bench.iter(|| black_box(engine.compile(&sample)))
    });
    group.finish();
}

criterion_group!(benches, step, sensors, snapshot, engine);
criterion_main!(benches);
