//! Python bindings of the rat-robot locomotion library: the extension module
//! `rat_locomotion._native` under the Python package `rat_locomotion`
//! (`bindings/python/python/rat_locomotion/`), which wraps it as Gymnasium envs.
//!
//! - [`env::RustEnv`]: one Rust env; observations are written into a numpy array the caller
//!   passes, the physics runs with the GIL released;
//! - [`vector::RustVecEnv`]: K envs on K Rust threads, Gymnasium 1.x's next-step autoreset;
//! - [`reference`](mod@reference): Rust-side rollouts and timings for the tests and benchmarks;
//! - [`library`]: policy files, the PPO trainer, evaluation and transfer, returning plain data.
//!
//! The extension runs inside a Python process: the PyBullet engine attaches to the running
//! interpreter (it starts one only when none is running), and every call into the physics
//! releases the GIL first.
#![warn(missing_docs)]

pub mod buffers;
pub mod env;
pub mod error;
pub mod info;
pub mod library;
pub mod reference;
pub mod scene;
pub mod sweep;
pub mod vector;

use pyo3::prelude::*;

/// The seed of the episode after one seeded with `seed` (what a reset without a seed uses).
#[pyfunction]
fn next_seed(seed: u64) -> u64 {
    env::next_seed(seed)
}

/// The engines compiled into this build, by name, in report order.
#[pyfunction]
fn engines() -> Vec<&'static str> {
    rat_eval::registry::builtin()
        .available()
        .into_iter()
        .map(|e| e.name())
        .collect()
}

/// The shipped terrains' names.
#[pyfunction]
fn terrains() -> Vec<&'static str> {
    rat_core::spec::TerrainSpec::NAMES.to_vec()
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("RatError", m.py().get_type::<error::RatError>())?;
    m.add_class::<env::RustEnv>()?;
    m.add_class::<vector::RustVecEnv>()?;
    m.add_class::<library::Policy>()?;
    m.add_function(wrap_pyfunction!(next_seed, m)?)?;
    m.add_function(wrap_pyfunction!(engines, m)?)?;
    m.add_function(wrap_pyfunction!(terrains, m)?)?;
    m.add_function(wrap_pyfunction!(reference::reference_rollout, m)?)?;
    m.add_function(wrap_pyfunction!(reference::time_rust_steps, m)?)?;
    library::register(m)?;
    Ok(())
}
