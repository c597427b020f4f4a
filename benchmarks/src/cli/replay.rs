//! `rat-bench replay`: one policy's episode on several engines, recorded and written as a
//! self-contained 3D page (`replay.html`) with its recording (`replay.json`, format
//! `rat-replay/1`).

use super::{SpecArgs, print_json, rl_steps_u32, terrain};
use crate::error::BenchError;
use clap::Args;
use rat_core::engine::{EngineId, Registry};
use rat_core::error::RegistryError;
use rat_eval::EvalError;
use rat_eval::policy::PolicySource;
use rat_eval::replay::{self, DEFAULT_FRAME_RATE_HZ, ReplayConfig, page};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Record one episode of a policy on several engines and write a page that plays them in 3D
/// (side by side or overlaid), with plots synced to a time slider; it works offline from the file.
#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// `trot` (open-loop, a = 1) or the path of a policy file.
    #[arg(long, default_value = "trot")]
    pub policy: String,
    /// Terrain: a shipped one (flat, planks, uphill, logs, stairs) or a terrain file.
    #[arg(long, default_value = "flat")]
    pub terrain: String,
    /// Engines (comma-separated, or `all` for every compiled one), one run each.
    #[arg(long, default_value = "all")]
    pub engines: String,
    /// Reset seed (with the evaluation start noise).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// RL steps (time clusters) of the episode.
    #[arg(long, default_value_t = 200)]
    pub rl_steps: u64,
    /// Frame rate (Hz); frames are taken every round(1 / (fps * timestep)) physics steps.
    #[arg(long, default_value_t = DEFAULT_FRAME_RATE_HZ)]
    pub fps: f64,
    /// Output directory (replay.html, replay.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Print one JSON object (files, sizes, timings) instead of lines of text.
    #[arg(long)]
    pub json: bool,
    /// Robot and env spec files.
    #[command(flatten)]
    pub specs: SpecArgs,
}

impl super::EngineArgs for ReplayArgs {
    fn engines(&self, registry: &Registry) -> Result<Vec<EngineId>, RegistryError> {
        registry.parse_list(&self.engines)
    }
}

/// One engine's run in the JSON output.
#[derive(Debug, Serialize)]
pub struct ReplayRunReport {
    /// Engine.
    pub engine: String,
    /// Frames recorded.
    pub frames: usize,
    /// Forward distance of the episode (m).
    pub distance_m: f64,
    /// Crossed the finish line.
    pub passed: bool,
    /// How the episode ended.
    pub ended: String,
    /// Wall-clock time of the recorded rollout, settling included (s).
    pub rollout_seconds: f64,
    /// Thread CPU time of the recorded rollout (s).
    pub rollout_cpu_seconds: f64,
}

/// The JSON object `rat-bench replay --json` prints.
#[derive(Debug, Serialize)]
pub struct ReplayReport {
    /// The page.
    pub page: PathBuf,
    /// Its size (bytes).
    pub page_bytes: usize,
    /// The recording.
    pub recording: PathBuf,
    /// Its size (bytes).
    pub recording_bytes: usize,
    /// Recorded frame rate (Hz).
    pub frame_rate_hz: f64,
    /// One entry per engine.
    pub runs: Vec<ReplayRunReport>,
    /// Compiling the engines and recording the rollouts (s, wall clock).
    pub record_seconds: f64,
    /// Encoding and writing the two files (s, wall clock).
    pub write_seconds: f64,
    /// The whole command from parsing the specs to the written page (s, wall clock).
    pub total_seconds: f64,
    /// Thread CPU time of all rollouts (s; they run in parallel threads, one per engine).
    pub rollouts_cpu_seconds: f64,
}

fn policy(arg: &str) -> Result<PolicySource, BenchError> {
    match arg {
        "trot" => Ok(PolicySource::trot()),
        path if Path::new(path).is_file() => Ok(PolicySource::load(Path::new(path))?),
        other => Err(EvalError::UnknownPolicy {
            name: other.to_string(),
        }
        .into()),
    }
}

/// Runs the command.
///
/// # Errors
/// [`BenchError`] for bad arguments, specs or policies, an unavailable engine, a failed rollout
/// or an unwritable output.
pub fn run(a: ReplayArgs) -> Result<(), BenchError> {
    let t0 = Instant::now();
    let registry = crate::engines::registry(1);
    let engines = super::EngineArgs::engines(&a, &registry)?;
    let policy = policy(&a.policy)?;
    let specs = a.specs.load()?;
    let scene = specs.scene(&terrain(&a.terrain)?);
    specs.compile(scene.clone(), policy.env_spec(&specs.env))?;
    let _lock = crate::lock::OutLock::acquire(&a.out)?;
    let cfg = ReplayConfig {
        engines,
        seed: a.seed,
        rl_steps: Some(rl_steps_u32(a.rl_steps)?),
        frame_rate_hz: a.fps,
        ..ReplayConfig::new(scene, specs.env.clone(), policy)
    };
    let rec = replay::record(&registry, &cfg)?;
    let t1 = Instant::now();
    let written = page::write(&a.out, "replay", &rec)?;
    let t2 = Instant::now();
    let report = ReplayReport {
        page: written.page,
        page_bytes: written.page_bytes,
        recording: written.recording,
        recording_bytes: written.recording_bytes,
        frame_rate_hz: rec.frame_rate_hz,
        runs: rec
            .runs
            .iter()
            .map(|r| ReplayRunReport {
                engine: r.engine.to_string(),
                frames: r.frames(),
                distance_m: r.summary.distance_m,
                passed: r.summary.passed,
                ended: match &r.summary.termination {
                    Some(t) => t.to_string(),
                    None if r.summary.truncated => "time limit".into(),
                    None => "running".into(),
                },
                rollout_seconds: r.wall_seconds,
                rollout_cpu_seconds: r.cpu_seconds,
            })
            .collect(),
        record_seconds: (t1 - t0).as_secs_f64(),
        write_seconds: (t2 - t1).as_secs_f64(),
        total_seconds: (t2 - t0).as_secs_f64(),
        rollouts_cpu_seconds: rec.runs.iter().map(|r| r.cpu_seconds).sum(),
    };
    if a.json {
        print_json(&report)?;
    } else {
        for r in &report.runs {
            crate::output::outln(&format!(
                "{}: {} frames, {:.3} m, passed {}, {} ({:.2} s, {:.2} s CPU)",
                r.engine,
                r.frames,
                r.distance_m,
                r.passed,
                r.ended,
                r.rollout_seconds,
                r.rollout_cpu_seconds
            ))?;
        }
        crate::output::outln(&format!(
            "wrote {} ({:.2} MB) and {} ({:.2} MB) in {:.2} s",
            report.page.display(),
            report.page_bytes as f64 / 1e6,
            report.recording.display(),
            report.recording_bytes as f64 / 1e6,
            report.total_seconds
        ))?;
    }
    Ok(())
}
