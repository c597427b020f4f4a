//! The training driver of `rat-bench train`: PPO training on any backend, with a progress bar,
//! `progress.csv`, `curve.svg`, `policy.json`, checkpoints and a JSON summary.
//!
//! Everything is written into the output directory, each file atomically (temporary file, `fsync`,
//! rename), the checkpoint first:
//!
//! - `checkpoint.json`: the run's complete state (see [`rat_policies::checkpoint`]); `--resume`
//!   continues from it, bit-identically to an uninterrupted run;
//! - `policy.json`: the policy alone, for `rat-bench rollout --policy`;
//! - `progress.csv`: one row per update ([`ProgressRow::CSV_HEADER`]);
//! - `curve.svg`: mean episode return (± standard deviation over the last 100 episodes) against RL
//!   steps.
//!
//! Training runs whole updates of `n_steps * envs` RL steps until at least `--rl-steps` have been
//! collected (like SB3's `learn(total_timesteps)`), so the last update may overshoot.

use crate::error::BenchError;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rat_core::backend::PhysicsBackend;
use rat_core::engine::{Engine, EngineId};
use rat_core::io::atomic_write;
use rat_core::spec::ActionSpace;
use rat_eval::render::svg::write_curve_svg;
use rat_policies::checkpoint::Checkpoint;
use rat_policies::error::CheckpointError;
use rat_policies::trainer::{ProgressRow, TrainSetup, Trainer};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// How to run a training session.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// Train until at least this many RL steps in total (earlier sessions included).
    pub rl_steps: u64,
    /// Output directory.
    pub out: PathBuf,
    /// Continue the run saved in `out/checkpoint.json`.
    pub resume: bool,
    /// Write the checkpoint and the other files every this many updates (and at the end).
    pub checkpoint_every: u64,
    /// Stop after this many updates of this session even if `rl_steps` is not reached (the run can
    /// be resumed).
    pub max_updates: Option<u64>,
    /// Draw the progress bar on stderr (hidden anyway when stderr is not a terminal).
    pub progress: bool,
    /// Also save the policy as `snapshots/policy-<rl_steps>.json` after the first update that
    /// reaches each multiple of this many RL steps (`None`: no snapshots), for evaluating the run
    /// at its checkpoints (`rat-bench evaluate DIR`).
    pub snapshot_every: Option<u64>,
}

/// The files of a training directory.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TrainFiles {
    /// The checkpoint.
    pub checkpoint: PathBuf,
    /// The policy file.
    pub policy: PathBuf,
    /// The progress table.
    pub progress_csv: PathBuf,
    /// The training curve.
    pub curve_svg: PathBuf,
    /// The directory of policy snapshots (`--snapshot-every`).
    pub snapshots: PathBuf,
}

impl TrainFiles {
    /// The files in `dir`.
    pub fn in_dir(dir: &Path) -> TrainFiles {
        TrainFiles {
            checkpoint: dir.join("checkpoint.json"),
            policy: dir.join("policy.json"),
            progress_csv: dir.join("progress.csv"),
            curve_svg: dir.join("curve.svg"),
            snapshots: dir.join("snapshots"),
        }
    }

    /// The policy snapshot after `rl_steps` RL steps.
    pub fn snapshot(&self, rl_steps: u64) -> PathBuf {
        self.snapshots.join(format!("policy-{rl_steps:09}.json"))
    }
}

/// The JSON object `rat-bench train --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainSummary {
    /// Engine (by its backend's name).
    pub backend: EngineId,
    /// Terrain name.
    pub terrain: String,
    /// The action space (`hierarchical` or `joint`).
    pub action_space: ActionSpace,
    /// Run seed.
    pub seed: u64,
    /// Parallel environments.
    pub envs: usize,
    /// Whether this session resumed a checkpoint.
    pub resumed: bool,
    /// RL steps the session started from (0 for a fresh run).
    pub start_rl_steps: u64,
    /// RL steps in total.
    pub rl_steps: u64,
    /// Physics steps in total (settling after resets included).
    pub physics_steps: u64,
    /// PPO updates in total.
    pub updates: u64,
    /// Episodes finished in total.
    pub episodes: u64,
    /// Wall-clock time of this session (s).
    pub wall_seconds: f64,
    /// Wall-clock time of all sessions of the run (s).
    pub total_wall_seconds: f64,
    /// RL steps of this session per second of its wall-clock time.
    pub rl_steps_per_second: f64,
    /// Physics steps of this session per second of its wall-clock time.
    pub physics_steps_per_second: f64,
    /// Time this session spent collecting rollouts (s).
    pub collect_seconds: f64,
    /// Time this session spent in PPO updates (s).
    pub update_seconds: f64,
    /// Peak resident memory of the process (`VmHWM` of `/proc/self/status`, MB); `None` where
    /// unavailable.
    pub peak_rss_mb: Option<f64>,
    /// Mean return of the last (up to) 100 episodes at the end.
    pub final_mean_return: Option<f64>,
    /// Their standard deviation.
    pub final_std_return: Option<f64>,
    /// Their mean forward distance (m).
    pub final_mean_distance_m: Option<f64>,
    /// Fraction of them that crossed the finish line.
    pub final_pass_rate: Option<f64>,
    /// Mean standard deviation of the policy (normalised action space).
    pub policy_std: f64,
    /// Where everything was written.
    pub files: TrainFiles,
}

