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
    /// The main job: the open-loop trot on every terrain and every compiled backend, as a table.
    Report {
        /// Backends to run (comma-separated, or `all` for every compiled one).
        #[arg(long, default_value = "all")]
        backends: String,
        /// RL steps per episode.
        #[arg(long, default_value_t = 200)]
        rl_steps: u64,
        /// Episodes per backend and terrain; above 1, seeds 0..N start with the evaluation noise.
        #[arg(long, default_value_t = 1)]
        episodes: usize,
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
        /// PPO configuration file (default: the shipped models/ppo.toml, without its
        /// `network.initial_action` for `--action-space joint`).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Continue the run in --out from its checkpoint (same backend, terrain, seed, envs, config).
        #[arg(long)]
        resume: bool,
        /// Write the checkpoint and the other files every N updates (and at the end).
        #[arg(long, default_value_t = 1)]
        checkpoint_every: u64,
        /// Stop after N updates of this session (resume later with --resume).
        #[arg(long)]
        max_updates: Option<u64>,
        /// Also save the policy as snapshots/policy-<rl_steps>.json at every multiple of N RL steps
        /// (the first update reaching it), for `rat-bench evaluate DIR`.
        #[arg(long)]
        snapshot_every: Option<u64>,
        /// Print one JSON summary on stdout (the progress bar stays on stderr).
        #[arg(long)]
        json: bool,
    },
    /// Evaluate policies deterministically over seeds 0..N with the evaluation start noise: pass
    /// and fall rates, distance, return, and the obstacle crossing time (planks, logs).
    Evaluate {
        /// Physics backend.
        #[arg(long, default_value = "mujoco")]
        backend: String,
        /// Terrain.
        #[arg(long)]
        terrain: String,
        /// Episodes per policy (seeds F..F+N, F being --first-seed).
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// The first reset seed.
        #[arg(long, default_value_t = 0)]
        first_seed: u64,
        /// RL steps per episode (default: the policy's env spec, 200).
        #[arg(long)]
        rl_steps: Option<u32>,
        /// Worker threads.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Print JSON (with every episode) instead of the table.
        #[arg(long)]
        json: bool,
        /// `trot`, policy files, or training directories (their snapshots and final policy).
        #[arg(required = true)]
        policies: Vec<String>,
    },
    /// Trace one episode of each policy and draw the foot end points in the world and hip frames
    /// with the terrain profile (the paper's Fig. 9 and 10).
    Gait {
        /// Physics backend.
        #[arg(long, default_value = "mujoco")]
        backend: String,
        /// Terrain.
        #[arg(long, default_value = "planks")]
        terrain: String,
        /// Reset seed (with the evaluation start noise).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// `LABEL=POLICY` pairs, POLICY being `trot` or a policy file.
        #[arg(required = true)]
        policies: Vec<String>,
    },
    /// Aggregate training runs over seeds into one SVG chart (mean +- std per series) and print the
    /// convergence table (steps to reach a fraction of the final value).
    Curves {
        /// A series: `LABEL=DIR[,DIR...]`, one training directory per seed (repeatable).
        #[arg(long = "series", required = true)]
        series: Vec<String>,
        /// The step column of progress.csv (`rl_steps`, `physics_steps`, `wall_seconds`).
        #[arg(long, default_value = "rl_steps")]
        x: String,
        /// The metric column (`mean_return`, `mean_distance_m`, `pass_rate`, ...).
        #[arg(long, default_value = "mean_return")]
        y: String,
        /// Chart title.
        #[arg(long, default_value = "Training curves")]
        title: String,
        /// Y axis label (default: the column name).
        #[arg(long)]
        y_label: Option<String>,
        /// Fraction of the final value for the convergence table.
        #[arg(long, default_value_t = 0.9)]
        fraction: f64,
        /// Also report the steps at which each series first reaches this absolute value.
        #[arg(long)]
        target: Option<f64>,
        /// Output SVG.
        #[arg(long)]
        out: PathBuf,
        /// Print the convergence figures as JSON instead of a table.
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
            rl_steps,
            episodes,
            json,
        } => {
            let kinds = BackendKind::parse_list(&backends)?;
            if kinds.is_empty() {
                return Err(BenchError::NotCompiled {
                    name: "rapier".into(),
                    compiled: vec![],
                });
            }
            if episodes > 1 {
                let rows = rat_bench::report::trot_stats(&kinds, episodes, rl_steps)?;
                if json {
                    print_json(&rows);
                } else {
                    print!("{}", rat_bench::report::stats_table(&rows));
                }
                return Ok(());
            }
            let rows = rat_bench::report::trot_table(&kinds, rl_steps)?;
            if json {
                print_json(&rows);
            } else {
                print!("{}", rat_bench::report::markdown_table(&rows));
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
            resume,
            checkpoint_every,
            max_updates,
            snapshot_every,
            json,
        } => {
            let scene = Scene::shipped(&terrain)?;
            let mut env_spec = EnvSpec::shipped();
            env_spec.action_space = action_space;
            let config = match &config {
                Some(path) => PpoConfig::load(path)?,
                // The shipped initial action (a = 1, the trot) is a hierarchical-space setting; the
                // joint-space policy starts at network output 0 (SB3's convention).
                None => PpoConfig::shipped().for_action_space(action_space),
            };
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
                snapshot_every,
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
        Command::Evaluate {
            backend,
            terrain,
            episodes,
            first_seed,
            rl_steps,
            threads,
            json,
            policies,
        } => {
            if episodes == 0 {
                return Err(BenchError::Argument {
                    arg: "--episodes",
                    message: "must be at least 1".into(),
                });
            }
            let list = rat_bench::evaluate::expand_policies(&policies)?;
            let cfg = rat_bench::evaluate::EvalConfig {
                backend: BackendKind::parse_compiled(&backend)?,
                terrain,
                episodes,
                first_seed,
                rl_steps,
                threads,
            };
            let rows = rat_bench::evaluate::evaluate(&list, &cfg)?;
            if json {
                print_json(&rows);
            } else {
                print!("{}", rat_bench::evaluate::markdown(&rows));
            }
        }
        Command::Gait {
            backend,
            terrain,
            seed,
            out,
            policies,
        } => {
            let kind = BackendKind::parse_compiled(&backend)?;
            let mut traces = vec![];
            for p in &policies {
                let (label, path) = p.split_once('=').ok_or_else(|| BenchError::Argument {
                    arg: "POLICIES",
                    message: format!("`{p}`: expected LABEL=POLICY"),
                })?;
                let policy = rat_bench::evaluate::expand_policies(&[path.to_string()])?
                    .pop()
                    .ok_or_else(|| BenchError::UnknownPolicy(path.to_string()))?;
                traces.push(rat_bench::gait::trace_policy(
                    kind, &terrain, &policy, label, seed,
                )?);
            }
            for f in rat_bench::gait::write_figures(&out, &terrain, &traces)? {
                println!("{}", f.display());
            }
            for t in &traces {
                let e = &t.episode;
                println!(
                    "{}: distance {:.3} m, passed {}, fell {}, crossing {}",
                    t.label,
                    e.distance_m,
                    e.passed,
                    e.fell,
                    e.crossing
                        .map(|c| format!(
                            "first touch {:.2} s, last touch {:.2} s, crossing {}",
                            c.first_touch_s,
                            c.last_touch_s,
                            c.crossing_s
                                .map(|x| format!("{x:.2} s"))
                                .unwrap_or_else(|| "-".into())
                        ))
                        .unwrap_or_else(|| "-".into())
                );
            }
        }
        Command::Curves {
            series,
            x,
            y,
            title,
            y_label,
            fraction,
            target,
            out,
            json,
        } => {
            if !(fraction > 0.0 && fraction <= 1.0) {
                return Err(BenchError::Argument {
                    arg: "--fraction",
                    message: format!("{fraction} is not in (0, 1]"),
                });
            }
            let parsed = series
                .iter()
                .map(|s| rat_bench::curves::parse_series_arg(s))
                .collect::<Result<Vec<_>, _>>()?;
            let aggs = rat_bench::curves::load_series(&parsed, &x, &y)?;
            let x_label = x.replace('_', " ");
            rat_bench::curves::write_chart(
                &out,
                &title,
                &x_label,
                y_label.as_deref().unwrap_or(&y),
                &aggs,
            )?;
            let conv: Vec<_> = aggs
                .iter()
                .map(|a| rat_bench::curves::convergence(a, fraction, target))
                .collect();
            if json {
                print_json(&conv);
            } else {
                print!("{}", rat_bench::curves::markdown(&conv, &x_label));
            }
            eprintln!("rat-bench: chart written to {}", out.display());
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
