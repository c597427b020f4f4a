//! The backend's own per-step work allocates nothing: setting targets and reading sensors are
//! allocation-free, and `step` allocates exactly what Rapier's own step does (`raw_step`).

use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::scene::CompiledScene;
use rat_rapier::RapierBackend;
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

fn count(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    f();
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

#[test]
fn targets_sensors_and_checks_allocate_nothing() {
    let scene = CompiledScene::shipped("logs").unwrap();
    let env = Env::new(RapierBackend::new(&scene).unwrap(), &scene);
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let table: Vec<[f64; 8]> = (0..376)
        .map(|k| mapper.map(k, [1.0; 4]).unwrap().targets)
        .collect();
    let mut b = env.into_backend();
    b.reset(&init).unwrap();
    for t in table.iter().cycle().take(600) {
        b.set_joint_targets(t);
        b.step().unwrap();
    }
    let n = count(|| {
        for t in &table {
            b.set_joint_targets(t);
            let f = b.sensors().unwrap();
            std::hint::black_box(f);
        }
    });
    assert_eq!(
        n,
        0,
        "set_joint_targets + sensors allocated {n} times in {} calls",
        table.len()
    );
    // `step` = Rapier's step + the backend's bookkeeping and divergence checks: same allocations
    // as `raw_step` from the same state.
    let snap = b.snapshot().unwrap();
    let mut per_step = [0u64; 2];
    for (i, raw) in [false, true].into_iter().enumerate() {
        b.restore(&snap).unwrap();
        per_step[i] = count(|| {
            for t in &table {
                b.set_joint_targets(t);
                if raw {
                    b.raw_step().unwrap()
                } else {
                    b.step().unwrap()
                }
            }
        });
    }
    println!(
        "allocations per physics step inside Rapier: {:.1}",
        per_step[1] as f64 / table.len() as f64
    );
    assert_eq!(
        per_step[0], per_step[1],
        "step allocates beyond Rapier's own step"
    );
}
