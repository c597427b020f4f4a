//! `rat-bench`: rollouts, step benchmarks, training and reports for the rat robot on every backend.

use clap::{Parser, Subcommand};
#[allow(unused_imports)]
use rat_bench::run::{RolloutReport, StepBenchReport, bench_step, rollout_report};
use rat_bench::train::{TrainOptions, TrainSummary};
use rat_bench::{BackendKind, BenchError, with_backend, with_backend_factory};
use rat_core::policy::Policy;
use rat_core::spec::{ActionSpace, EnvSpec, Scene};
use rat_policies::checkpoint::PolicyFile;
use rat_policies::{OpenLoopTrot, PpoConfig, TrainSetup};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "rat-bench",
    version,
    about = "Rat-robot locomotion across physics engines"
)]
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
    /// The main job: the conformance scenes, then the open-loop trot and every shipped policy on
    /// every terrain and compiled engine; writes `OUT/conformance` and `OUT/transfer` and prints a
    /// summary table.
    Report {
        /// Backends to run (comma-separated, or `all` for every compiled one).
        #[arg(long, default_value = "all")]
        backends: String,
        /// Directory of shipped policies (`*/policy.json`).
        #[arg(long, default_value = "models/policies")]
        policies: PathBuf,
        /// Episodes per policy, engine and terrain (seeds 0..N with the evaluation start noise).
        #[arg(long, default_value_t = 5)]
        episodes: usize,
        /// RL steps per episode (default: each policy's env spec, 200).
        #[arg(long)]
        rl_steps: Option<u32>,
        /// Worker threads (PyBullet runs one worker process per thread).
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Output directory.
        #[arg(long, default_value = "reports")]
        out: PathBuf,
        /// Only the open-loop trot, seed 0 (or seeds 0..N with `--episodes N` above 1) as a table;
        /// writes nothing.
        #[arg(long)]
        trot_only: bool,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Train a Gaussian MLP policy with PPO; writes checkpoint.json, policy.json, progress.csv and
    /// curve.svg into --out.
    Train {
        /// Physics backend (rapier, mujoco, pybullet).
        #[arg(long)]
        backend: String,
        /// Terrain (flat, planks, uphill, logs, stairs).
        #[arg(long)]
        terrain: String,
        /// Train until at least this many RL steps (whole updates of n_steps * envs).
        #[arg(long)]
        rl_steps: u64,
        /// Run seed: same seed and same --envs give bit-identical training.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Parallel environments, each on its own worker thread.
        #[arg(long, default_value_t = 1)]
        envs: usize,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Action space: hierarchical (the paper's 4 radius ratios per time cluster) or joint (8
        /// motor signals every physics step).
        #[arg(long, default_value = "hierarchical")]
        action_space: ActionSpace,
        /// PPO configuration file (default: the shipped models/ppo.toml, SB3's defaults).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Domain randomisation ranges (a TOML table like `models/randomization.toml`): every
        /// episode samples mass, friction, servo gain and torque limit, IMU noise and latency.
        /// Replaces the config's `[randomization]` table.
        #[arg(long)]
        randomization: Option<PathBuf>,
        /// Continue the run in --out from its checkpoint (same backend, terrain, seed, envs, config).
        #[arg(long)]
        resume: bool,
        /// Write the checkpoint and the other files every N updates (and at the end).
        #[arg(long, default_value_t = 1)]
        checkpoint_every: u64,
        /// Stop after N updates of this session (resume later with --resume).
        #[arg(long)]
        max_updates: Option<u64>,
        /// Print one JSON summary on stdout (the progress bar stays on stderr).
        #[arg(long)]
        json: bool,
    },
    /// Evaluate every policy (and the trot) on every engine and terrain; write the transfer report.
    Transfer {
        /// Directory of policy files (`*.json` or `*/policy.json`).
        #[arg(long, default_value = "models/policies")]
        policies: PathBuf,
        /// Engines (comma-separated, or `all` for every compiled one).
        #[arg(long, default_value = "all")]
        backends: String,
        /// Terrains (comma-separated, or `all`).
        #[arg(long, default_value = "all")]
        terrains: String,
        /// Episodes per policy, engine and terrain (seeds 0..N with the evaluation start noise).
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Leave the open-loop trot out.
        #[arg(long)]
        no_trot: bool,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Output directory (report.md, report.json, SVG plots).
        #[arg(long, default_value = "reports/transfer")]
        out: PathBuf,
        /// Print the JSON report on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Canonical physics scenes with analytic answers and the twin's servo and standing, per engine.
    Conformance {
        /// Engines (comma-separated, or `all` for every compiled one).
        #[arg(long, default_value = "all")]
        backends: String,
        /// Output directory (report.md, report.json, SVG plots).
        #[arg(long, default_value = "reports/conformance")]
        out: PathBuf,
        /// Print the JSON report on stdout.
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
    /// Write the generated MJCF of every shipped terrain (default: models/generated/mujoco/), for
    /// MuJoCo's own viewer and Python bindings.
    #[cfg(feature = "mujoco")]
    ExportModels {
        /// Output directory.
        #[arg(long)]
        dir: Option<std::path::PathBuf>,
    },
}

/// The policy of `--policy` and, for a policy file, the env spec it was trained in.
fn policy_from_arg(arg: &str) -> Result<(Box<dyn Policy>, Option<EnvSpec>), BenchError> {
    match arg {
        "trot" => Ok((Box::new(OpenLoopTrot::default()), None)),
        path if Path::new(path).is_file() => {
            let file = PolicyFile::load(path)?;
            Ok((Box::new(file.to_policy()), Some(file.env_spec)))
        }
        other => Err(BenchError::UnknownPolicy(other.to_string())),
    }
}

fn print_json<T: serde::Serialize>(v: &T) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).expect("reports serialise to JSON")
    );
}

