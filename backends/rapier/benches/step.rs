//! Criterion benches of the Rapier backend: one physics step of the trotting robot on every
//! terrain, one sensor read, one snapshot and one restore.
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

criterion_group!(benches, step, sensors, snapshot);
criterion_main!(benches);
