//! The main job's summary: the open-loop trot on every terrain and compiled backend.

use crate::backends::BackendKind;
use crate::error::BenchError;
use crate::run::{RolloutReport, rollout_report};
use crate::with_backend;
use rat_core::spec::{EnvSpec, Scene, TerrainSpec};
use rat_policies::OpenLoopTrot;

/// Runs the open-loop trot (a = 1, 200 RL steps, seed 0) on every shipped terrain for each backend.
///
/// # Errors
/// [`BenchError`] when a backend cannot be built or a rollout fails.
pub fn trot_table(
    backends: &[BackendKind],
    rl_steps: u64,
) -> Result<Vec<RolloutReport>, BenchError> {
    let env_spec = EnvSpec::shipped();
    let mut out = vec![];
    for &kind in backends {
        for name in TerrainSpec::NAMES {
            let scene = Scene::shipped(name)?;
            let mut policy = OpenLoopTrot::default();
            let r: RolloutReport = with_backend!(kind, &scene, |b| rollout_report(
                b,
                &scene,
                &env_spec,
                &mut policy,
                "trot",
                0,
                rl_steps
            ))?;
            out.push(r);
        }
    }
    Ok(out)
}

/// Formats reports as a Markdown table.
pub fn markdown_table(rows: &[RolloutReport]) -> String {
    let mut s = String::from(
        "| backend | terrain | policy | distance (m) | mean speed (m/s) | passed | ended | wall (s) |\n|---|---|---|---:|---:|---|---|---:|\n",
    );
    for r in rows {
        let m = &r.summary;
        let ended = m.termination.clone().unwrap_or_else(|| {
            if m.truncated {
                "time limit".into()
            } else {
                "-".into()
            }
        });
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
