//! The transfer report as Markdown (`report.md`), JSON (`report.json`) and SVG plots.

use super::replays::{self, WrittenNotable};
use super::{Evaluation, TransferConfig, TransferReport};
use crate::error::EvalError;
use crate::render::svg::{Series, heatmap_svg, lines_svg, write_svg};
use crate::render::{create_dir, fmt_opt};
use crate::stats::mean;
use rat_core::engine::{EngineId, Registry};
use rat_core::io::atomic_write;
use std::path::Path;

/// The Markdown report (`report.md`).
pub fn markdown(r: &TransferReport) -> String {
    let mut s = format!(
        "# Cross-backend transfer report\n\nEngines: {}. Terrains: {}. {} episodes per cell (seeds 0..{}), start noise: {} m position, {} rad yaw, {} rad per joint. Evaluated in {:.0} s.\n\n",
        r.backends
            .iter()
            .map(|b| b.name())
            .collect::<Vec<_>>()
            .join(", "),
        r.terrains.join(", "),
        r.episodes,
        r.episodes,
        r.init_noise.position_xy_m,
        r.init_noise.yaw_rad,
        r.init_noise.joint_rad,
        r.wall_seconds
    );
    s.push_str("## Reading\n\n");
    for line in &r.reading {
        s.push_str(&format!("- {line}\n"));
    }
    if !r.randomization.is_empty() {
        s.push_str("\n## With and without domain randomisation\n\nEach policy `X` against `X-dr` (same engine, terrain, seed, config and RL steps; trained with `--randomization`), on the terrain both were trained on. Pairs: without / with.\n\n| policy | terrain | engine | distance on source (m) | pass on source | retention | pass here |\n|---|---|---|---:|---:|---:|---:|\n");
        for p in &r.randomization {
            s.push_str(&format!(
                "| {} | {} | {} | {:.2} / {:.2} | {:.2} / {:.2} | {} / {} | {:.2} / {:.2} |\n",
                p.policy,
                p.terrain,
                p.target_backend,
                p.source_distance_m[0],
                p.source_distance_m[1],
                p.source_pass_rate[0],
                p.source_pass_rate[1],
                fmt_opt(p.distance_retention[0], 2),
                fmt_opt(p.distance_retention[1], 2),
                p.target_pass_rate[0],
                p.target_pass_rate[1]
            ));
        }
    }
    s.push_str("\nRetention and trajectory figures compare each engine with the policy's reference engine (where it was trained; MuJoCo, the paper's engine, for the trot) on the same seeds. \"Best here\" is the farthest mean distance any evaluated gait walks on that engine and terrain over the policy's reference distance: what the policy would keep if it walked there like the best gait known for that engine (below 0.80, no evaluated gait meets the aim on that engine). Cost of transport is the servos' positive mechanical work over m g d.\n");
    for t in &r.terrains {
        s.push_str(&format!("\n## {t}\n\n| policy | engine | pass | falls | distance (m) | speed (m/s) | CoT | retention | best here | RMS traj (m) | IMU vel corr | gyro corr |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"));
        for c in r.cells.iter().filter(|c| &c.terrain == t) {
            s.push_str(&format!(
                "| {} | {} | {:.2} | {:.2} | {:.2} +- {:.2} | {:.3} | {} | {} | {} | {} | {} | {} |\n",
                c.policy,
                c.target_backend,
                c.pass_rate,
                c.fall_rate,
                c.mean_distance_m,
                c.std_distance_m,
                c.mean_speed_mps,
                fmt_opt(c.cost_of_transport, 2),
                fmt_opt(c.distance_retention, 2),
                fmt_opt(c.best_here_retention, 2),
                fmt_opt(c.rms_position_vs_reference_m, 3),
                fmt_opt(c.imu_velocity_correlation, 2),
                fmt_opt(c.imu_gyro_correlation, 2)
            ));
        }
    }
    s
}

/// Writes `report.md`, `report.json` and the SVG plots of `evaluation` (made with `cfg`) into
/// `out`: a pass-rate heatmap per terrain, and per policy and terrain it was made for (every
/// terrain for the trot) the body trajectories and LF foot paths of seed 0 on every engine.
/// `report.md` ends with the notable replays ([`replays::notable`]) and the `rat-bench replay`
/// command of each.
///
/// # Errors
/// [`EvalError::Io`] if `out` cannot be created, [`EvalError::Write`] or [`EvalError::Plot`] for a
/// file.
pub fn write(out: &Path, evaluation: &Evaluation, cfg: &TransferConfig) -> Result<(), EvalError> {
    let notables = replays::notable(evaluation, cfg);
    write_files(
        out,
        evaluation,
        cfg,
        &replays::markdown(&notables, cfg, out, false),
    )
}