/// Peak resident set size of this process in MB (`VmHWM` in `/proc/self/status`).
pub fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// `progress.csv` for `rows`.
pub fn progress_csv(rows: &[ProgressRow]) -> String {
    let mut out = String::with_capacity(64 + rows.len() * 200);
    out.push_str(ProgressRow::CSV_HEADER);
    out.push('\n');
    for r in rows {
        out.push_str(&r.to_csv());
        out.push('\n');
    }
    out
}

fn write_outputs<B: PhysicsBackend + 'static>(
    trainer: &Trainer<B>,
    files: &TrainFiles,
) -> Result<(), BenchError> {
    trainer.checkpoint().save(&files.checkpoint)?;
    trainer.policy_file().save(&files.policy)?;
    atomic_write(
        &files.progress_csv,
        progress_csv(trainer.history()).as_bytes(),
    )?;
    let s = trainer.setup();
    let title = format!(
        "PPO, {} on {}, {} actions, seed {}, {} envs",
        trainer.backend_name(),
        s.scene.terrain.name,
        s.env_spec.action_space.name(),
        s.seed,
        s.num_envs
    );
    Ok(write_curve_svg(
        &files.curve_svg,
        trainer.history(),
        &title,
    )?)
}

/// Runs (or resumes) training of `setup` on `engine` as `opts` says.
///
/// # Errors
/// [`BenchError::RunExists`] when `opts.out` already holds a checkpoint and `resume` is off,
/// [`BenchError::NothingToResume`] when it holds none and `resume` is on,
/// [`BenchError::Checkpoint`] for a corrupt or mismatched checkpoint, [`BenchError::Train`] when
/// training fails, [`BenchError::Io`] / [`BenchError::Write`] / [`BenchError::Eval`] (the curve)
/// when the outputs cannot be written.
pub fn train<E: Engine>(
    setup: TrainSetup,
    engine: Arc<E>,
    opts: &TrainOptions,
) -> Result<TrainSummary, BenchError> {
    if opts.snapshot_every == Some(0) {
        return Err(BenchError::Argument {
            arg: "--snapshot-every",
            message: "must be at least 1".into(),
        });
    }
    if opts.checkpoint_every == 0 {
        return Err(BenchError::Argument {
            arg: "--checkpoint-every",
            message: "must be at least 1".into(),
        });
    }
    let files = TrainFiles::in_dir(&opts.out);
    let t0 = Instant::now();
    let mut trainer = if opts.resume {
        let ck = match Checkpoint::load(&files.checkpoint) {
            Err(CheckpointError::Io { source, .. })
                if source.kind() == std::io::ErrorKind::NotFound =>
            {
                return Err(BenchError::NothingToResume {
                    dir: opts.out.clone(),
                    checkpoint: files.checkpoint.clone(),
                });
            }
            other => other?,
        };
        Trainer::resume(ck, setup, engine)?
    } else {
        if files.checkpoint.exists() {
            return Err(BenchError::RunExists {
                dir: opts.out.clone(),
                checkpoint: files.checkpoint.clone(),
            });
        }
        std::fs::create_dir_all(&opts.out).map_err(|source| BenchError::Io {
            path: opts.out.clone(),
            source,
        })?;
        Trainer::new(setup, engine)?
    };
    let start = trainer.counters();
    // Wall-clock time of earlier sessions (the trainer started its clock just now).
    let earlier_wall = trainer.wall_seconds();
    let bar = if opts.progress {
        ProgressBar::with_draw_target(Some(opts.rl_steps), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} RL steps, ETA {eta}, {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_position(start.rl_steps.min(opts.rl_steps));
    bar.reset_eta();
    let (mut collect_seconds, mut update_seconds) = (0.0, 0.0);
    let mut session_updates = 0u64;
    let mut dirty = true;
    while trainer.counters().rl_steps < opts.rl_steps
        && opts.max_updates.is_none_or(|m| session_updates < m)
    {
        let row = trainer.iterate()?;
        collect_seconds += row.collect_seconds;
        update_seconds += row.update_seconds;
        let ret = row
            .mean_return
            .map(|r| format!("{r:.2}"))
            .unwrap_or_else(|| "-".into());
        session_updates += 1;
        dirty = true;
        let steps = trainer.counters().rl_steps;
        if let Some(every) = opts.snapshot_every {
            let before = steps - trainer.rl_steps_per_update();
            if steps / every > before / every {
                let path = files.snapshot(steps);
                if let Some(dir) = path.parent() {
                    std::fs::create_dir_all(dir).map_err(|source| BenchError::Io {
                        path: dir.to_path_buf(),
                        source,
                    })?;
                }
                trainer.policy_file().save(&path)?;
            }
        }
        let rate = (steps - start.rl_steps) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
        bar.set_position(steps.min(opts.rl_steps));
        bar.set_message(format!("{rate:.0} steps/s, mean return {ret}"));
        if session_updates.is_multiple_of(opts.checkpoint_every) {
            write_outputs(&trainer, &files)?;
            dirty = false;
        }
    }
    if dirty {
        write_outputs(&trainer, &files)?;
    }
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let end = trainer.counters();
    let last = trainer.history().last();
    let s = trainer.setup();
    Ok(TrainSummary {
        backend: EngineId::from_name(trainer.backend_name()),
        terrain: s.scene.terrain.name.clone(),
        action_space: s.env_spec.action_space,
        seed: s.seed,
        envs: s.num_envs,
        resumed: opts.resume,
        start_rl_steps: start.rl_steps,
        rl_steps: end.rl_steps,
        physics_steps: end.physics_steps,
        updates: end.updates,
        episodes: end.episodes,
        wall_seconds: wall,
        total_wall_seconds: earlier_wall + wall,
        rl_steps_per_second: (end.rl_steps - start.rl_steps) as f64 / wall.max(1e-9),
        physics_steps_per_second: (end.physics_steps - start.physics_steps) as f64 / wall.max(1e-9),
        collect_seconds,
        update_seconds,
        peak_rss_mb: peak_rss_mb(),
        final_mean_return: last.and_then(|r| r.mean_return),
        final_std_return: last.and_then(|r| r.std_return),
        final_mean_distance_m: last.and_then(|r| r.mean_distance_m),
        final_pass_rate: last.and_then(|r| r.pass_rate),
        policy_std: trainer.policy().mean_std(),
        files,
    })
}

/// Loads domain randomisation ranges from a TOML file (the fields of
/// [`DomainRandomization`](rat_core::randomization::DomainRandomization); a field left out perturbs
/// nothing) and checks them.
///
/// # Errors
/// [`BenchError::Io`] if the file cannot be read, [`BenchError::Argument`] if it is not valid TOML
/// for the ranges (unknown fields included), [`BenchError::Spec`] for an empty, negative or
/// non-finite range.
pub fn load_randomization(
    path: &Path,
) -> Result<rat_core::randomization::DomainRandomization, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|source| BenchError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let dr: rat_core::randomization::DomainRandomization =
        toml::from_str(&text).map_err(|e| BenchError::Argument {
            arg: "--randomization",
            message: format!("{}: {e}", path.display()),
        })?;
    dr.validate()?;
    Ok(dr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_randomization_file_loads_and_bad_files_are_typed_errors() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let dr = load_randomization(&root.join("models/randomization.toml")).unwrap();
        assert!(!dr.is_identity());
        assert!(dr.mass_scale.low < 1.0 && dr.mass_scale.high > 1.0);
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, "mass_scal = { low = 0.9, high = 1.1 }\n").unwrap();
        match load_randomization(&bad) {
            Err(BenchError::Argument { arg, message }) => {
                assert_eq!(arg, "--randomization");
                assert!(message.contains("mass_scal"), "{message}");
            }
            other => panic!("{other:?}"),
        }
        std::fs::write(&bad, "kp_scale = { low = 1.3, high = 0.7 }\n").unwrap();
        assert!(matches!(load_randomization(&bad), Err(BenchError::Spec(_))));
        assert!(matches!(
            load_randomization(&dir.path().join("missing.toml")),
            Err(BenchError::Io { .. })
        ));
    }
}
