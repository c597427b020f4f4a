//! Criterion benches of the engine-free hot path: mapping + IK for 4 legs, the cluster filter, and
//! the env step overhead on a backend that does no physics.
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::cluster::{ClusterFilter, IncrementalMean};
use rat_core::env::Env;
use rat_core::error::BackendError;
use rat_core::leg::NUM_JOINTS;
use rat_core::mapping::{ActionMapper, Mapped, STEP_BATCH, SimdKernel};
use rat_core::nalgebra::Vector3;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, RobotSpec, Scene};
use std::hint::black_box;

/// A backend that integrates nothing: it returns a fixed standing frame, so the env's own cost is
/// what is timed.
struct Null {
    t: f64,
    frame: SensorFrame,
}

impl PhysicsBackend for Null {
    type Snapshot = f64;
    fn name(&self) -> &'static str {
        "null"
    }
    fn reset(&mut self, _: &InitialState) -> Result<(), BackendError> {
        self.t = 0.0;
        Ok(())
    }
    fn set_joint_targets(&mut self, t: &[f64; NUM_JOINTS]) {
        self.frame.joint_positions = *t;
    }
    fn step(&mut self) -> Result<(), BackendError> {
        self.t += 0.002;
        Ok(())
    }
    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        self.frame.sim_time_s = self.t;
        Ok(self.frame)
    }
    fn snapshot(&mut self) -> Result<f64, BackendError> {
        Ok(self.t)
    }
    fn restore(&mut self, s: &f64) -> Result<(), BackendError> {
        self.t = *s;
        Ok(())
    }
}

fn mapping(c: &mut Criterion) {
    let mapper = ActionMapper::new(&RobotSpec::shipped(), &EnvSpec::shipped()).unwrap();
    let mut k = 0u64;
    c.bench_function("mapping_ik_4_legs", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            black_box(
                mapper
                    .map(black_box(k), black_box([0.9, 1.0, 0.8, 0.95]))
                    .unwrap(),
            )
        })
    });
    // The faithful twin: parametric timing, motor angles as servo targets.
    let faithful = ActionMapper::new(&RobotSpec::faithful(), &EnvSpec::faithful()).unwrap();
    c.bench_function("mapping_ik_4_legs_faithful", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            black_box(
                faithful
                    .map(black_box(k), black_box([0.9, 1.0, 0.8, 0.95]))
                    .unwrap(),
            )
        })
    });
    // Side by side: the reference kernel (the baseline), each compilation of the fast kernel, and
    // the fast kernel into a caller's buffer as the env calls it (no copy of the result).
    for (name, m) in [("mapping_ik", &mapper), ("mapping_ik_faithful", &faithful)] {
        let mut g = c.benchmark_group(name);
        g.bench_function("reference", |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                black_box(
                    m.map_reference(black_box(k), black_box([0.9, 1.0, 0.8, 0.95]))
                        .unwrap(),
                )
            })
        });
        for kernel in [SimdKernel::Baseline, SimdKernel::Avx] {
            let Ok(fast) = m.clone().with_kernel(kernel) else {
                continue;
            };
            g.bench_function(format!("fast_{kernel}"), |b| {
                b.iter(|| {
                    k = k.wrapping_add(1);
                    black_box(
                        fast.map(black_box(k), black_box([0.9, 1.0, 0.8, 0.95]))
                            .unwrap(),
                    )
                })
            });
            let mut out = Mapped::default();
            g.bench_function(format!("fast_{kernel}_into"), |b| {
                b.iter(|| {
                    k = k.wrapping_add(1);
                    fast.map_into(black_box(k), black_box([0.9, 1.0, 0.8, 0.95]), &mut out)
                        .unwrap();
                    black_box(&out);
                })
            });
            // The env's path: STEP_BATCH consecutive steps of one RL step at once. Criterion's
            // time is per batch; its throughput (elements = steps) gives the time per step.
            let mut outs = [Mapped::default(); STEP_BATCH];
            g.throughput(Throughput::Elements(STEP_BATCH as u64));
            g.bench_function(format!("fast_{kernel}_steps_x{STEP_BATCH}"), |b| {
                b.iter(|| {
                    k = k.wrapping_add(STEP_BATCH as u64);
                    fast.map_steps(black_box(k), black_box([0.9, 1.0, 0.8, 0.95]), &mut outs)
                        .unwrap();
                    black_box(&outs);
                })
            });
            g.throughput(Throughput::Elements(1));
        }
        g.finish();
    }
}

fn filter(c: &mut Criterion) {
    let mut f = IncrementalMean::default();
    let samples: Vec<Vector3<f64>> = (0..47)
        .map(|i| Vector3::new(i as f64, 0.5, -0.1 * i as f64))
        .collect();
    c.bench_function("filter_47_samples", |b| {
        b.iter(|| {
            f.reset();
            for s in &samples {
                f.push(black_box(*s));
            }
            black_box(f.value())
        })
    });
}

fn env_step(c: &mut Criterion) {
    let frame = SensorFrame {
        imu_position_world: Vector3::new(0.0, 0.0, 0.064),
        imu_velocity_body: Vector3::new(0.15, 0.0, 0.0),
        ..SensorFrame::default()
    };
    let mut spec = EnvSpec::shipped();
    spec.episode.max_rl_steps = rat_core::limits::MAX_RL_STEPS;
    let scene = CompiledScene::new(Scene::shipped("flat").unwrap(), spec).unwrap();
    let mut env = Env::new(Null { t: 0.0, frame }, &scene);
    env.reset(0).unwrap();
    c.bench_function("env_step_null_backend_47_physics_steps", |b| {
        b.iter(|| {
            let out = env.step(black_box(&[1.0; 4])).unwrap();
            // Episodes are bounded (rat_core::limits::MAX_RL_STEPS): start another at the end.
            if out.truncated || out.terminated {
                env.reset(0).unwrap();
            }
            black_box(out.reward)
        })
    });
}

criterion_group!(benches, mapping, filter, env_step);
criterion_main!(benches);
