//! The `rat-bench` command line: parsing, the hand-over of MuJoCo's commands to
//! `rat-bench-mujoco` ([`crate::engines`]) and the dispatch to [`crate::cli`]. Both executables'
//! `main` is [`main`].

use crate::BenchError;
use crate::cli::{
    EngineArgs, attribute, bench_step, conformance, curves, evaluate, gait, open_loop, replay,
    report, rollout, train, transfer,
};
use crate::engines::MujocoPlacement;
use crate::error::ExitStatus;
use clap::{Parser, Subcommand};
use rat_core::engine::EngineId;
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

impl Command {
    /// Whether the command runs the MuJoCo engine: its engine arguments (with their defaults)
    /// name it, resolved as the command's own `run` resolves them. Arguments that do not resolve
    /// give `false`: the command then reports them itself.
    fn needs_mujoco(&self) -> bool {
        let registry = crate::engines::registry(1);
        let args: &dyn EngineArgs = match self {
            Command::Rollout(a) => a,
            Command::Report(a) => a,
            Command::Train(a) => a,
            Command::Evaluate(a) => a,
            Command::Gait(a) => a,
            Command::OpenLoop(a) => a,
            Command::Replay(a) => a,
            Command::Transfer(a) => a,
            Command::Attribute(a) => a,
            Command::Conformance(a) => a,
            Command::BenchStep(a) => a,
            Command::Curves(_) => return false,
            #[cfg(feature = "mujoco")]
            Command::ExportModels { .. } => return true,
        };
        args.engines(&registry)
            .is_ok_and(|engines| engines.contains(&EngineId::Mujoco))
    }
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
            for path in crate::engines::export_models(dir.as_deref())? {
                crate::output::outln(&path.display().to_string())?;
            }
            Ok(())
        }
    }
}

/// The `main` of `rat-bench` and `rat-bench-mujoco` (which calls
/// [`link_mujoco`](crate::engines::link_mujoco) first): serves a PyBullet worker if asked to,
/// parses the command line, hands a command that needs MuJoCo to `rat-bench-mujoco` when this
/// process does not link it, runs the command and prints its error with its exit code
/// ([`ExitStatus`]).
pub fn main() -> ExitCode {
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
    if crate::engines::placement() == MujocoPlacement::HandedOver && cli.command.needs_mujoco() {
        // Returns only when the hand-over failed.
        let e = crate::engines::hand_over_to_mujoco();
        let _ = writeln!(std::io::stderr().lock(), "rat-bench: error: {e}");
        return ExitCode::from(e.status().code());
    }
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
    fn commands_that_ask_for_mujoco_are_found_before_any_work() {
        let needs = |args: &[&str]| {
            let argv = std::iter::once("rat-bench").chain(args.iter().copied());
            Cli::try_parse_from(argv).unwrap().command.needs_mujoco()
        };
        let mujoco = cfg!(feature = "mujoco");
        // Defaults: rollout and bench-step run Rapier, gait and evaluate MuJoCo, the lists every
        // compiled-in engine.
        assert!(!needs(&["rollout"]));
        assert!(!needs(&["bench-step"]));
        assert_eq!(needs(&["gait", "--out", "g", "trot"]), mujoco);
        assert_eq!(needs(&["evaluate", "--terrain", "flat", "trot"]), mujoco);
        for list in ["transfer", "report", "conformance", "open-loop"] {
            assert_eq!(needs(&[list]), mujoco, "{list}");
        }
        assert_eq!(needs(&["replay", "--out", "r"]), mujoco);
        assert_eq!(needs(&["rollout", "--backend", "MuJoCo"]), mujoco);
        assert_eq!(needs(&["transfer", "--backends", "rapier,mujoco"]), mujoco);
        assert_eq!(needs(&["replay", "--out", "r", "--engines", "all"]), mujoco);
        assert_eq!(needs(&["open-loop", "--backends", "mujoco"]), mujoco);
        assert!(!needs(&["transfer", "--backends", "rapier"]));
        assert!(!needs(&["report", "--backends", "rapier"]));
        let attribute = ["attribute", "--policy", "trot", "--terrain", "flat"];
        assert_eq!(
            needs(&[&attribute[..], &["--from", "mujoco", "--to", "rapier"]].concat()),
            mujoco
        );
        assert_eq!(
            needs(&[&attribute[..], &["--from", "rapier", "--to", "mujoco"]].concat()),
            mujoco
        );
        assert!(!needs(
            &[&attribute[..], &["--from", "rapier", "--to", "rapier"]].concat()
        ));
        assert!(!needs(&[
            "gait",
            "--out",
            "g",
            "--backend",
            "rapier",
            "trot"
        ]));
        let train = [
            "train",
            "--backend",
            "rapier",
            "--terrain",
            "flat",
            "--rl-steps",
            "1",
        ];
        assert!(!needs(&[&train[..], &["--out", "x"]].concat()));
        // Arguments that do not resolve are reported by the command itself.
        assert!(!needs(&["rollout", "--backend", "bullet"]));
        assert!(!needs(&["transfer", "--backends", "mujoco,mujoco"]));
        assert!(!needs(&["curves", "--series", "a=b.csv", "--out", "c.svg"]));
        #[cfg(feature = "mujoco")]
        assert!(needs(&["export-models"]));
    }

    #[test]
    fn the_help_lists_every_exit_code() {
        assert_eq!(super::EXIT_CODES, crate::error::ExitStatus::help());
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
