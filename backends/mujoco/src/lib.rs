//! MuJoCo 3.17 backend of the rat-robot locomotion library, through FFI (mujoco-rs 7.0.0).
//!
//! MuJoCo is the engine the paper used; this backend is the reference the other engines are
//! compared with.
//!
//! - [`mjcf`] compiles a [`Scene`](rat_core::spec::Scene) (robot spec through
//!   [`RobotModel`](rat_core::model::RobotModel), terrain spec) into MJCF text, loaded from memory;
//!   [`export`] writes it to `models/generated/mujoco/` for MuJoCo's own viewer and bindings.
//! - [`MujocoModel`] is one compiled, read-only `mjModel` with every address the backend needs
//!   resolved once; share it in an [`Arc`](std::sync::Arc) between many [`MujocoBackend`]s (one
//!   `mjData` each) so K parallel environments compile once.
//! - [`MujocoBackend`] implements [`PhysicsBackend`](rat_core::PhysicsBackend): step, sense,
//!   snapshot and restore through `mjData`, with MuJoCo's instability warnings and non-finite state
//!   reported as [`BackendError::Diverged`]. MuJoCo's fatal
//!   errors never end the process: they become [`BackendError::Engine`].
//!
//! The first model or backend built installs a process-wide MuJoCo log handler (replacing
//! MuJoCo's default, which also writes `MUJOCO_LOG.TXT`, and mujoco-rs's logging hook, which must
//! not be installed alongside): fatal errors inside this crate's calls become typed errors,
//! warnings feed the divergence reasons.
//!
//! The library comes from the PyPI wheel `mujoco==3.17.0`, installed into the workspace's `.venv`
//! and linked into `native/mujoco/` by `scripts/setup-venv.sh`; the build finds it through
//! `.cargo/config.toml` and embeds its directory as the binaries' RUNPATH.
//!
//! ```
//! use rat_core::PhysicsBackend;
//! use rat_core::scene::CompiledScene;
//! let scene = CompiledScene::shipped("flat").unwrap();
//! let backend = rat_mujoco::MujocoBackend::new(&scene).unwrap();
//! let mut env = rat_core::Env::new(backend, &scene);
//! env.reset(0).unwrap();
//! let out = env.step(&[1.0; 4]).unwrap();
//! assert!(!out.terminated);
//! assert_eq!(env.backend().name(), "mujoco");
//! ```
#![warn(missing_docs)]

mod backend;
pub mod canonical;
mod engine;
pub mod export;
mod guard;
mod mjcf;
mod model;
pub mod names;

pub use backend::{MujocoBackend, MujocoSnapshot};
pub use engine::MujocoEngine;
pub use mjcf::{TOUCH_SITE_SCALE, contact, mjcf};
pub use model::MujocoModel;
pub use mujoco_rs;

use rat_core::error::BackendError;

/// The backend's name, as [`PhysicsBackend::name`](rat_core::PhysicsBackend::name) returns it.
pub const NAME: &str = "mujoco";

/// The MuJoCo version these bindings are generated for.
pub const MUJOCO_VERSION: &str = "3.17.0";

/// The command that installs the right MuJoCo library.
pub const INSTALL_HINT: &str = "scripts/setup-venv.sh (from the workspace root; installs mujoco==3.17.0 into .venv and links native/mujoco/libmujoco.so.3.17.0)";

/// The loaded MuJoCo library's version as MuJoCo reports it (e.g. `"3.17.0"`).
pub fn runtime_version() -> &'static str {
    mujoco_rs::mujoco_version()
}

/// Checks that the MuJoCo library loaded at run time is the version the bindings were generated
/// for. mujoco-rs itself would panic on a mismatch when a model is loaded; [`MujocoModel::new`]
/// calls this first.
///
/// # Errors
/// [`BackendError::VersionMismatch`] naming both versions and [`INSTALL_HINT`].
pub fn check_runtime() -> Result<(), BackendError> {
    // SAFETY: a pure query of the loaded library.
    let linked = unsafe { mujoco_rs::mujoco_c::mj_version() };
    check_version(
        linked,
        mujoco_rs::mujoco_c::mjVERSION_HEADER,
        runtime_version(),
    )
}

fn check_version(linked: i32, header: u32, linked_text: &str) -> Result<(), BackendError> {
    if u32::try_from(linked).ok() == Some(header) {
        Ok(())
    } else {
        Err(BackendError::VersionMismatch {
            backend: NAME.to_string(),
            expected: format!("MuJoCo {MUJOCO_VERSION} (header version {header})"),
            found: format!("MuJoCo {linked_text} (library version {linked})"),
            install: INSTALL_HINT.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loaded_library_is_3_17() {
        check_runtime().unwrap();
        assert_eq!(runtime_version(), MUJOCO_VERSION);
    }

    #[test]
    fn a_version_mismatch_is_a_typed_error() {
        match check_version(3016000, 3017000, "3.16.0").unwrap_err() {
            BackendError::VersionMismatch {
                expected,
                found,
                install,
                ..
            } => {
                assert!(
                    expected.contains("3.17.0") && found.contains("3.16.0"),
                    "{expected} / {found}"
                );
                assert!(install.contains("scripts/setup-venv.sh"));
            }
            e => panic!("{e}"),
        }
        assert!(check_version(-1, 3017000, "?").is_err());
    }
}
