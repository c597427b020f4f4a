//! `rat-bench`: rollouts, step benchmarks, training and reports for the rat robot on every backend.

use clap::{Parser, Subcommand};
#[allow(unused_imports)]
use rat_bench::run::{bench_step, rollout_report, RolloutReport, StepBenchReport};
use rat_bench::{with_backend, BackendKind, BenchError};
use rat_core::policy::Policy;
use rat_core::spec::{EnvSpec, Scene};
use rat_policies::OpenLoopTrot;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "rat-bench", version, about = "Rat-robot locomotion across physics engines")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one episode of a policy and report distance, speed and whether the terrain was passed.
    Rollout {
        /// Physics backend (rapier, mujoco, pybullet).
        #[arg(long, default_value = "rapier")]
        backend: String,
        /// Terrain (flat, planks, uphill, logs, stairs).
        #[arg(long, default_value = "flat")]
        terrain: String,
        /// `trot` (open-loop, a = 1) or the path of a policy file.
        #[arg(long, default_value = "trot")]
        policy: String,
        /// RL steps (time clusters) of the episode.
        #[arg(long, default_value_t = 200)]
        rl_steps: u64,
        /// Reset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print one JSON object instead of a line of text.
        #[arg(long)]
        json: bool,
    },
    /// The main job: the open-loop trot on every terrain and every compiled backend, as a table.
    Report {
        /// Backends to run (comma-separated, or `all` for every compiled one).
        #[arg(long, default_value = "all")]
        backends: String,
        /// RL steps per episode.
        #[arg(long, default_value_t = 200)]
        rl_steps: u64,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Measure raw engine steps/s against env steps/s on one backend and terrain.
    BenchStep {
        /// Physics backend.
        #[arg(long, default_value = "rapier")]
        backend: String,
        /// Terrain.
        #[arg(long, default_value = "flat")]
        terrain: String,
        /// Physics steps per measurement.
        #[arg(long, default_value_t = 100_000)]
        steps: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

fn policy_from_arg(arg: &str) -> Result<Box<dyn Policy>, BenchError> {
    match arg {
        "trot" => Ok(Box::new(OpenLoopTrot::default())),
        other => Err(BenchError::UnknownPolicy(other.to_string())),
    }
}

fn print_json<T: serde::Serialize>(v: &T) {
    println!("{}", serde_json::to_string_pretty(v).expect("reports serialise to JSON"));
}

fn run(cli: Cli) -> Result<(), BenchError> {
    match cli.command {
        Command::Rollout { backend, terrain, policy, rl_steps, seed, json } => {
            let kind = BackendKind::parse_compiled(&backend)?;
            let scene = Scene::shipped(&terrain)?;
            let env_spec = EnvSpec::shipped();
            let mut p = policy_from_arg(&policy)?;
            let report: RolloutReport = with_backend!(kind, &scene, |b| rollout_report(b, &scene, &env_spec, &mut p, &policy, seed, rl_steps))?;
            if json {
                print_json(&report);
            } else {
                let s = &report.summary;
                println!(
                    "{} on {} with {}: {:.3} m in {:.2} s ({:.3} m/s), passed: {}, {}",
                    report.backend,
                    report.terrain,
                    report.policy,
                    s.distance_m,
                    s.sim_seconds,
                    s.mean_speed_mps,
                    s.passed,
                    s.termination.as_deref().unwrap_or(if s.truncated { "time limit" } else { "running" })
                );
            }
        }
        Command::Report { backends, rl_steps, json } => {
            let kinds = BackendKind::parse_list(&backends)?;
            if kinds.is_empty() {
                return Err(BenchError::NotCompiled { name: "rapier".into(), compiled: vec![] });
            }
            let rows = rat_bench::report::trot_table(&kinds, rl_steps)?;
            if json {
                print_json(&rows);
            } else {
                print!("{}", rat_bench::report::markdown_table(&rows));
            }
        }
        Command::BenchStep { backend, terrain, steps, json } => {
            let kind = BackendKind::parse_compiled(&backend)?;
            let scene = Scene::shipped(&terrain)?;
            let env_spec = EnvSpec::shipped();
            let report: StepBenchReport = with_backend!(kind, &scene, |b| bench_step(b, &scene, &env_spec, steps))?;
            if json {
                print_json(&report);
            } else {
                println!(
                    "{} on {}: raw {:.0} steps/s, env {:.0} steps/s, overhead {:.2} %",
                    report.backend, report.terrain, report.raw_steps_per_second, report.env_steps_per_second, report.overhead_percent
                );
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    // `rat-bench __rat-pybullet-worker` is a PyBullet worker process (see rat_pybullet::worker);
    // otherwise this marks rat-bench as the worker host for PyBulletWorker.
    #[cfg(feature = "pybullet")]
    rat_pybullet::worker::serve_if_requested();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rat-bench: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
