//! Replays of a transfer report's notable cells: each policy's best and worst cell (by mean
//! distance) and every policy and terrain where two engines disagree on pass or fail (one passes
//! at least half of its episodes, the other less). A replay page holds every engine of the report
//! on one policy and terrain, so one page covers every notable cell of that pair.
//!
//! The seed replayed is the first where the disagreeing engines' episodes differ in passing (seed
//! 0 otherwise, the seed of the report's trajectory plots). A replay is the very episode of the
//! report: the same scene, start noise and seed.

use super::{Evaluation, TransferConfig};
use crate::error::EvalError;
use crate::replay::page::{self, WrittenReplay};
use crate::replay::{DEFAULT_FRAME_RATE_HZ, ReplayConfig, record};
use rat_core::engine::Registry;
use std::path::Path;

/// A policy and terrain worth watching, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct NotableReplay {
    /// Index of the policy in the configuration.
    pub policy: usize,
    /// Its label in the report.
    pub policy_label: String,
    /// Index of the terrain in the configuration.
    pub terrain: usize,
    /// Its name.
    pub terrain_name: String,
    /// The seed replayed.
    pub seed: u64,
    /// Why, one phrase per notable cell.
    pub reasons: Vec<String>,
}

impl NotableReplay {
    /// File stem of the replay: `<policy label>_<terrain>`, with anything but letters, digits,
    /// `-`, `_` and `.` as `-`.
    pub fn stem(&self) -> String {
        format!("{}_{}", self.policy_label, self.terrain_name)
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                    c
                } else {
                    '-'
                }
            })
            .collect()
    }

    /// The `rat-bench replay` command that writes this replay into `dir/<stem>/`.
    pub fn command(&self, cfg: &TransferConfig, dir: &Path) -> String {
        let p = &cfg.policies[self.policy];
        let policy = p
            .path
            .as_ref()
            .map_or_else(|| "trot".to_string(), |path| path.display().to_string());
        let rl_steps = cfg
            .rl_steps
            .unwrap_or(p.env_spec(&cfg.specs.env).episode.max_rl_steps);
        let engines: Vec<&str> = cfg.engines.iter().map(|e| e.name()).collect();
        format!(
            "rat-bench replay --policy {policy} --terrain {} --engines {} --seed {} --rl-steps {rl_steps} --out {}",
            self.terrain_name,
            engines.join(","),
            self.seed,
            dir.join(self.stem()).display()
        )
    }
}

/// The notable policy and terrain pairs of `evaluation`, in policy then terrain order.
pub fn notable(evaluation: &Evaluation, cfg: &TransferConfig) -> Vec<NotableReplay> {
    let cells = &evaluation.report.cells;
    let keys = &evaluation.keys;
    if cells.len() != keys.len() {
        return vec![];
    }
    let mut out: Vec<NotableReplay> = vec![];
    let mut add = |policy: usize, terrain: usize, seed: Option<u64>, reason: String| {
        if let Some(n) = out
            .iter_mut()
            .find(|n| n.policy == policy && n.terrain == terrain)
        {
            if let Some(s) = seed
                && n.seed == 0
            {
                n.seed = s;
            }
            n.reasons.push(reason);
        } else {
            out.push(NotableReplay {
                policy,
                policy_label: cfg.policies[policy].label.clone(),
                terrain,
                terrain_name: cfg.specs.terrains[terrain].name.clone(),
                seed: seed.unwrap_or(0),
                reasons: vec![reason],
            });
        }
    };
    for p in 0..cfg.policies.len() {
        let of_p: Vec<usize> = (0..keys.len()).filter(|&k| keys[k].policy == p).collect();
        let by_distance = |a: &&usize, b: &&usize| {
            cells[**a]
                .mean_distance_m
                .total_cmp(&cells[**b].mean_distance_m)
        };
        if let (Some(&best), Some(&worst)) = (
            of_p.iter().max_by(by_distance),
            of_p.iter().min_by(by_distance),
        ) {
            for (k, what) in [(best, "best"), (worst, "worst")] {
                let c = &cells[k];
                add(
                    p,
                    keys[k].terrain,
                    None,
                    format!(
                        "{what} cell of the policy: {} walks {:.2} m, passes {:.2}",
                        c.target_backend, c.mean_distance_m, c.pass_rate
                    ),
                );
            }
        }
        for t in 0..cfg.specs.terrains.len() {
            let here: Vec<usize> = of_p
                .iter()
                .copied()
                .filter(|&k| keys[k].terrain == t)
                .collect();
            for (i, &a) in here.iter().enumerate() {
                for &b in &here[i + 1..] {
                    let (ca, cb) = (&cells[a], &cells[b]);
                    if (ca.pass_rate >= 0.5) == (cb.pass_rate >= 0.5) {
                        continue;
                    }
                    let seed = evaluation.records[a]
                        .iter()
                        .zip(&evaluation.records[b])
                        .position(|(x, y)| x.summary.passed != y.summary.passed)
                        .map(|s| s as u64);
                    add(
                        p,
                        t,
                        seed,
                        format!(
                            "{} passes {:.2}, {} {:.2}",
                            ca.target_backend, ca.pass_rate, cb.target_backend, cb.pass_rate
                        ),
                    );
                }
            }
        }
    }
    out
}

