//! The transfer report in cells, for sweeps on a cluster (`rat_locomotion.sweep`): each cell (an
//! engine and a terrain, every policy) runs its episodes on its own and saves them
//! ([`transfer_cell`]); [`transfer_gather`] rebuilds the report from the saved cells with
//! rat-eval's metrics and rendering, so its numbers and files are those of `rat-bench transfer`.
//!
//! A cell's episodes are saved as JSON with every `f64` as its IEEE-754 bits (`u64`), so the
//! gathered report sees exactly the numbers the cell computed.

use crate::error::{BindingError, Result};
use crate::library::transfer_config;
use pyo3::prelude::*;
use rat_core::error::DivergenceReason;
use rat_core::nalgebra::Vector3;
use rat_core::rollout::{EpisodeEnd, RolloutSummary};
use rat_core::scene::CompiledScene;
use rat_core::spec::InitNoiseSpec;
use rat_eval::transfer::{self, CellKey, EpisodeRecord, Evaluation, TransferReport, metrics};
use serde_json::{Value, json};
use std::collections::HashMap;
use std::path::PathBuf;

const FORMAT: &str = "rat-transfer-cell/1";

fn b(x: f64) -> Value {
    json!(x.to_bits())
}

fn ub(v: &Value, field: &'static str) -> Result<f64> {
    v.as_u64().map(f64::from_bits).ok_or_else(|| bad(field))
}

fn bad(field: &'static str) -> BindingError {
    BindingError::Argument {
        field,
        value: "missing or malformed".into(),
        expected: format!("a {FORMAT} cell file written by transfer_cell"),
    }
}

fn encode_end(e: &Option<EpisodeEnd>) -> Value {
    match e {
        None => Value::Null,
        Some(EpisodeEnd::Fell) => json!({"fell": true}),
        Some(EpisodeEnd::Diverged(r)) => match r {
            DivergenceReason::NonFinite { quantity } => json!({"non_finite": quantity}),
            DivergenceReason::EngineWarning { message } => json!({"engine_warning": message}),
            DivergenceReason::OutOfBounds {
                quantity,
                value,
                limit,
            } => json!({"out_of_bounds": quantity, "value": b(*value), "limit": b(*limit)}),
        },
    }
}

fn decode_end(v: &Value) -> Result<Option<EpisodeEnd>> {
    if v.is_null() {
        return Ok(None);
    }
    let s = |k: &str| v.get(k).and_then(Value::as_str).map(str::to_string);
    Ok(Some(if v.get("fell").is_some() {
        EpisodeEnd::Fell
    } else if let Some(quantity) = s("non_finite") {
        EpisodeEnd::Diverged(DivergenceReason::NonFinite { quantity })
    } else if let Some(message) = s("engine_warning") {
        EpisodeEnd::Diverged(DivergenceReason::EngineWarning { message })
    } else if let Some(quantity) = s("out_of_bounds") {
        EpisodeEnd::Diverged(DivergenceReason::OutOfBounds {
            quantity,
            value: ub(&v["value"], "termination.value")?,
            limit: ub(&v["limit"], "termination.limit")?,
        })
    } else {
        return Err(bad("termination"));
    }))
}

fn encode(r: &EpisodeRecord) -> Value {
    let s = &r.summary;
    let rows = |rows: &[&[f64]]| -> Value {
        Value::Array(
            rows.iter()
                .map(|row| Value::Array(row.iter().map(|x| b(*x)).collect()))
                .collect(),
        )
    };
    json!({
        "seed": s.seed, "rl_steps": s.rl_steps, "physics_steps": s.physics_steps,
        "sim_seconds": b(s.sim_seconds), "distance_m": b(s.distance_m),
        "mean_speed_mps": b(s.mean_speed_mps), "max_distance_m": b(s.max_distance_m),
        "passed": s.passed, "terminated": s.terminated, "truncated": s.truncated,
        "termination": encode_end(&s.termination), "episode_return": b(s.episode_return),
        "mechanical_energy_j": b(s.mechanical_energy_j),
        "cost_of_transport": s.cost_of_transport.map(b),
        "clipped_action_components": s.clipped_action_components,
        "clipped_motor_signals": s.clipped_motor_signals,
        "trajectory": rows(&s.trajectory.iter().map(|p| p.as_slice()).collect::<Vec<_>>()),
        "imu": rows(&r.imu.iter().map(|x| x.as_slice()).collect::<Vec<_>>()),
        "feet": r.feet.as_ref().map(|f| rows(&f.iter().map(|x| x.as_slice()).collect::<Vec<_>>())),
    })
}

