//! `RustEnv`: one Rust [`Env`] behind the Python `gymnasium.Env` of `rat_locomotion.env`.
//!
//! `reset` and `step` write the observation into a float64 numpy array the caller passes (no
//! allocation on the Rust side, one copy of at most 16 numbers) and run the physics with the GIL
//! released, so other Python threads run meanwhile.

use crate::buffers;
use crate::error::{BindingError, Result};
use crate::info;
use crate::scene::SceneArgs;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rat_core::engine::{DynBackend, Registry};
use rat_core::env::{Env, StepResult};
use std::sync::Mutex;

/// The seed of the next episode after one seeded with `seed` (SplitMix64's output function), for
/// resets without a seed: a fixed sequence from the first seed, so runs repeat. The top bit is
/// cleared, so seeds fit numpy's int64 (Gymnasium's vector infos).
pub fn next_seed(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) >> 1
}

/// Builds the env of `args` with the engines of `registry`.
///
/// # Errors
/// As [`SceneArgs::compile`] and the engine's `instantiate`.
pub fn build(args: &SceneArgs, registry: &Registry) -> Result<Env<DynBackend>> {
    Ok(args.compile(registry)?.env()?)
}

/// Steps `env` with `action`, as [`Env::step`].
///
/// # Errors
/// [`BindingError::Env`] for a bad action, a step before reset, or an engine failure.
pub fn step(env: &mut Env<DynBackend>, action: &[f64]) -> Result<StepResult> {
    Ok(env.step(action)?)
}

/// One Rust env (hierarchical or joint action space) on one engine.
#[pyclass(module = "rat_locomotion._native")]
pub struct RustEnv {
    /// In a mutex for `Sync` only: every use goes through `&mut self` (`get_mut`, no locking).
    env: Mutex<Env<DynBackend>>,
    action_dim: usize,
    obs_dim: usize,
}

#[pymethods]
impl RustEnv {
    /// Builds the env: `engine` (`"rapier"`, `"mujoco"`, `"pybullet"`), `terrain` (a shipped
    /// name, a path or TOML text), `robot` and `env` (a path, TOML text, or `None` for the shipped
    /// specs), `action_space` (`None`: the env spec's; `"hierarchical"` or `"joint"`).
    /// PyBullet runs in this process, on the running interpreter.
    #[new]
    #[pyo3(signature = (engine, terrain, robot=None, env=None, action_space=None))]
    fn new(
        py: Python<'_>,
        engine: String,
        terrain: String,
        robot: Option<String>,
        env: Option<String>,
        action_space: Option<String>,
    ) -> PyResult<Self> {
        let args = SceneArgs {
            engine,
            terrain,
            robot,
            env,
            action_space,
        };
        // Detached: the PyBullet engine attaches to this interpreter itself.
        let env = py.detach(|| build(&args, &rat_eval::registry::builtin()))?;
        let space = env.action_space();
        Ok(RustEnv {
            env: Mutex::new(env),
            action_dim: space.action_dim(),
            obs_dim: space.observation_dim(),
        })
    }

    /// `"hierarchical"` or `"joint"`.
    #[getter]
    fn action_space(&mut self) -> &'static str {
        self.e().action_space().name()
    }

    /// Numbers per action (4 or 8).
    #[getter]
    fn action_dim(&mut self) -> usize {
        self.action_dim
    }

    /// Numbers per observation (12 or 16).
    #[getter]
    fn observation_dim(&mut self) -> usize {
        self.obs_dim
    }

    /// The action bounds `(low, high)`: `(0, 1)` hierarchical, `(-1, 1)` joint.
    #[getter]
    fn action_bounds(&mut self) -> (f64, f64) {
        self.e().action_space().action_bounds()
    }

    /// RL steps after which an episode is truncated.
    #[getter]
    fn max_steps(&mut self) -> u64 {
        self.e().max_steps()
    }

    /// Physics steps per RL step (the time cluster's `n_step`, or 1 in the joint space).
    #[getter]
    fn physics_steps_per_step(&mut self) -> u32 {
        self.e().physics_steps_per_step()
    }

    /// The physics timestep (s).
    #[getter]
    fn timestep_s(&mut self) -> f64 {
        self.e().scene().timestep_s()
    }

    /// The engine's name.
    #[getter]
    fn engine(&mut self) -> &'static str {
        self.e().backend().name()
    }

    /// Resets with `seed`, writes the first observation into `obs` (a float64 array of
    /// `observation_dim` elements) and returns the reset info.
    ///
    /// # Errors
    /// `ValueError` for a bad `obs` array; `RatError` if the engine fails while settling.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let buf = buffers::f64_buffer(obs, "obs", self.obs_dim)?;
        let env = env_mut(&mut self.env);
        let (o, i) = py.detach(|| env.reset(seed)).map_err(BindingError::from)?;
        buffers::write(py, &buf, "obs", o.as_slice())?;
        info::reset_info(py, &i)
    }

    /// Steps with `action` (a float64 array of `action_dim` elements, in the Rust env's bounds),
    /// writes the observation into `obs` and returns `(reward, terminated, truncated, info)`.
    ///
    /// # Errors
    /// `ValueError` for bad arrays; `RatError` for an action out of range, a step before reset or
    /// after the episode ended, or an engine failure.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<(f64, bool, bool, Bound<'py, PyDict>)> {
        let mut a = [0.0; 8];
        let a = &mut a[..self.action_dim];
        buffers::read(py, action, "action", a)?;
        let buf = buffers::f64_buffer(obs, "obs", self.obs_dim)?;
        let env = env_mut(&mut self.env);
        let r = py.detach(|| step(env, a))?;
        buffers::write(py, &buf, "obs", r.observation.as_slice())?;
        let d = info::step_info(py, &r.info)?;
        Ok((r.reward, r.terminated, r.truncated, d))
    }
}

impl RustEnv {
    fn e(&mut self) -> &Env<DynBackend> {
        env_mut(&mut self.env)
    }
}

/// The env in a mutex only used through `&mut` (never locked, so never poisoned by a panic
/// elsewhere; a poisoned one is still used: the env's state is consistent between calls).
pub fn env_mut(m: &mut Mutex<Env<DynBackend>>) -> &mut Env<DynBackend> {
    match m.get_mut() {
        Ok(e) => e,
        Err(p) => p.into_inner(),
    }
}

#[cfg(test)]
mod tests {
    use super::next_seed;

    #[test]
    fn next_seeds_are_a_fixed_sequence_below_2_pow_63() {
        let mut s = 0;
        let mut seen = std::collections::HashSet::new();
        for _ in 0..1000 {
            s = next_seed(s);
            assert!(s < 1 << 63);
            assert!(seen.insert(s));
        }
        assert_eq!(next_seed(7), next_seed(7));
    }
}
