//! `RustVecEnv`: K Rust envs stepped on K Rust threads with the GIL released, with Gymnasium
//! 1.x's next-step autoreset.
//!
//! Autoreset (`AutoresetMode.NEXT_STEP`, Gymnasium 1.x's default): when env `i` ends an episode
//! (terminated or truncated) in step `t`, its observation and info of step `t` are the episode's
//! last ones; in step `t + 1` its action is ignored, it is reset with the next seed of its
//! sequence ([`next_seed`]) and returns the first observation of the new episode with reward 0,
//! `terminated = truncated = false` and the reset info.
//!
//! PyBullet simulations run in worker processes (one per env, `Placement::Worker`), so the
//! threads step them in parallel.

use crate::buffers;
use crate::env::next_seed;
use crate::error::{BindingError, Result};
use crate::info;
use crate::scene::SceneArgs;
use pyo3::prelude::*;
use pyo3::types::PyList;
use rat_core::engine::DynBackend;
use rat_core::env::{Env, MAX_OBSERVATION, ResetInfo, StepResult};
use std::sync::Mutex;

/// What one env did in one vector step.
enum Outcome {
    /// Stepped with the action.
    Stepped(Box<StepResult>),
    /// Reset (autoreset, or `reset`).
    Reset([f64; MAX_OBSERVATION], Box<ResetInfo>),
}

struct Slot {
    env: Env<DynBackend>,
    /// The seed of the running episode.
    seed: u64,
    /// The episode ended in the previous step: the next step resets.
    needs_reset: bool,
    outcome: Option<Result<Outcome>>,
}

impl Slot {
    fn reset(&mut self, seed: u64) -> Result<Outcome> {
        self.seed = seed;
        self.needs_reset = false;
        let (o, i) = self.env.reset(seed)?;
        let mut obs = [0.0; MAX_OBSERVATION];
        obs[..o.len()].copy_from_slice(o.as_slice());
        Ok(Outcome::Reset(obs, Box::new(i)))
    }

    fn step(&mut self, action: &[f64]) -> Result<Outcome> {
        if self.needs_reset {
            return self.reset(next_seed(self.seed));
        }
        let r = self.env.step(action)?;
        self.needs_reset = r.terminated || r.truncated;
        Ok(Outcome::Stepped(Box::new(r)))
    }
}

/// Runs `f` on every slot, the slots spread over one thread each (the caller's thread takes the
/// first).
fn par_each(slots: &mut [Slot], f: &(dyn Fn(usize, &mut Slot) + Sync)) {
    std::thread::scope(|s| {
        let mut it = slots.iter_mut().enumerate();
        let first = it.next();
        for (i, slot) in it {
            s.spawn(move || f(i, slot));
        }
        if let Some((i, slot)) = first {
            f(i, slot);
        }
    });
}

/// K Rust envs of one scene on one engine.
#[pyclass(module = "rat_locomotion._native")]
pub struct RustVecEnv {
    /// In a mutex for `Sync` only: used through `&mut self` (`get_mut`, no locking).
    slots: Mutex<Vec<Slot>>,
    action_dim: usize,
    obs_dim: usize,
    max_steps: u64,
}

fn take(slot: &mut Slot) -> Result<Outcome> {
    slot.outcome.take().unwrap_or_else(|| {
        Err(BindingError::Argument {
            field: "vector env",
            value: "a slot without an outcome".into(),
            expected: "every env stepped".into(),
        })
    })
}

#[pymethods]
impl RustVecEnv {
    /// `num_envs` envs of the scene (arguments as `RustEnv`); PyBullet in worker processes.
    ///
    /// # Errors
    /// `ValueError` for `num_envs = 0`; `RatError` as `RustEnv`.
    #[new]
    #[pyo3(signature = (num_envs, engine, terrain, robot=None, env=None, action_space=None))]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        engine: String,
        terrain: String,
        robot: Option<String>,
        env: Option<String>,
        action_space: Option<String>,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(BindingError::Argument {
                field: "num_envs",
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
        let slots = py.detach(|| -> Result<Vec<Slot>> {
            let registry = rat_eval::registry::builtin_for_threads(num_envs.max(2));
            let compiled = args.compile(&registry)?;
            (0..num_envs)
                .map(|_| {
                    Ok(Slot {
                        env: compiled.env()?,
                        seed: 0,
                        needs_reset: true,
                        outcome: None,
                    })
                })
                .collect()
        })?;
        let space = slots[0].env.action_space();
        let max_steps = slots[0].env.max_steps();
        Ok(RustVecEnv {
            slots: Mutex::new(slots),
            action_dim: space.action_dim(),
            obs_dim: space.observation_dim(),
            max_steps,
        })
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&mut self) -> usize {
        self.s().len()
    }

    /// Numbers per action (4 or 8).
    #[getter]
    fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Numbers per observation (12 or 16).
    #[getter]
    fn observation_dim(&self) -> usize {
        self.obs_dim
    }

    /// `"hierarchical"` or `"joint"`.
    #[getter]
    fn action_space(&mut self) -> &'static str {
        self.s()[0].env.action_space().name()
    }