fn decode_rows<const N: usize>(v: &Value, field: &'static str) -> Result<Vec<[f64; N]>> {
    v.as_array()
        .ok_or_else(|| bad(field))?
        .iter()
        .map(|row| {
            let row = row
                .as_array()
                .filter(|r| r.len() == N)
                .ok_or_else(|| bad(field))?;
            let mut out = [0.0; N];
            for (o, x) in out.iter_mut().zip(row) {
                *o = ub(x, field)?;
            }
            Ok(out)
        })
        .collect()
}

fn decode(v: &Value) -> Result<EpisodeRecord> {
    let u = |k: &'static str| v.get(k).and_then(Value::as_u64).ok_or_else(|| bad(k));
    let f = |k: &'static str| ub(&v[k], k);
    let t = |k: &'static str| v.get(k).and_then(Value::as_bool).ok_or_else(|| bad(k));
    let summary = RolloutSummary {
        seed: u("seed")?,
        rl_steps: u("rl_steps")?,
        physics_steps: u("physics_steps")?,
        sim_seconds: f("sim_seconds")?,
        distance_m: f("distance_m")?,
        mean_speed_mps: f("mean_speed_mps")?,
        max_distance_m: f("max_distance_m")?,
        passed: t("passed")?,
        terminated: t("terminated")?,
        truncated: t("truncated")?,
        termination: decode_end(&v["termination"])?,
        episode_return: f("episode_return")?,
        mechanical_energy_j: f("mechanical_energy_j")?,
        cost_of_transport: match &v["cost_of_transport"] {
            Value::Null => None,
            x => Some(ub(x, "cost_of_transport")?),
        },
        clipped_action_components: u("clipped_action_components")?,
        clipped_motor_signals: u("clipped_motor_signals")?,
        trajectory: decode_rows::<3>(&v["trajectory"], "trajectory")?
            .into_iter()
            .map(|p| Vector3::new(p[0], p[1], p[2]))
            .collect(),
    };
    Ok(EpisodeRecord {
        summary,
        imu: decode_rows::<6>(&v["imu"], "imu")?,
        feet: match &v["feet"] {
            Value::Null => None,
            x => Some(decode_rows::<5>(x, "feet")?),
        },
    })
}

/// The arguments of a transfer report (as `rat-bench transfer`) shared by its cells.
/// From a Python dict with these keys.
#[derive(Debug, Clone, FromPyObject)]
#[pyo3(from_item_all)]
pub struct TransferArgs {
    /// Engines, comma-separated.
    pub engines: String,
    /// Terrains: names, files or TOML text.
    pub terrains: Vec<String>,
    /// Policy files or directories.
    pub policies: Option<Vec<String>>,
    /// Episodes per cell.
    pub episodes: usize,
    /// Worker threads per cell.
    pub threads: usize,
    /// Leave the trot out.
    pub no_trot: bool,
    /// Robot spec (path or TOML).
    pub robot: Option<String>,
    /// Env spec (path or TOML).
    pub env: Option<String>,
}

/// The keys of the cell (`engine`, `terrain`) in report order, with their indices into all keys.
fn cell_keys(all: &[CellKey], engine: rat_core::engine::EngineId, terrain: usize) -> Vec<usize> {
    (0..all.len())
        .filter(|&i| all[i].engine == engine && all[i].terrain == terrain)
        .collect()
}

/// Runs the episodes of one cell of the transfer report (`engine` on `terrain`, every policy)
/// and writes them to `path` (atomically); returns the number of episodes.
///
/// # Errors
/// `ValueError` for an engine or terrain outside the report; `RatError` from specs, engines or
/// the write.
#[pyfunction]
pub fn transfer_cell(
    py: Python<'_>,
    path: PathBuf,
    args: TransferArgs,
    engine: String,
    terrain: String,
) -> PyResult<usize> {
    Ok(py.detach(|| -> Result<usize> {
        let (registry, cfg) = transfer_config(&args)?;
        let id = registry.parse(&engine)?;
        let t = find_terrain(&cfg, &terrain)?;
        let scenes = transfer::scenes(&cfg)?;
        let all = transfer::cells(&cfg);
        let idx = cell_keys(&all, id, t);
        let keys: Vec<CellKey> = idx.iter().map(|&i| all[i]).collect();
        let records = transfer::jobs::run_cells(&registry, &cfg, &scenes, &keys)?;
        let n = records.iter().map(Vec::len).sum();
        let body = json!({
            "format": FORMAT, "engine": engine, "terrain": terrain,
            "cells": records.iter().map(|eps| Value::Array(eps.iter().map(encode).collect())).collect::<Vec<_>>(),
        });
        rat_core::io::atomic_write(&path, serde_json::to_string(&body)?.as_bytes()).map_err(|e| {
            BindingError::Argument {
                field: "path",
                value: path.display().to_string(),
                expected: e.to_string(),
            }
        })?;
        Ok(n)
    })?)
}

