//! Errors of the CLI, each with an exit code a script can act on ([`ExitStatus`]).

use rat_core::error::{BackendError, RegistryError, SpecError};
use rat_core::io::WriteError;
use rat_eval::EvalError;
use rat_policies::error::{CheckpointError, ConfigError, TrainError};
use std::path::PathBuf;
use thiserror::Error;

/// The exit codes of `rat-bench`, one per class of failure (listed by `rat-bench --help`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ExitStatus {
    /// The command did what it was asked.
    Success = 0,
    /// A bad command line: an unknown option or engine, a value out of range, `--resume` without
    /// a run, a run that exists without `--resume`.
    Usage = 2,
    /// A bad input file: a spec, PPO or randomisation config, policy file or checkpoint that is
    /// unreadable, malformed, out of range or from another run.
    Input = 3,
    /// An engine that is not compiled into this build, or whose library is missing.
    EngineUnavailable = 4,
    /// The run failed: a simulation or the training diverged, a worker died.
    Runtime = 5,
    /// An output could not be written: stdout or stderr, `--out` (unwritable, full, or locked by
    /// another running `rat-bench`), a report or checkpoint file.
    Output = 6,
    /// Interrupted by SIGINT or SIGTERM; `train` wrote a final checkpoint first (continue with
    /// `--resume`).
    Interrupted = 7,
}

impl ExitStatus {
    /// Every status, in code order.
    pub const ALL: [ExitStatus; 7] = [
        ExitStatus::Success,
        ExitStatus::Usage,
        ExitStatus::Input,
        ExitStatus::EngineUnavailable,
        ExitStatus::Runtime,
        ExitStatus::Output,
        ExitStatus::Interrupted,
    ];

    /// The process exit code.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// A few words for `--help`.
    pub fn meaning(self) -> &'static str {
        match self {
            ExitStatus::Success => "success",
            ExitStatus::Usage => "bad command line (option, engine, value out of range)",
            ExitStatus::Input => {
                "bad input file (spec, PPO/randomisation config, policy, checkpoint)"
            }
            ExitStatus::EngineUnavailable => {
                "engine unavailable (not compiled in, or its library missing)"
            }
            ExitStatus::Runtime => "run failed (divergence, dead worker)",
            ExitStatus::Output => "output not writable (stdout/stderr, --out full or locked)",
            ExitStatus::Interrupted => {
                "interrupted by SIGINT/SIGTERM (train: final checkpoint written, --resume continues)"
            }
        }
    }

    /// The exit-code table of `--help`.
    pub fn help() -> String {
        let mut s = String::from("Exit codes:\n");
        for e in Self::ALL {
            s.push_str(&format!("  {}  {}\n", e.code(), e.meaning()));
        }
        s
    }
}

/// A CLI failure.
#[derive(Debug, Error)]
pub enum BenchError {
    /// An evaluation or report failed (engine, env, policy, files).
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// An engine that is unknown or not compiled into this build.
    #[error(transparent)]
    Registry(#[from] RegistryError),
    /// A spec or configuration problem.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A spec file given on the command line (`--robot`, `--env`, `--terrain`) is invalid.
    #[error("{path}: {source}", path = path.display())]
    SpecFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the field.
        #[source]
        source: SpecError,
    },
    /// A PPO configuration file given on the command line (`--config`) has a field out of range.
    #[error("{path}: {source}", path = path.display())]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the field, the value and the range.
        #[source]
        source: ConfigError,
    },
    /// The backend failed.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// Bad command-line value.
    #[error("invalid argument {arg}: {message}")]
    Argument {
        /// Which argument.
        arg: &'static str,
        /// What is wrong.
        message: String,
    },
    /// File I/O.
    #[error("{path}: {source}", path = path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The PPO configuration file is unreadable or invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A checkpoint or policy file is unreadable, corrupt, or belongs to another run.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Training failed.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// `train` without `--resume` into a directory that already holds a run.
    #[error(
        "{dir} already holds a training run ({checkpoint} exists): pass --resume to continue it, or choose another --out",
        dir = dir.display(),
        checkpoint = checkpoint.display()
    )]
    RunExists {
        /// The output directory.
        dir: PathBuf,
        /// Its checkpoint.
        checkpoint: PathBuf,
    },
    /// Writing to stdout or stderr failed (a closed pipe, a full disk).
    #[error("cannot write to {stream}: {source}")]
    Output {
        /// `"stdout"` or `"stderr"`.
        stream: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The output directory cannot be created or written.
    #[error("--out {path} is not writable: {source}", path = path.display())]
    OutDir {
        /// The directory.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Another running `rat-bench` holds the output directory.
    #[error(
        "--out {dir} is in use by rat-bench process {pid} (lock file {lock}); wait for it or choose another --out",
        dir = dir.display(),
        lock = lock.display()
    )]
    OutLocked {
        /// The directory.
        dir: PathBuf,
        /// The lock file.
        lock: PathBuf,
        /// The process holding it.
        pid: u32,
    },
    /// SIGINT or SIGTERM stopped the command (training wrote a final checkpoint first).
    #[error("interrupted by {signal}: {what}")]
    Interrupted {
        /// `"SIGINT"` or `"SIGTERM"`.
        signal: &'static str,
        /// What was saved, and how to continue.
        what: String,
    },
    /// The MuJoCo library this build links (`libmujoco.so.3.17.0`) cannot be loaded, so the
    /// MuJoCo engine cannot run (see [`crate::engines`]).
    #[error(
        "the MuJoCo engine needs {library}, which cannot be loaded ({reason}); install it with: scripts/setup-venv.sh",
        library = library.display()
    )]
    MujocoLibrary {
        /// Where the executables look for the library (their RUNPATH and the library's soname).
        library: PathBuf,
        /// The dynamic loader's message.
        reason: String,
    },
    /// `rat-bench`'s sibling executable `rat-bench-mujoco`, which runs the MuJoCo engine, cannot
    /// be started (see [`crate::engines`]).
    #[error(
        "the MuJoCo engine runs in {path}, which cannot be started ({source}); build it with `cargo build --release -p rat-bench --features mujoco` after scripts/setup-venv.sh",
        path = path.display()
    )]
    MujocoExecutable {
        /// The sibling executable.
        path: PathBuf,
        /// The OS error of `exec`.
        #[source]
        source: std::io::Error,
    },
    /// `train --resume` into a directory without a checkpoint.
    #[error(
        "nothing to resume: {checkpoint} does not exist; run without --resume to start training in {dir}",
        dir = dir.display(),
        checkpoint = checkpoint.display()
    )]
    NothingToResume {
        /// The output directory.
        dir: PathBuf,
        /// The missing checkpoint.
        checkpoint: PathBuf,
    },
}

