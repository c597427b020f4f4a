//! Markdown tables of evaluations, rollouts, the main job and training curves.

use crate::curves::Convergence;
use crate::evaluate::EvalStats;
use crate::report::MainJob;
use crate::rollout::RolloutReport;
use rat_core::engine::EngineId;
use serde::Serialize;

/// A Markdown table of evaluation results.
pub fn evaluation_markdown(rows: &[EvalStats]) -> String {
    let mut s = String::from(
        "| policy | trained RL steps | terrain | episodes | pass rate | fall rate | distance (m) | return | crossing (s, mean / max) |\n|---|---:|---|---:|---:|---:|---:|---:|---:|\n",
    );
    let o = |v: Option<f64>| v.map(|x| format!("{x:.2}")).unwrap_or_else(|| "-".into());
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} +- {:.2} | {:.1} +- {:.1} | {} / {} |\n",
            r.policy,
            r.trained_rl_steps
                .map(|n| n.to_string())
                .unwrap_or_else(|| "-".into()),
            r.terrain,
            r.episodes,
            r.pass_rate,
            r.fall_rate,
            r.mean_distance_m,
            r.std_distance_m,
            r.mean_return,
            r.std_return,
            o(r.mean_crossing_s),
            o(r.max_crossing_s),
        ));
    }
    s
}

/// Rollout reports as a Markdown table (`rat-bench report --trot-only`).
pub fn rollout_markdown(rows: &[RolloutReport]) -> String {
    let mut s = String::from(
        "| backend | terrain | policy | distance (m) | mean speed (m/s) | passed | ended | wall (s) |\n|---|---|---|---:|---:|---|---|---:|\n",
    );
    for r in rows {
        let m = &r.summary;
        let ended = match &m.termination {
            Some(t) => t.to_string(),
            None if m.truncated => "time limit".into(),
            None => "-".into(),
        };
        s.push_str(&format!(
            "| {} | {} | {} | {:.3} | {:.3} | {} | {} | {:.2} |\n",
            r.backend,
            r.terrain,
            r.policy,
            m.distance_m,
            m.mean_speed_mps,
            m.passed,
            ended,
            r.wall_seconds
        ));
    }
    s
}

/// Evaluation rows of the trot as a Markdown table, one per engine and terrain (`rat-bench report
/// --trot-only --episodes N`).
pub fn trot_stats_markdown(rows: &[EvalStats]) -> String {
    let mut s = String::from(
        "| backend | terrain | episodes | pass rate | fall rate | distance (m) | speed (m/s) |\n|---|---|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {:.2} | {:.2} | {:.2} +- {:.2} | {:.3} |\n",
            r.backend,
            r.terrain,
            r.episodes,
            r.pass_rate,
            r.fall_rate,
            r.mean_distance_m,
            r.std_distance_m,
            r.mean_speed_mps()
        ));
    }
    s
}

/// The main job's summary: one row per policy and engine, one column per terrain with the pass
/// rate and mean forward distance (m), then the conformance figures per engine.
pub fn main_job_summary(job: &MainJob) -> String {
    let t = &job.transfer;
    let mut s = format!(
        "Policies x engines x terrains: pass rate / mean forward distance (m) over {} episodes (seeded start noise)\n\n| policy | engine |",
        t.episodes
    );
    for terrain in &t.terrains {
        s.push_str(&format!(" {terrain} |"));
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---:|".repeat(t.terrains.len()));
    s.push('\n');
    let mut rows: Vec<(&str, EngineId)> = vec![];
    for c in &t.cells {
        if !rows.contains(&(c.policy.as_str(), c.target_backend)) {
            rows.push((c.policy.as_str(), c.target_backend));
        }
    }
    for (policy, engine) in rows {
        s.push_str(&format!("| {policy} | {engine} |"));
        for terrain in &t.terrains {
            match t
                .cells
                .iter()
                .find(|c| c.policy == policy && c.target_backend == engine && &c.terrain == terrain)
            {
                Some(c) => s.push_str(&format!(" {:.2} / {:.2} |", c.pass_rate, c.mean_distance_m)),
                None => s.push_str(" - |"),
            }
        }
        s.push('\n');
    }
    s.push_str(
        "\n| engine | free fall | pendulum period | sliding box | energy drift at 2 ms | servo rise (ms) | overshoot | standing height (m) |\n|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for e in &job.conformance.engines {
        let err = |scene: &str| {
            e.comparisons
                .iter()
                .find(|c| c.scene == scene)
                .map(|c| format!("{:+.2} %", 100.0 * c.relative_error))
                .unwrap_or_else(|| "-".into())
        };
        let drift = e
            .drift
            .iter()
            .find(|d| (d.timestep_s - 0.002).abs() < 1e-12)
            .map(|d| format!("{:.2e}", d.energy_drift))
            .unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} % | {:.4} |\n",
            e.backend,
            err("free_fall"),
            err("pendulum"),
            err("sliding_box"),
            drift,
            e.servo_step
                .rise_time_s
                .map(|t| format!("{:.1}", 1e3 * t))
                .unwrap_or_else(|| "-".into()),
            100.0 * e.servo_step.overshoot,
            e.standing.height_m,
        ));
    }
    s.push_str(&format!("\nWall time: {:.0} s\n", job.wall_seconds));
    s
}