/// As [`write()`], and the notable replays recorded with the engines of `registry` into
/// `out/replays/<policy>_<terrain>.html` (and `.json`), linked from `report.md`. The numbers of
/// the report are the same as [`write()`]'s.
///
/// # Errors
/// As [`write()`]; [`EvalError`] from the engines, env or policies of the replays.
pub fn write_with_replays(
    out: &Path,
    evaluation: &Evaluation,
    cfg: &TransferConfig,
    registry: &Registry,
) -> Result<Vec<WrittenNotable>, EvalError> {
    let notables = replays::notable(evaluation, cfg);
    let written = replays::write_all(registry, &notables, cfg, &out.join("replays"))?;
    write_files(
        out,
        evaluation,
        cfg,
        &replays::markdown(&notables, cfg, out, true),
    )?;
    Ok(written)
}

fn write_files(
    out: &Path,
    evaluation: &Evaluation,
    cfg: &TransferConfig,
    replays_md: &str,
) -> Result<(), EvalError> {
    let Evaluation {
        report: r,
        records,
        keys,
        clusters,
    } = evaluation;
    create_dir(out)?;
    let json = serde_json::to_string_pretty(r)
        .expect("the report serialises (plain numbers, strings and options)");
    atomic_write(&out.join("report.json"), json.as_bytes())?;
    atomic_write(
        &out.join("report.md"),
        (markdown(r) + replays_md).as_bytes(),
    )?;
    let engine_names: Vec<String> = r.backends.iter().map(|b| b.name().to_string()).collect();
    // Pass-rate heatmaps: source engine x target engine, per terrain (trained policies on their
    // own terrain; the trot as its own row).
    for t in &r.terrains {
        let mut rows: Vec<String> = vec![];
        let mut values: Vec<Vec<f64>> = vec![];
        let mut sources: Vec<Option<EngineId>> = r
            .cells
            .iter()
            .filter(|c| &c.terrain == t)
            .map(|c| c.source_backend)
            .collect();
        // By name, as the rows have always been ordered (the trot first).
        sources.sort_by_key(|s| s.map(EngineId::name));
        sources.dedup();
        for src in sources {
            rows.push(
                src.map(|s| format!("trained on {s}"))
                    .unwrap_or_else(|| "trot".into()),
            );
            values.push(
                r.backends
                    .iter()
                    .map(|&b| {
                        let v: Vec<f64> = r
                            .cells
                            .iter()
                            .filter(|c| {
                                &c.terrain == t && c.source_backend == src && c.target_backend == b
                            })
                            .filter(|c| {
                                src.is_none() || c.train_terrain.as_deref() == Some(t.as_str())
                            })
                            .map(|c| c.pass_rate)
                            .collect();
                        mean(&v)
                    })
                    .collect(),
            );
        }
        write_svg(
            &out.join(format!("pass_rate_{t}.svg")),
            heatmap_svg(
                &format!("Pass rate on {t}"),
                &rows,
                &engine_names,
                &values,
                "policy source",
                "target engine",
            ),
        )?;
    }
    // Body trajectory overlays (seed 0) and foot trajectories per policy and terrain it was made for.
    for (p, src) in cfg.policies.iter().enumerate() {
        let Some(cluster) = clusters.get(p) else {
            continue;
        };
        let terrains: Vec<String> = match src.train_terrain() {
            Some(t) => vec![t.to_string()],
            None => r.terrains.clone(),
        };
        for t in terrains.iter().filter(|t| r.terrains.contains(t)) {
            let mut body = vec![];
            let mut feet = vec![];
            for (k, key) in keys.iter().enumerate() {
                if key.policy != p || r.terrains.get(key.terrain) != Some(t) {
                    continue;
                }
                let b = key.engine;
                let Some(e) = records[k].first() else {
                    continue;
                };
                let dt = cluster.cluster_seconds();
                body.push(Series::line(
                    b.name(),
                    e.summary
                        .trajectory
                        .iter()
                        .enumerate()
                        .map(|(i, q)| (i as f64 * dt, q.x))
                        .collect(),
                ));
                if let Some(f) = &e.feet {
                    feet.push(Series::line(
                        format!("{} LF", b.name()),
                        f.iter()
                            .take(4 * cluster.steps_per_cycle() as usize)
                            .map(|v| (v[1], v[2]))
                            .collect(),
                    ));
                }
            }
            let name = format!("{}_{t}", src.label);
            write_svg(
                &out.join(format!("trajectory_{name}.svg")),
                lines_svg(
                    &format!("{}: body x over time on {t} (seed 0)", src.label),
                    "time since gait start (s)",
                    "IMU x (m)",
                    &body,
                ),
            )?;
            if !feet.is_empty() {
                write_svg(
                    &out.join(format!("feet_{name}.svg")),
                    lines_svg(
                        &format!(
                            "{}: LF foot in the hip frame on {t} (first 4 cycles, seed 0)",
                            src.label
                        ),
                        "x forward (m)",
                        "z up (m)",
                        &feet,
                    ),
                )?;
            }
        }
    }
    Ok(())
}
