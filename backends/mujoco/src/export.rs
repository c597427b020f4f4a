//! The generated MJCF of every shipped terrain, checked into `models/generated/mujoco/` so that
//! MuJoCo's own viewer (`python -m mujoco.viewer --mjcf=models/generated/mujoco/planks.xml`) and
//! bindings can open the exact model this backend simulates.
//!
//! The files are written by `cargo run -p rat-bench --features mujoco -- export-models` (or
//! [`write_shipped`]); this crate's tests fail when a checked-in file differs from what the specs
//! generate ([`drifted`]).

use crate::mjcf;
use rat_core::error::{BackendError, SpecError};
use rat_core::scene::CompiledScene;
use rat_core::spec::TerrainSpec;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why the shipped models could not be generated or written.
#[derive(Debug, Error)]
pub enum ExportError {
    /// A shipped spec does not load or validate.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A scene does not compile to MJCF.
    #[error(transparent)]
    Model(#[from] BackendError),
    /// A file or directory cannot be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

/// The directory of the generated files relative to the workspace root.
pub const GENERATED_DIR: &str = "models/generated/mujoco";

/// The workspace's `models/generated/mujoco` directory (from this crate's location at build time).
pub fn default_dir() -> PathBuf {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    // backends/mujoco -> the workspace root.
    crate_dir
        .parent()
        .and_then(Path::parent)
        .unwrap_or(crate_dir)
        .join(GENERATED_DIR)
}

/// `(file name, MJCF text)` for the shipped robot on every shipped terrain.
///
/// # Errors
/// [`ExportError::Spec`] when a shipped spec does not load, [`ExportError::Model`] as
/// [`mjcf`](crate::mjcf()).
pub fn shipped_models() -> Result<Vec<(String, String)>, ExportError> {
    TerrainSpec::NAMES
        .iter()
        .map(|t| {
            let scene = CompiledScene::shipped(t)?;
            Ok((format!("{t}.xml"), mjcf(&scene)?))
        })
        .collect()
}

/// Writes every shipped model into `dir` (created if needed) and returns the paths written.
///
/// # Errors
/// As [`shipped_models`]; [`ExportError::Io`] when a file cannot be written.
pub fn write_shipped(dir: &Path) -> Result<Vec<PathBuf>, ExportError> {
    let io = |p: &Path, source: std::io::Error| ExportError::Io {
        path: p.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let mut written = vec![];
    for (name, xml) in shipped_models()? {
        let path = dir.join(name);
        std::fs::write(&path, xml).map_err(|e| io(&path, e))?;
        written.push(path);
    }
    Ok(written)
}

/// The shipped models whose file in `dir` is missing or differs from what the specs generate.
///
/// # Errors
/// As [`shipped_models`].
pub fn drifted(dir: &Path) -> Result<Vec<String>, ExportError> {
    Ok(shipped_models()?
        .into_iter()
        .filter(|(name, xml)| {
            std::fs::read_to_string(dir.join(name)).ok().as_deref() != Some(xml.as_str())
        })
        .map(|(name, _)| name)
        .collect())
}
