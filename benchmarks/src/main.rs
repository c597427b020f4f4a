//! `rat-bench`: rollouts, step benchmarks, training and reports for the rat robot on every engine.
//! Parses the command line and dispatches to [`rat_bench::cli`].

use clap::{Parser, Subcommand};
use rat_bench::BenchError;
use rat_bench::cli::{
    attribute, bench_step, conformance, curves, evaluate, gait, open_loop, replay, report, rollout,
    train, transfer,
};
use rat_bench::error::ExitStatus;
use std::io::Write;
use std::process::ExitCode;

/// The exit-code table of `--help` (the same as `ExitStatus::help()`; a test checks it).
const EXIT_CODES: &str = "Exit codes:
  0  success
  2  bad command line (option, engine, value out of range)
  3  bad input file (spec, PPO/randomisation config, policy, checkpoint)
  4  engine unavailable (not compiled in, or its library missing)
  5  run failed (divergence, dead worker)
  6  output not writable (stdout/stderr, --out full or locked)
  7  interrupted by SIGINT/SIGTERM (train: final checkpoint written, --resume continues)
";

#[derive(Parser)]
#[command(
    name = "rat-bench",
    version,
    about = "Rat-robot locomotion across physics engines",
    after_help = EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Rollout(rollout::RolloutArgs),
    Report(report::ReportArgs),
    Train(train::TrainArgs),
    Evaluate(evaluate::EvaluateArgs),
    Gait(gait::GaitArgs),
    OpenLoop(open_loop::OpenLoopArgs),
    Replay(replay::ReplayArgs),
    Curves(curves::CurvesArgs),
    Transfer(transfer::TransferArgs),
    Attribute(attribute::AttributeArgs),
    Conformance(conformance::ConformanceArgs),
    BenchStep(bench_step::BenchStepArgs),
    /// Write the generated MJCF of every shipped terrain (default: models/generated/mujoco/), for
    /// MuJoCo's own viewer and Python bindings.
    #[cfg(feature = "mujoco")]
    ExportModels {
        /// Output directory.
        #[arg(long)]
        dir: Option<std::path::PathBuf>,
    },
}

fn run(command: Command) -> Result<(), BenchError> {
    match command {
        Command::Rollout(a) => rollout::run(a),
        Command::Report(a) => report::run(a),
        Command::Train(a) => train::run(a),
        Command::Evaluate(a) => evaluate::run(a),
        Command::Gait(a) => gait::run(a),
        Command::OpenLoop(a) => open_loop::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Curves(a) => curves::run(a),
        Command::Transfer(a) => transfer::run(a),
        Command::Attribute(a) => attribute::run(a),
        Command::Conformance(a) => conformance::run(a),
        Command::BenchStep(a) => bench_step::run(a),
        #[cfg(feature = "mujoco")]
        Command::ExportModels { dir } => {
            let dir = dir.unwrap_or_else(rat_mujoco::export::default_dir);
            let written = rat_mujoco::export::write_shipped(&dir).map_err(|e| match e {
                rat_mujoco::export::ExportError::Spec(e) => BenchError::Spec(e),
                rat_mujoco::export::ExportError::Model(e) => BenchError::Backend(e),
                rat_mujoco::export::ExportError::Io { path, source } => {
                    BenchError::Io { path, source }
                }
            })?;
            for path in written {
                rat_bench::output::outln(&path.display().to_string())?;
            }
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    // `rat-bench __rat-pybullet-worker` is a PyBullet worker process (see rat_pybullet::worker);
    // otherwise this marks rat-bench as the worker host for PyBullet's worker placement.
    #[cfg(feature = "pybullet")]
    rat_pybullet::worker::serve_if_requested();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version go to stdout with status 0, usage errors to stderr with 2; a
            // failed write of either is an output failure.
            let code = if e.use_stderr() {
                ExitStatus::Usage
            } else {
                ExitStatus::Success
            };
            return match e.print() {
                Ok(()) => ExitCode::from(code.code()),
                Err(_) => ExitCode::from(ExitStatus::Output.code()),
            };
        }
    };
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Nothing is left to report a failed write of the message to: the exit code says it.
            let _ = writeln!(std::io::stderr().lock(), "rat-bench: error: {e}");
            ExitCode::from(e.status().code())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::Parser;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    #[test]
    fn the_help_lists_every_exit_code() {
        assert_eq!(super::EXIT_CODES, rat_bench::error::ExitStatus::help());
    }

    /// Words of a command line: the subcommands, their options, and hostile values.
    const WORDS: &[&str] = &[
        "rollout",
        "report",
        "train",
        "evaluate",
        "gait",
        "curves",
        "transfer",
        "attribute",
        "--from",
        "--to",
        "--factors",
        "conformance",
        "bench-step",
        "--backend",
        "--backends",
        "--terrain",
        "--terrains",
        "--rl-steps",
        "--seed",
        "--envs",
        "--out",
        "--config",
        "--randomization",
        "--resume",
        "--policy",
        "--policies",
        "--episodes",
        "--threads",
        "--json",
        "--env",
        "--robot",
        "--steps",
        "--action-space",
        "--max-updates",
        "--checkpoint-every",
        "--snapshot-every",
        "--help",
        "--version",
        "-h",
        "--",
        "-",
        "rapier",
        "mujoco",
        "all",
        "flat",
        "trot",
        "joint",
        "0",
        "-1",
        "1",
        "4294967295",
        "18446744073709551616",
        "1e308",
        "nan",
        "",
        " ",
        "\u{0}",
        "é",
        "../..",
        "/dev/null",
        "--rl-steps=",
        "--seed=-0",
    ];

    #[test]
    fn argument_parsing_never_panics() {
        let strategy = prop::collection::vec(prop::sample::select(WORDS.to_vec()), 0..10);
        TestRunner::new_with_rng(
            Config {
                cases: 2000,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::from_seed(RngAlgorithm::ChaCha, &[21; 32]),
        )
        .run(&strategy, |words| {
            let argv = std::iter::once("rat-bench").chain(words.iter().copied());
            // An error (usage, help, version) is fine; a panic is not.
            let _ = Cli::try_parse_from(argv);
            Ok(())
        })
        .unwrap();
    }
}
