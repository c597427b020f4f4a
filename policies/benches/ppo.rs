//! Criterion benches of the learning hot path: MLP forward, an MLP train step at batch 64, one PPO
//! minibatch step, a whole PPO update on a filled buffer (one and two threads), and rollout collection with 1 and 2
//! worker threads on the treadmill test backend.
//!
//! `cargo bench -p rat-policies --bench ppo` (the `testing` feature is enabled by the crate's
//! dev-dependencies). The fixtures (networks, buffers, worker pools) are
//! `rat_policies::testing::bench`; this file only measures them.
//!
//! The single-threaded benches (`mlp_*`, `ppo_minibatch_step`, `ppo_update/..._shards/1`) measure
//! the **CPU time of the benchmarking thread** (`CLOCK_THREAD_CPUTIME_ID`), so their figures hold on
//! a machine shared with other work. The multi-threaded ones (`ppo_update/..._shards/2`,
//! `collect_*`, `parallel_control`) measure wall time: their speedup needs idle cores, and
//! `parallel_control` (two threads of pure arithmetic) shows how much parallelism the machine
//! offered during the run, to compare `collect_*/workers/2` against.
use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rat_policies::testing::bench::{
    Collection, MlpForward, MlpTrainStep, PpoMinibatchStep, PpoUpdate,
};
use std::hint::black_box;
use std::time::Duration;

/// CPU time of the calling thread (ns).
fn thread_cpu_ns() -> f64 {
    rat_core::timing::thread_cpu_seconds().expect("the thread CPU clock is available") * 1e9
}

/// Criterion measurement of the benchmarking thread's CPU time.
struct ThreadCpu;

struct NsFormatter;

impl ValueFormatter for NsFormatter {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (div, unit) = if typical < 1e3 {
            (1.0, "ns")
        } else if typical < 1e6 {
            (1e3, "µs (CPU)")
        } else if typical < 1e9 {
            (1e6, "ms (CPU)")
        } else {
            (1e9, "s (CPU)")
        };
        for v in values.iter_mut() {
            *v /= div;
        }
        unit
    }

    fn scale_throughputs(
        &self,
        _typical: f64,
        throughput: &Throughput,
        values: &mut [f64],
    ) -> &'static str {
        let n = match throughput {
            Throughput::Elements(n)
            | Throughput::Bytes(n)
            | Throughput::BytesDecimal(n)
            | Throughput::Bits(n) => *n as f64,
            Throughput::ElementsAndBytes { elements, .. } => *elements as f64,
        };
        for v in values.iter_mut() {
            *v = n * 1e9 / *v;
        }
        "elem/s (CPU)"
    }

    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

impl Measurement for ThreadCpu {
    type Intermediate = f64;
    type Value = f64;
    fn start(&self) -> f64 {
        thread_cpu_ns()
    }
    fn end(&self, start: f64) -> f64 {
        thread_cpu_ns() - start
    }
    fn add(&self, a: &f64, b: &f64) -> f64 {
        a + b
    }
    fn zero(&self) -> f64 {
        0.0
    }
    fn to_f64(&self, v: &f64) -> f64 {
        *v
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &NsFormatter
    }
}

fn mlp_forward(c: &mut Criterion<ThreadCpu>) {
    let mut g = c.benchmark_group("mlp_forward_12-64-64-4");
    for batch in [1usize, 64] {
        let mut f = MlpForward::new(batch).unwrap();
        g.bench_function(BenchmarkId::new("batch", batch), |b| {
            b.iter(|| black_box(f.run().unwrap()))
        });
    }
    g.finish();
}

/// Forward, mean-squared-error gradient, backward, Adam: one supervised train step.
fn mlp_train_step(c: &mut Criterion<ThreadCpu>) {
    let mut f = MlpTrainStep::new().unwrap();
    c.bench_function("mlp_train_step_12-64-64-4_batch64", |b| {
        b.iter(|| black_box(f.run().unwrap()))
    });
}

/// One PPO gradient step on a minibatch of 64: loss and gradient of the mean network, log-std and
/// value network, gradient-norm clipping, Adam.
fn ppo_minibatch_step(c: &mut Criterion<ThreadCpu>) {
    let mut f = PpoMinibatchStep::new().unwrap();
    c.bench_function("ppo_minibatch_step_batch64", |b| {
        b.iter(|| black_box(f.run().unwrap()))
    });
}

/// A whole PPO update at SB3's defaults: 2048 transitions, 10 epochs of 32 minibatches of 64.
fn ppo_update_with(c: &mut Criterion<impl Measurement + 'static>, shards: usize) {
    let f = PpoUpdate::new().unwrap();
    let mut g = c.benchmark_group("ppo_update");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function(
        BenchmarkId::new("2048_transitions_10_epochs_batch64_shards", shards),
        |b| {
            b.iter_batched(
                || f.state(),
                |state| black_box(f.run(state, shards).unwrap()),
                criterion::BatchSize::LargeInput,
            )
        },
    );
    g.finish();
}

/// A whole PPO update at SB3's defaults (2048 transitions, 10 epochs of 32 minibatches of 64) in
/// one thread (CPU time).
fn ppo_update(c: &mut Criterion<ThreadCpu>) {
    ppo_update_with(c, 1);
}

/// The same update with each minibatch split over two threads (wall time).
fn ppo_update_two_threads(c: &mut Criterion) {
    ppo_update_with(c, 2);
}

/// Two threads of pure arithmetic against one: the parallelism the machine offers right now.
fn parallel_control(c: &mut Criterion) {
    fn spin(n: u64) -> f64 {
        (0..n).map(|i| (i as f64 * 1e-7).sin()).sum()
    }
    let n = 2_000_000;
    let mut g = c.benchmark_group("parallel_control");
    g.sample_size(10);
    for threads in [1u64, 2] {
        g.throughput(Throughput::Elements(n * threads));
        g.bench_function(BenchmarkId::new("threads", threads), |b| {
            b.iter(|| {
                let h: Vec<_> = (0..threads)
                    .map(|_| std::thread::spawn(move || spin(n)))
                    .collect();
                black_box(h.into_iter().map(|h| h.join().unwrap()).sum::<f64>())
            })
        });
    }
    g.finish();
}

/// Rollout collection with 1 and 2 worker threads: 512 RL steps per environment. `load` 0 is the
/// bare treadmill (the env's mapping and IK dominate); `load` 40 adds about the cost of a physics
/// engine per physics step.
fn collect(c: &mut Criterion) {
    let n_steps = 512;
    for load in [0u32, 40] {
        let mut g = c.benchmark_group(format!("collect_treadmill_load{load}"));
        g.sample_size(10).measurement_time(Duration::from_secs(8));
        for workers in [1usize, 2] {
            let mut f = Collection::new(load, workers, n_steps).unwrap();
            g.throughput(Throughput::Elements((n_steps * workers) as u64));
            g.bench_function(BenchmarkId::new("workers", workers), |b| {
                b.iter(|| black_box(f.run().unwrap()))
            });
        }
        g.finish();
    }
}

criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = mlp_forward, mlp_train_step, ppo_minibatch_step, ppo_update
}
criterion_group!(wall_time, ppo_update_two_threads, parallel_control, collect);
criterion_main!(cpu_time, wall_time);