/// The JSON row of the trot's statistics on one engine and terrain (`rat-bench report --trot-only
/// --episodes N --json`): a view of [`EvalStats`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrotStatsRow {
    /// Engine.
    pub backend: EngineId,
    /// Terrain.
    pub terrain: String,
    /// Episodes run (seeds `0..episodes`).
    pub episodes: usize,
    /// Fraction of episodes that crossed the finish line.
    pub pass_rate: f64,
    /// Fraction of episodes that ended in a fall.
    pub fall_rate: f64,
    /// Mean forward distance (m).
    pub mean_distance_m: f64,
    /// Population standard deviation of the forward distance (m).
    pub std_distance_m: f64,
    /// Mean of the episodes' mean speeds (m/s).
    pub mean_speed_mps: f64,
    /// Every episode's distance (m).
    pub distances_m: Vec<f64>,
}

impl From<&EvalStats> for TrotStatsRow {
    fn from(s: &EvalStats) -> Self {
        TrotStatsRow {
            backend: s.backend,
            terrain: s.terrain.clone(),
            episodes: s.episodes,
            pass_rate: s.pass_rate,
            fall_rate: s.fall_rate,
            mean_distance_m: s.mean_distance_m,
            std_distance_m: s.std_distance_m,
            mean_speed_mps: s.mean_speed_mps(),
            distances_m: s.distances_m(),
        }
    }
}

/// A Markdown table of convergence figures, steps counted in `unit` (e.g. `RL steps`).
pub fn convergence_markdown(rows: &[Convergence], unit: &str) -> String {
    let pct = rows.first().map(|r| r.fraction * 100.0).unwrap_or(90.0);
    let mut s = format!(
        "| series | runs | initial | final (mean +- std) | {unit} to {pct:.0} % of final (mean curve) | per run |\n|---|---:|---:|---:|---:|---|\n"
    );
    let o = |v: Option<f64>| {
        v.map(|x| format!("{x:.0}"))
            .unwrap_or_else(|| "not reached".into())
    };
    let target = rows.iter().find_map(|r| r.target);
    if let Some(t) = target {
        s = s.replace(
            " | per run |\n|---|---:|---:|---:|---:|---|\n",
            &format!(" | per run | {unit} to reach {t:.3} (mean curve) | per run |\n|---|---:|---:|---:|---:|---|---:|---|\n"),
        );
    }
    for r in rows {
        let per = |v: &[Option<f64>]| v.iter().map(|v| o(*v)).collect::<Vec<_>>().join(", ");
        s.push_str(&format!(
            "| {} | {} | {:.2} | {:.2} +- {:.2} | {} | {} |",
            r.label,
            r.runs,
            r.initial_value,
            r.final_value,
            r.final_std,
            o(r.steps_to_fraction),
            per(&r.run_steps_to_fraction)
        ));
        if target.is_some() {
            s.push_str(&format!(
                " {} | {} |",
                o(r.steps_to_target),
                per(&r.run_steps_to_target)
            ));
        }
        s.push('\n');
    }
    s
}
