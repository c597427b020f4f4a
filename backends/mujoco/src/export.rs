//! The generated MJCF of every shipped terrain, checked into `models/generated/mujoco/` so that
//! MuJoCo's own viewer (`python -m mujoco.viewer --mjcf=models/generated/mujoco/planks.xml`) and
//! bindings can open the exact model this backend simulates.
//!
//! The files are written by `cargo run -p rat-bench --features mujoco -- export-models` (or
//! [`write_shipped`]); this crate's tests fail when a checked-in file differs from what the specs
//! generate ([`drifted`]).

use crate::mjcf;
use rat_core::error::BackendError;
use rat_core::scene::CompiledScene;
use rat_core::spec::TerrainSpec;
use std::path::{Path, PathBuf};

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
/// As [`mjcf`](crate::mjcf()).
pub fn shipped_models() -> Result<Vec<(String, String)>, BackendError> {
    TerrainSpec::NAMES
        .iter()
        .map(|t| {
            let scene = CompiledScene::shipped(t).map_err(|e| BackendError::Build {
                backend: crate::NAME.into(),
                message: e.to_string(),
            })?;
            Ok((format!("{t}.xml"), mjcf(&scene)?))
        })
        .collect()
}

/// Writes every shipped model into `dir` (created if needed) and returns the paths written.
///
/// # Errors
/// [`BackendError::Build`] when a model does not compile or a file cannot be written.
pub fn write_shipped(dir: &Path) -> Result<Vec<PathBuf>, BackendError> {
    let io = |p: &Path, e: std::io::Error| BackendError::Build {
        backend: crate::NAME.into(),
        message: format!("{}: {e}", p.display()),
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
pub fn drifted(dir: &Path) -> Result<Vec<String>, BackendError> {
    Ok(shipped_models()?
        .into_iter()
        .filter(|(name, xml)| {
            std::fs::read_to_string(dir.join(name)).ok().as_deref() != Some(xml.as_str())
        })
        .map(|(name, _)| name)
        .collect())
}
