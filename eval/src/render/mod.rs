//! Rendering of results: SVG charts ([`svg`]), Markdown tables ([`tables`]) and the files of the
//! conformance report ([`conformance`]) and the gait figures ([`gait`]). The transfer report
//! renders in [`transfer::render`](crate::transfer::render).
//!
//! Rendering only formats: every figure comes computed from [`stats`](crate::stats) and the
//! report modules, so the same results always give the same bytes.

pub mod conformance;
pub mod gait;
pub mod svg;
pub mod tables;

use crate::error::EvalError;
use std::path::Path;

/// `v` with `digits` decimals, or `-` for `None`.
pub fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

/// Creates the output directory `dir` (and its parents).
///
/// # Errors
/// [`EvalError::Io`] naming `dir`.
pub fn create_dir(dir: &Path) -> Result<(), EvalError> {
    std::fs::create_dir_all(dir).map_err(|source| EvalError::Io {
        path: dir.to_path_buf(),
        source,
    })
}
