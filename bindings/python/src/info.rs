//! The step and reset infos as Python dicts (the Rust [`StepInfo`]'s fields, units in the keys).

use pyo3::prelude::*;
use pyo3::types::PyDict;
use rat_core::env::{ResetInfo, StepInfo, Termination};

/// The termination reason's name: `"fell"` or `"diverged"` (the variants of [`Termination`]).
pub fn termination_name(t: &Termination) -> &'static str {
    match t {
        Termination::Fell { .. } => "fell",
        Termination::Diverged { .. } => "diverged",
    }
}

/// A step's info: `reward_terms` (dict of the named terms), `termination` (`None`, `"fell"` or
/// `"diverged"`), `termination_detail` (the divergence's reason or the fall height, text),
/// `distance_m`, `passed`, `sim_time_s`, `rl_step`, `physics_steps`, `height_above_terrain_m`,
/// `body_position_m` (x, y, z), `clipped_motor_signals`, `mechanical_energy_j`.
///
/// # Errors
/// Python errors from building the dict (out of memory).
pub fn step_info<'py>(py: Python<'py>, info: &StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let terms = PyDict::new(py);
    for (name, value) in info.reward_terms.named() {
        terms.set_item(name, value)?;
    }
    d.set_item("reward_terms", terms)?;
    match &info.termination {
        None => {
            d.set_item("termination", py.None())?;
            d.set_item("termination_detail", py.None())?;
        }
        Some(t) => {
            d.set_item("termination", termination_name(t))?;
            let detail = match t {
                Termination::Fell { height_m } => format!("IMU height {height_m} m"),
                Termination::Diverged { sim_time_s, reason } => {
                    format!("{reason} at t = {sim_time_s} s")
                }
            };
            d.set_item("termination_detail", detail)?;
        }
    }
    d.set_item("distance_m", info.forward_distance_m)?;
    d.set_item("passed", info.passed)?;
    d.set_item("sim_time_s", info.sim_time_s)?;
    d.set_item("rl_step", info.rl_step)?;
    d.set_item("physics_steps", info.physics_steps)?;
    d.set_item("height_above_terrain_m", info.height_above_terrain_m)?;
    let p = info.body_position_m;
    d.set_item("body_position_m", (p.x, p.y, p.z))?;
    d.set_item("clipped_motor_signals", info.clipped_motor_signals)?;
    d.set_item("mechanical_energy_j", info.mechanical_energy_j)?;
    Ok(d)
}

/// A reset's info: `seed`, `sim_time_s`, `physics_steps` (of settling), `start_position_m`.
///
/// # Errors
/// Python errors from building the dict.
pub fn reset_info<'py>(py: Python<'py>, info: &ResetInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("seed", info.seed)?;
    d.set_item("sim_time_s", info.sim_time_s)?;
    d.set_item("physics_steps", info.physics_steps)?;
    let p = info.start_position_m;
    d.set_item("start_position_m", (p.x, p.y, p.z))?;
    Ok(d)
}
