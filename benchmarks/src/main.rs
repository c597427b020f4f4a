//! `rat-bench`: rollouts, step benchmarks, training and reports for the rat robot on every engine.
//! Parses the command line and dispatches to [`rat_bench::cli`].

use clap::{Parser, Subcommand};
use rat_bench::BenchError;
use rat_bench::cli::{
    bench_step, conformance, curves, evaluate, gait, replay, report, rollout, train, transfer,
};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "rat-bench",
    version,
    about = "Rat-robot locomotion across physics engines",
    after_help = "Exit codes: 0 success, 2 usage, 3 spec/config/policy/checkpoint/file, 4 engine \
                  unavailable (not compiled in, or its library missing), 5 runtime failure."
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
    Replay(replay::ReplayArgs),
    Curves(curves::CurvesArgs),
    Transfer(transfer::TransferArgs),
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
        Command::Replay(a) => replay::run(a),
        Command::Curves(a) => curves::run(a),
        Command::Transfer(a) => transfer::run(a),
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
                println!("{}", path.display());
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
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rat-bench: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