fn unavailable(b: &BackendError) -> bool {
    matches!(
        b,
        BackendError::MissingDependency { .. } | BackendError::VersionMismatch { .. }
    )
}

fn registry_code(r: &RegistryError) -> i32 {
    match r {
        RegistryError::Unknown { .. } | RegistryError::Repeated { .. } | RegistryError::Empty => 2,
        RegistryError::NotCompiled { .. } => 4,
        RegistryError::Duplicate { .. } => 5,
        RegistryError::Backend(b) if unavailable(b) => 4,
        RegistryError::Backend(_) => 5,
    }
}

fn eval_code(e: &EvalError) -> i32 {
    match e {
        EvalError::Episode { source, .. } => eval_code(source),
        EvalError::Config { .. } => 2,
        EvalError::Registry(r) => registry_code(r),
        EvalError::Write(_) => 6,
        EvalError::Spec(_)
        | EvalError::Checkpoint(_)
        | EvalError::Io { .. }
        | EvalError::UnknownPolicy { .. }
        | EvalError::EmptyRunDirectory { .. }
        | EvalError::Csv { .. }
        | EvalError::Reference { .. }
        | EvalError::Plot { .. } => 3,
        e if e.is_engine_unavailable() => 4,
        _ => 5,
    }
}

impl BenchError {
    /// The class of the failure ([`ExitStatus`]).
    pub fn status(&self) -> ExitStatus {
        match self.exit_code() {
            2 => ExitStatus::Usage,
            3 => ExitStatus::Input,
            4 => ExitStatus::EngineUnavailable,
            6 => ExitStatus::Output,
            7 => ExitStatus::Interrupted,
            _ => ExitStatus::Runtime,
        }
    }

    /// Process exit code ([`ExitStatus`]): 2 usage, 3 bad input file, 4 engine unavailable
    /// (not compiled in, or its library missing), 5 runtime failure, 6 output not writable,
    /// 7 interrupted.
    pub fn exit_code(&self) -> i32 {
        match self {
            BenchError::Output { .. }
            | BenchError::OutDir { .. }
            | BenchError::OutLocked { .. }
            | BenchError::Write(_) => 6,
            BenchError::Interrupted { .. } => 7,
            BenchError::MujocoLibrary { .. } | BenchError::MujocoExecutable { .. } => 4,
            BenchError::Argument { .. }
            | BenchError::RunExists { .. }
            | BenchError::NothingToResume { .. } => 2,
            BenchError::Registry(r) => registry_code(r),
            BenchError::Config(_)
            | BenchError::ConfigFile { .. }
            | BenchError::Checkpoint(_)
            | BenchError::Spec(_)
            | BenchError::SpecFile { .. }
            | BenchError::Io { .. } => 3,
            BenchError::Train(t) => match t {
                TrainError::Config(_)
                | TrainError::Spec(_)
                | TrainError::Network(_)
                | TrainError::Checkpoint(_) => 3,
                TrainError::Backend { source, .. } if unavailable(source) => 4,
                _ => 5,
            },
            BenchError::Backend(b) if unavailable(b) => 4,
            BenchError::Backend(_) => 5,
            BenchError::Eval(e) => eval_code(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_kind_of_failure() {
        let registry = rat_eval::registry::builtin();
        let unknown = BenchError::from(registry.parse("bullet").unwrap_err());
        assert_eq!(unknown.exit_code(), 2);
        let missing = BenchError::Backend(BackendError::MissingDependency {
            backend: "pybullet".into(),
            what: "pybullet".into(),
            install: "scripts/setup-venv.sh".into(),
        });
        assert_eq!(missing.exit_code(), 4);
        let codes: Vec<u8> = ExitStatus::ALL.iter().map(|s| s.code()).collect();
        assert_eq!(codes, [0, 2, 3, 4, 5, 6, 7]);
        let help = ExitStatus::help();
        for s in ExitStatus::ALL {
            assert!(help.contains(&format!("  {}  {}", s.code(), s.meaning())));
        }
        let e = BenchError::Output {
            stream: "stdout",
            source: std::io::Error::from_raw_os_error(28),
        };
        assert_eq!((e.exit_code(), e.status()), (6, ExitStatus::Output));
        let e = BenchError::Eval(EvalError::UnknownPolicy { name: "x".into() });
        assert_eq!(e.exit_code(), 3);
        let e = BenchError::Eval(EvalError::Config {
            field: "episodes",
            value: "0".into(),
            reason: "at least one",
        });
        assert_eq!(e.exit_code(), 2);
    }
}
