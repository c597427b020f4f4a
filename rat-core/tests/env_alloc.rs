//! The env's hot path allocates nothing: `step` in both action spaces, with IMU noise and latency
//! (tracing off, no observers); `reset` allocates only what the start state's forward kinematics
//! does (one vector of body frames).

use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::env::Env;
use rat_core::error::BackendError;
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::Vector3;
use rat_core::scene::CompiledScene;
use rat_core::spec::{ActionSpace, ImuNoiseSpec};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Walks forward at a steady speed, standing.
struct Walk {
    t: f64,
}

impl PhysicsBackend for Walk {
    type Snapshot = f64;
    fn name(&self) -> &'static str {
        "walk"
    }
    fn reset(&mut self, _: &InitialState) -> Result<(), BackendError> {
        self.t = 0.0;
        Ok(())
    }
    fn set_joint_targets(&mut self, _: &[f64; NUM_JOINTS]) {}
    fn step(&mut self) -> Result<(), BackendError> {
        self.t += 0.002;
        Ok(())
    }
    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        Ok(SensorFrame {
            sim_time_s: self.t,
            imu_velocity_body: Vector3::new(0.1, 0.0, 0.0),
            imu_gyro_body: Vector3::new(0.0, 0.0, 0.01),
            imu_position_world: Vector3::new(0.1 * self.t, 0.0, 0.064),
            joint_torques: [0.01; NUM_JOINTS],
            joint_velocities: [0.5; NUM_JOINTS],
            ..SensorFrame::default()
        })
    }
    fn snapshot(&mut self) -> Result<f64, BackendError> {
        Ok(self.t)
    }
    fn restore(&mut self, s: &f64) -> Result<(), BackendError> {
        self.t = *s;
        Ok(())
    }
}

#[test]
fn step_and_reset_allocate_nothing() {
    for space in [ActionSpace::Hierarchical, ActionSpace::Joint] {
        let base = CompiledScene::shipped("planks").unwrap();
        let mut spec = base.env().clone();
        spec.action_space = space;
        spec.episode.imu = ImuNoiseSpec {
            velocity_std_mps: 0.05,
            gyro_std_radps: 0.1,
            latency_steps: 5,
        };
        let scene = base.with_env(spec).unwrap();
        let mut env = Env::new(Walk { t: 0.0 }, &scene);
        let action = vec![0.5; space.action_dim()];
        env.reset(1).unwrap();
        env.step(&action).unwrap();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        std::hint::black_box(env.initial_state(2));
        let start = ALLOCATIONS.load(Ordering::Relaxed) - before;
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        env.reset(2).unwrap();
        let n = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(n, start, "{space:?}: reset allocated {n} times");
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for _ in 0..50 {
            std::hint::black_box(env.step(&action).unwrap());
        }
        let n = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(n, 0, "{space:?}: 50 steps allocated {n} times");
    }
}