fn find_terrain(cfg: &transfer::TransferConfig, terrain: &str) -> Result<usize> {
    let name = crate::scene::terrain(terrain)?.name;
    cfg.specs
        .terrains
        .iter()
        .position(|t| t.name == name)
        .ok_or_else(|| BindingError::Argument {
            field: "terrain",
            value: terrain.into(),
            expected: "one of the report's terrains".into(),
        })
}

/// Whether `path` is a complete cell file of `engine` on `terrain` for these arguments.
#[pyfunction]
pub fn transfer_cell_valid(
    path: PathBuf,
    args: TransferArgs,
    engine: String,
    terrain: String,
) -> bool {
    (|| -> Result<bool> {
        let (registry, cfg) = transfer_config(&args)?;
        let v: Value = serde_json::from_slice(&std::fs::read(&path).map_err(|_| bad("path"))?)?;
        let id = registry.parse(&engine)?;
        let t = find_terrain(&cfg, &terrain)?;
        let keys = cell_keys(&transfer::cells(&cfg), id, t);
        let cells = v["cells"].as_array().ok_or_else(|| bad("cells"))?;
        Ok(v["format"] == FORMAT
            && cells.len() == keys.len()
            && cells.iter().all(|c| {
                c.as_array().is_some_and(|eps| {
                    eps.len() == cfg.episodes && eps.iter().all(|e| decode(e).is_ok())
                })
            }))
    })()
    .unwrap_or(false)
}

/// Builds the transfer report from the cell files (`{"engine/terrain": path}`, one per cell) and
/// writes `rat-bench transfer`'s files into `out`; returns the report as JSON text.
///
/// # Errors
/// `ValueError` for a missing or malformed cell; `RatError` from specs or the write.
#[pyfunction]
pub fn transfer_gather(
    py: Python<'_>,
    out: PathBuf,
    args: TransferArgs,
    cells: HashMap<String, PathBuf>,
) -> PyResult<String> {
    Ok(py.detach(|| -> Result<String> {
        let t0 = std::time::Instant::now();
        let (registry, cfg) = transfer_config(&args)?;
        let keys = transfer::cells(&cfg);
        let mut records: Vec<Option<Vec<EpisodeRecord>>> = keys.iter().map(|_| None).collect();
        for (name, path) in &cells {
            let (e, t) = name
                .split_once('/')
                .ok_or_else(|| bad("cell name engine/terrain"))?;
            let id = registry.parse(e)?;
            let ti = find_terrain(&cfg, t)?;
            let v: Value =
                serde_json::from_slice(&std::fs::read(path).map_err(|_| bad("cell file"))?)?;
            let saved = v["cells"].as_array().ok_or_else(|| bad("cells"))?;
            let idx = cell_keys(&keys, id, ti);
            if saved.len() != idx.len() {
                return Err(bad("cells"));
            }
            for (&k, eps) in idx.iter().zip(saved) {
                let eps = eps.as_array().ok_or_else(|| bad("episodes"))?;
                records[k] = Some(eps.iter().map(decode).collect::<Result<_>>()?);
            }
        }
        let records: Vec<Vec<EpisodeRecord>> = records
            .into_iter()
            .map(|r| r.ok_or_else(|| bad("a cell of the report")))
            .collect::<Result<_>>()?;
        let scenes = transfer::scenes(&cfg)?;
        let mut cells = metrics::cell_metrics(&cfg, &keys, &records);
        metrics::fill_best_here(&mut cells);
        let report = TransferReport {
            backends: cfg.engines.clone(),
            terrains: cfg.specs.terrains.iter().map(|t| t.name.clone()).collect(),
            episodes: cfg.episodes,
            init_noise: InitNoiseSpec::evaluation(),
            reading: transfer::reading::reading(&cells),
            randomization: metrics::randomization_pairs(&cells),
            cells,
            wall_seconds: t0.elapsed().as_secs_f64(),
        };
        let evaluation = Evaluation {
            report,
            records,
            keys,
            clusters: scenes
                .iter()
                .filter_map(|per_terrain| per_terrain.first().map(CompiledScene::cluster))
                .collect(),
        };
        let _ = &registry;
        transfer::render::write(&out, &evaluation, &cfg)?;
        Ok(serde_json::to_string(&evaluation.report)?)
    })?)
}
