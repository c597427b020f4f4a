//! Trains PPO on the treadmill test backend and prints one line per update.
//!
//! `cargo run --release -p rat-policies --features testing --example train_treadmill -- [rl_steps] [envs] [load] [n_steps]`
use rat_core::engine::{EngineId, FromFn};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_policies::testing::{Treadmill, TreadmillParams};
use rat_policies::{PpoConfig, TrainSetup, Trainer};
use std::sync::Arc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: u64| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (rl_steps, envs, load, n_steps) = (
        arg(1, 40_960),
        arg(2, 1) as usize,
        arg(3, 0) as u32,
        arg(4, 2048) as usize,
    );
    let mut config = PpoConfig::shipped();
    config.n_steps = n_steps;
    let setup = TrainSetup {
        scene: Scene::shipped("flat")?,
        env_spec: EnvSpec::shipped(),
        config,
        seed: 1,
        num_envs: envs,
    };
    let params = TreadmillParams {
        load,
        ..TreadmillParams::default()
    };
    let mut t = Trainer::new(
        setup,
        Arc::new(FromFn::new(
            EngineId::Custom("treadmill"),
            move |_: &CompiledScene| Ok(Treadmill::new(params)),
        )),
    )?;
    while t.counters().rl_steps < rl_steps {
        let r = t.iterate()?.clone();
        println!(
            "{:>7} steps {:>7.2} s  return {:>7.2} +- {:>5.2}  std {:.3}  kl {:.4}  clip {:.3}  ev {:?}  collect {:.2} s update {:.2} s",
            r.rl_steps,
            r.wall_seconds,
            r.mean_return.unwrap_or(f64::NAN),
            r.std_return.unwrap_or(f64::NAN),
            r.policy_std,
            r.approx_kl,
            r.clip_fraction,
            r.explained_variance.map(|v| (v * 100.0).round() / 100.0),
            r.collect_seconds,
            r.update_seconds
        );
    }
    let mut p = t.policy().clone();
    p.set_deterministic(true);
    let mut s = rat_policies::gaussian::ActScratch::default();
    let mut a = [0.0; 4];
    p.mean_action(
        &[0.5, 0.5, 0.5, 0.5, 0.0, 0.3, 0.08, 0.0, 0.0, 0.0, 0.0, 0.0],
        &mut s,
        &mut a,
    )?;
    println!(
        "deterministic action {a:?}; {} RL steps/s",
        t.counters().rl_steps as f64 / t.wall_seconds()
    );
    Ok(())
}
