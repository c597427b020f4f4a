//! `rat-bench train` on the treadmill test backend (no physics engine needed): the same code path
//! as the CLI (progress bar, progress.csv, curve.svg, policy.json, checkpoints, JSON summary on
//! stdout), for measuring throughput, memory and scaling with workers.
//!
//! ```text
//! cargo run --release -p rat-bench --example train_treadmill -- --out DIR [--rl-steps N] [--envs K]
//!     [--seed S] [--load L] [--resume]
//! ```
//! `--load L` adds about the work of a physics engine per physics step to the treadmill (see
//! `rat_policies::testing`); 0 is the bare treadmill.
use rat_bench::train::{TrainOptions, train};
use rat_core::engine::{EngineId, FromFn};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use rat_policies::testing::{Treadmill, TreadmillParams};
use rat_policies::{PpoConfig, TrainSetup};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let number = |name: &str, default: u64| match value(name) {
        None => Ok(default),
        Some(v) => v.parse::<u64>().map_err(|e| format!("{name} {v}: {e}")),
    };
    let parsed = (|| -> Result<_, String> {
        let out = PathBuf::from(value("--out").ok_or("--out DIR is required")?);
        Ok((
            out,
            number("--rl-steps", 20_480)?,
            number("--envs", 1)? as usize,
            number("--seed", 0)?,
            number("--load", 0)? as u32,
        ))
    })();
    let (out, rl_steps, envs, seed, load) = match parsed {
        Ok(p) => p,
        Err(e) => {
            eprintln!("train_treadmill: {e}");
            return ExitCode::from(2);
        }
    };
    let setup = TrainSetup {
        scene: Scene::shipped("flat").expect("shipped terrain"),
        env_spec: EnvSpec::shipped(),
        config: PpoConfig::shipped(),
        seed,
        num_envs: envs,
    };
    let opts = TrainOptions {
        rl_steps,
        out,
        resume: args.iter().any(|a| a == "--resume"),
        checkpoint_every: 1,
        max_updates: None,
        progress: true,
        snapshot_every: None,
    };
    let params = TreadmillParams {
        load,
        ..TreadmillParams::default()
    };
    match train(
        setup,
        Arc::new(FromFn::new(
            EngineId::Custom("treadmill"),
            move |_: &CompiledScene| Ok(Treadmill::new(params)),
        )),
        &opts,
    ) {
        Ok(summary) => {
            println!(
                "{}",
                serde_json::to_string_pretty(&summary).expect("the summary serialises")
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("train_treadmill: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
