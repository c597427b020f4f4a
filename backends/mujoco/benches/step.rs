//! One physics step (`mj_step` plus the divergence checks) per shipped terrain, the robot trotting.
use criterion::{criterion_group, criterion_main, Criterion};
use rat_core::env::Env;
use rat_core::spec::{EnvSpec, Scene, TerrainSpec};
use rat_core::PhysicsBackend;
use rat_mujoco::MujocoBackend;
use std::hint::black_box;

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("mujoco_step");
    for terrain in TerrainSpec::NAMES {
        let scene = Scene::shipped(terrain).unwrap();
        let mut env = Env::new(MujocoBackend::new(&scene).unwrap(), &scene, &EnvSpec::shipped()).unwrap();
        env.reset(0).unwrap();
        let mapper = env.mapper().clone();
        // Trot for 1 s so that contacts are those of walking, then time single steps.
        let targets: Vec<_> = (0..mapper.cluster().steps_per_cycle() as u64).map(|k| mapper.map(k, [1.0; 4]).unwrap().targets).collect();
        let b = env.backend_mut();
        for t in targets.iter().cycle().take(500) {
            b.set_joint_targets(t);
            b.step().unwrap();
        }
        let snapshot = b.snapshot().unwrap();
        let mut k = 0usize;
        group.bench_function(terrain, |bench| {
            bench.iter(|| {
                k += 1;
                if k % 2000 == 0 {
                    b.restore(&snapshot).unwrap();
                }
                b.set_joint_targets(&targets[k % targets.len()]);
                black_box(b.step().unwrap())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