/// A notable replay as written.
#[derive(Debug, Clone, PartialEq)]
pub struct WrittenNotable {
    /// Which.
    pub notable: NotableReplay,
    /// The files.
    pub files: WrittenReplay,
    /// Recording and writing it (s, wall clock).
    pub seconds: f64,
}

/// Records every notable replay with the engines of `registry` and writes it into
/// `dir/<stem>.html` (and `.json`).
///
/// # Errors
/// [`EvalError`] from the engines, the env, the policy or the files.
pub fn write_all(
    registry: &Registry,
    notables: &[NotableReplay],
    cfg: &TransferConfig,
    dir: &Path,
) -> Result<Vec<WrittenNotable>, EvalError> {
    let mut out = vec![];
    for n in notables {
        let t0 = std::time::Instant::now();
        let rc = ReplayConfig {
            scene: cfg.specs.scene(&cfg.specs.terrains[n.terrain]),
            env: cfg.specs.env.clone(),
            policy: cfg.policies[n.policy].clone(),
            engines: cfg.engines.clone(),
            seed: n.seed,
            rl_steps: cfg.rl_steps,
            frame_rate_hz: DEFAULT_FRAME_RATE_HZ,
        };
        let rec = record(registry, &rc)?;
        let files = page::write(dir, &n.stem(), &rec)?;
        out.push(WrittenNotable {
            notable: n.clone(),
            files,
            seconds: t0.elapsed().as_secs_f64(),
        });
    }
    Ok(out)
}

/// The report's `## Replays` section: per notable pair why, and the page (`replays/<stem>.html`,
/// relative to the report) when `written`, else the command that writes it into `out/replays/`
/// (`out`: the report's directory).
pub fn markdown(
    notables: &[NotableReplay],
    cfg: &TransferConfig,
    out: &Path,
    written: bool,
) -> String {
    let mut s = String::from(
        "\n## Replays\n\nThe notable cells in 3D (each policy's best and worst cell, every policy and terrain where two engines disagree on pass or fail), every engine of the report on one page, the episode of the seed given (the first where the disagreeing engines differ, else 0). ",
    );
    if written {
        s.push_str("Pages written with `rat-bench transfer --replays`.\n\n| policy | terrain | seed | why | replay |\n|---|---|---:|---|---|\n");
    } else {
        s.push_str("Not written with this report (`rat-bench transfer --replays` writes them into `replays/`); the command per pair:\n\n| policy | terrain | seed | why | command |\n|---|---|---:|---|---|\n");
    }
    for n in notables {
        let link = if written {
            format!("[{0}.html](replays/{0}.html)", n.stem())
        } else {
            format!("`{}`", n.command(cfg, &out.join("replays")))
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            n.policy_label,
            n.terrain_name,
            n.seed,
            n.reasons.join("; "),
            link
        ));
    }
    s
}
