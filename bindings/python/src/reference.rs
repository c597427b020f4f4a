//! Rust-side rollouts for the Python tests and benchmarks: the same env stepped entirely in Rust,
//! to compare the Python env against (bit for bit) and to time it against.

use crate::buffers;
use crate::env::build;
use crate::error::{BindingError, Result};
use crate::scene::SceneArgs;
use pyo3::prelude::*;
use std::time::Instant;

/// Steps a fresh env of the scene from `reset(seed)` through the rows of `actions` (float64,
/// `n x action_dim`), stopping early when the episode ends; returns `(observations, rewards,
/// terminated, truncated)`: the `1 + steps` observations (the reset's first) as lists of floats,
/// and per step the reward and flags.
///
/// # Errors
/// `ValueError` for a bad array; `RatError` from the spec, engine or env.
#[pyfunction]
#[pyo3(signature = (engine, terrain, seed, actions, steps, robot=None, env=None, action_space=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub fn reference_rollout(
    py: Python<'_>,
    engine: String,
    terrain: String,
    seed: u64,
    actions: &Bound<'_, PyAny>,
    steps: usize,
    robot: Option<String>,
    env: Option<String>,
    action_space: Option<String>,
) -> PyResult<(Vec<Vec<f64>>, Vec<f64>, Vec<bool>, Vec<bool>)> {
    let args = SceneArgs {
        engine,
        terrain,
        robot,
        env,
        action_space,
    };
    let registry = rat_eval::registry::builtin();
    let mut e = py.detach(|| build(&args, &registry))?;
    let dim = e.action_space().action_dim();
    let mut a = vec![0.0; steps * dim];
    buffers::read(py, actions, "actions", &mut a)?;
    let out = py.detach(|| -> Result<_> {
        let (o, _) = e.reset(seed)?;
        let mut obs = vec![o.to_vec()];
        let (mut rew, mut term, mut trunc) = (vec![], vec![], vec![]);
        for row in a.chunks(dim) {
            let r = e.step(row)?;
            obs.push(r.observation.to_vec());
            rew.push(r.reward);
            term.push(r.terminated);
            trunc.push(r.truncated);
            if r.terminated || r.truncated {
                break;
            }
        }
        Ok((obs, rew, term, trunc))
    })?;
    Ok(out)
}

/// Times `rl_steps` RL steps of the scene's env in Rust with the constant `action` (float64,
/// `action_dim`), resetting (seeds `seed`, `seed + 1`, ...) whenever an episode ends; the reset
/// at the start is not timed, those in between are. Returns the wall time of the steps (s).
///
/// # Errors
/// `ValueError` for a bad array or `rl_steps = 0`; `RatError` from the spec, engine or env.
#[pyfunction]
#[pyo3(signature = (engine, terrain, seed, action, rl_steps, robot=None, env=None, action_space=None))]
#[allow(clippy::too_many_arguments)]
pub fn time_rust_steps(
    py: Python<'_>,
    engine: String,
    terrain: String,
    seed: u64,
    action: &Bound<'_, PyAny>,
    rl_steps: u64,
    robot: Option<String>,
    env: Option<String>,
    action_space: Option<String>,
) -> PyResult<f64> {
    if rl_steps == 0 {
        return Err(BindingError::Argument {
            field: "rl_steps",
            value: "0".into(),
            expected: "at least 1".into(),
        }
        .into());
    }
    let args = SceneArgs {
        engine,
        terrain,
        robot,
        env,
        action_space,
    };
    let registry = rat_eval::registry::builtin();
    let mut e = py.detach(|| build(&args, &registry))?;
    let dim = e.action_space().action_dim();
    let mut a = [0.0; 8];
    buffers::read(py, action, "action", &mut a[..dim])?;
    let secs = py.detach(|| -> Result<f64> {
        let mut s = seed;
        e.reset(s)?;
        let t0 = Instant::now();
        for _ in 0..rl_steps {
            let r = e.step(&a[..dim])?;
            if r.terminated || r.truncated {
                s += 1;
                e.reset(s)?;
            }
        }
        Ok(t0.elapsed().as_secs_f64())
    })?;
    Ok(secs)
}