    /// The action bounds `(low, high)`.
    #[getter]
    fn action_bounds(&mut self) -> (f64, f64) {
        self.s()[0].env.action_space().action_bounds()
    }

    /// RL steps after which an episode is truncated.
    #[getter]
    fn max_steps(&self) -> u64 {
        self.max_steps
    }

    /// Resets every env, env `i` with `seeds[i]`, writing the observations into `obs` (float64,
    /// `num_envs x observation_dim`); returns the reset infos (one dict per env).
    ///
    /// # Errors
    /// `ValueError` for a wrong number of seeds or a bad array; `RatError` from an engine.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<u64>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyList>> {
        let n = self.s().len();
        if seeds.len() != n {
            return Err(BindingError::Argument {
                field: "seeds",
                value: format!("{} seeds", seeds.len()),
                expected: format!("{n} (one per env)"),
            }
            .into());
        }
        let od = self.obs_dim;
        let buf = buffers::f64_buffer(obs, "obs", n * od)?;
        let slots = self.s();
        py.detach(|| {
            par_each(slots, &|i, s| {
                let o = s.reset(seeds[i]);
                s.outcome = Some(o);
            })
        });
        let infos = PyList::empty(py);
        let mut all = vec![0.0; n * od];
        for (i, slot) in slots.iter_mut().enumerate() {
            match take(slot)? {
                Outcome::Reset(o, ri) => {
                    all[i * od..(i + 1) * od].copy_from_slice(&o[..od]);
                    infos.append(info::reset_info(py, &ri)?)?;
                }
                Outcome::Stepped(_) => unreachable_outcome()?,
            }
        }
        buffers::write(py, &buf, "obs", &all)?;
        Ok(infos)
    }

    /// Steps every env with its row of `actions` (float64, `num_envs x action_dim`), with
    /// next-step autoreset (module docs); writes observations into `obs` (float64,
    /// `num_envs x observation_dim`), rewards into `rewards` (float64, `num_envs`), and returns
    /// `(terminated, truncated, infos)`: two lists of bools and one of `(kind, info)` with kind
    /// `"step"` or `"reset"`.
    ///
    /// # Errors
    /// `ValueError` for bad arrays; `RatError` for an action out of range or an engine failure.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        obs: &Bound<'py, PyAny>,
        rewards: &Bound<'py, PyAny>,
    ) -> PyResult<(Vec<bool>, Vec<bool>, Bound<'py, PyList>)> {
        let ad = self.action_dim;
        let od = self.obs_dim;
        let n = self.s().len();
        let mut a = vec![0.0; n * ad];
        buffers::read(py, actions, "actions", &mut a)?;
        let obs_buf = buffers::f64_buffer(obs, "obs", n * od)?;
        let rew_buf = buffers::f64_buffer(rewards, "rewards", n)?;
        let slots = self.s();
        py.detach(|| {
            par_each(slots, &|i, s| {
                let o = s.step(&a[i * ad..(i + 1) * ad]);
                s.outcome = Some(o);
            })
        });
        let mut term = vec![false; n];
        let mut trunc = vec![false; n];
        let mut all = vec![0.0; n * od];
        let mut rew = vec![0.0; n];
        let infos = PyList::empty(py);
        for (i, slot) in slots.iter_mut().enumerate() {
            match take(slot)? {
                Outcome::Stepped(r) => {
                    all[i * od..(i + 1) * od].copy_from_slice(r.observation.as_slice());
                    rew[i] = r.reward;
                    term[i] = r.terminated;
                    trunc[i] = r.truncated;
                    infos.append(("step", info::step_info(py, &r.info)?))?;
                }
                Outcome::Reset(o, ri) => {
                    all[i * od..(i + 1) * od].copy_from_slice(&o[..od]);
                    infos.append(("reset", info::reset_info(py, &ri)?))?;
                }
            }
        }
        buffers::write(py, &obs_buf, "obs", &all)?;
        buffers::write(py, &rew_buf, "rewards", &rew)?;
        Ok((term, trunc, infos))
    }
}

impl RustVecEnv {
    fn s(&mut self) -> &mut Vec<Slot> {
        match self.slots.get_mut() {
            Ok(s) => s,
            Err(p) => p.into_inner(),
        }
    }
}

fn unreachable_outcome() -> Result<()> {
    Err(BindingError::Argument {
        field: "vector env",
        value: "a step outcome after reset".into(),
        expected: "a reset outcome".into(),
    })
}