// Without any backend feature `with_backend!` only reports "not compiled", leaving the arguments
// prepared for it unused.
#[cfg_attr(
    not(any(feature = "rapier", feature = "mujoco", feature = "pybullet")),
    allow(unused_variables, unused_mut)
)]
fn run(cli: Cli) -> Result<(), BenchError> {
    match cli.command {
        Command::Rollout {
            backend,
            terrain,
            policy,
            rl_steps,
            seed,
            json,
        } => {
            let scene = Scene::shipped(&terrain)?;
            let (mut p, trained_in) = policy_from_arg(&policy)?;
            let env_spec = trained_in.unwrap_or_else(EnvSpec::shipped);
            let kind = BackendKind::parse_compiled(&backend)?;
            let report: RolloutReport = with_backend!(kind, &scene, |b| rollout_report(
                b, &scene, &env_spec, &mut p, &policy, seed, rl_steps
            ))?;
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
                    s.termination.as_deref().unwrap_or(if s.truncated {
                        "time limit"
                    } else {
                        "running"
                    })
                );
            }
        }
        Command::Report {
            backends,
            policies,
            episodes,
            rl_steps,
            threads,
            out,
            trot_only,
            json,
        } => {
            let kinds = BackendKind::parse_list(&backends)?;
            if kinds.is_empty() {
                return Err(BenchError::NotCompiled {
                    name: "rapier".into(),
                    compiled: vec![],
                });
            }
            if trot_only {
                let rl_steps = u64::from(rl_steps.unwrap_or(200));
                if episodes > 1 {
                    let rows = rat_bench::report::trot_stats(&kinds, episodes, rl_steps)?;
                    if json {
                        print_json(&rows);
                    } else {
                        print!("{}", rat_bench::report::stats_table(&rows));
                    }
                } else {
                    let rows = rat_bench::report::trot_table(&kinds, rl_steps)?;
                    if json {
                        print_json(&rows);
                    } else {
                        print!("{}", rat_bench::report::markdown_table(&rows));
                    }
                }
                return Ok(());
            }
            if policies != Path::new("models/policies") && !policies.is_dir() {
                return Err(BenchError::Argument {
                    arg: "--policies",
                    message: format!("{} is not a directory", policies.display()),
                });
            }
            let job = rat_bench::report::main_job(&rat_bench::report::MainJobConfig {
                backends: kinds,
                policies,
                episodes,
                rl_steps,
                threads,
                out: out.clone(),
            })?;
            if json {
                print_json(&job);
            } else {
                print!("{}", rat_bench::report::main_job_summary(&job));
                eprintln!(
                    "rat-bench: reports written to {}/conformance and {}/transfer",
                    out.display(),
                    out.display()
                );
            }
        }
        Command::Train {
            backend,
            terrain,
            rl_steps,
            seed,
            envs,
            out,
            action_space,
            config,
            randomization,
            resume,
            checkpoint_every,
            max_updates,
            json,
        } => {
            let scene = Scene::shipped(&terrain)?;
            let mut env_spec = EnvSpec::shipped();
            env_spec.action_space = action_space;
            let mut config = match &config {
                Some(path) => PpoConfig::load(path)?,
                None => PpoConfig::shipped(),
            };
            if let Some(path) = &randomization {
                config.randomization = rat_bench::train::load_randomization(path)?;
            }
            if envs == 0 {
                return Err(BenchError::Argument {
                    arg: "--envs",
                    message: "must be at least 1".into(),
                });
            }
            let setup = TrainSetup {
                scene,
                env_spec,
                config,
                seed,
                num_envs: envs,
            };
            let opts = TrainOptions {
                rl_steps,
                out,
                resume,
                checkpoint_every,
                max_updates,
                progress: true,
            };
            let kind = BackendKind::parse_compiled(&backend)?;
            let summary: TrainSummary =
                with_backend_factory!(kind, |factory| rat_bench::train::train(
                    setup, factory, &opts
                ))?;
            if json {
                print_json(&summary);
            } else {
                println!(
                    "{} on {} ({}): {} RL steps, {} physics steps in {:.1} s ({:.0} RL steps/s, {:.0} physics steps/s), mean return {}, peak memory {} MB; policy in {}",
                    summary.backend,
                    summary.terrain,
                    summary.action_space,
                    summary.rl_steps,
                    summary.physics_steps,
                    summary.wall_seconds,
                    summary.rl_steps_per_second,
                    summary.physics_steps_per_second,
                    summary
                        .final_mean_return
                        .map(|r| format!("{r:.3}"))
                        .unwrap_or_else(|| "-".into()),
                    summary
                        .peak_rss_mb
                        .map(|m| format!("{m:.0}"))
                        .unwrap_or_else(|| "?".into()),
                    summary.files.policy.display()
                );
            }
        }
        Command::Transfer {
            policies,
            backends,
            terrains,
            episodes,
            no_trot,
            threads,
            out,
            json,
        } => {
            let backends = BackendKind::parse_list(&backends)?;
            let terrains = rat_bench::transfer::parse_terrains(&terrains)?;
            let mut sources = vec![];
            if !no_trot {
                sources.push(rat_bench::transfer::PolicySource::trot());
            }
            if policies.is_dir() {
                sources.extend(rat_bench::transfer::discover_policies(&policies)?);
            } else if policies != Path::new("models/policies") {
                return Err(BenchError::Argument {
                    arg: "--policies",
                    message: format!("{} is not a directory", policies.display()),
                });
            }
            let cfg = rat_bench::transfer::TransferConfig {
                policies: sources,
                backends,
                terrains,
                episodes,
                rl_steps: None,
                threads,
            };
            let (report, records, keys) = rat_bench::transfer::evaluate(&cfg)?;
            rat_bench::transfer::write(&out, &report, &cfg, &records, &keys)?;
            if json {
                print_json(&report);
            } else {
                print!("{}", rat_bench::transfer::markdown(&report));
                eprintln!("rat-bench: transfer report written to {}", out.display());
            }
        }
        Command::Conformance {
            backends,
            out,
            json,
        } => {
            let kinds = BackendKind::parse_list(&backends)?;
            let report = rat_bench::conformance::run(&kinds)?;
            rat_bench::conformance::write(&out, &report)?;
            if json {
                print_json(&report);
            } else {
                print!("{}", rat_bench::conformance::markdown(&report));
                eprintln!("rat-bench: conformance report written to {}", out.display());
            }
        }
        Command::BenchStep {
            backend,
            terrain,
            steps,
            json,
        } => {
            let kind = BackendKind::parse_compiled(&backend)?;
            let scene = Scene::shipped(&terrain)?;
            let env_spec = EnvSpec::shipped();
            let report: StepBenchReport =
                with_backend!(kind, &scene, |b| bench_step(b, &scene, &env_spec, steps))?;
            if json {
                print_json(&report);
            } else {
                println!(
                    "{} on {}: raw {:.0} steps/s, env {:.0} steps/s, overhead {:.2} %",
                    report.backend,
                    report.terrain,
                    report.raw_steps_per_second,
                    report.env_steps_per_second,
                    report.overhead_percent
                );
            }
        }
        #[cfg(feature = "mujoco")]
        Command::ExportModels { dir } => {
            let dir = dir.unwrap_or_else(rat_mujoco::export::default_dir);
            for path in rat_mujoco::export::write_shipped(&dir)? {
                println!("{}", path.display());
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
