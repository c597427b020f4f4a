//! The engines of a `rat-bench` process, and how the MuJoCo engine is reached without linking
//! the MuJoCo library into `rat-bench` itself.
//!
//! With the `mujoco` feature the package builds two executables from this library:
//! - `rat-bench-mujoco` calls [`link_mujoco`] first: its registry holds the MuJoCo engine, so it
//!   links `libmujoco.so.3.17.0` (found through its RUNPATH, `native/mujoco`) and cannot start
//!   without it;
//! - `rat-bench` never refers to the MuJoCo crate (its registry's MuJoCo entry is a stand-in), so
//!   the linker records no dependency on the library and it starts, prints help and runs Rapier
//!   and PyBullet without it. A command that asks for MuJoCo (its engine arguments resolved
//!   before any work starts, see [`crate::app`]) is handed over by [`hand_over_to_mujoco`]:
//!   it loads the library the way `rat-bench-mujoco` will (by soname, through the same RUNPATH) and
//!   then replaces the process by `rat-bench-mujoco` with the same arguments (`exec`: the same
//!   pid, standard streams, signals and exit code). A missing library or sibling is a typed error
//!   naming the file and `scripts/setup-venv.sh` (exit code 4, engine unavailable).
//!
//! Without the `mujoco` feature there is one executable and MuJoCo is declared missing with its
//! feature.

use crate::error::BenchError;
use rat_core::canonical::{BodySample, CanonicalScene};
use rat_core::engine::{DynCompiled, DynEngine, EngineId, Registry};
use rat_core::error::BackendError;
use rat_core::scene::CompiledScene;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// The soname of the MuJoCo library `mujoco-rs` links (MuJoCo 3.17.0): `rat-bench-mujoco`'s
/// `DT_NEEDED` entry and the name [`hand_over_to_mujoco`] loads.
pub const MUJOCO_SONAME: &str = "libmujoco.so.3.17.0";

/// The file name of the executable that links MuJoCo, next to `rat-bench`.
pub const MUJOCO_EXECUTABLE: &str = "rat-bench-mujoco";

/// What an executable that links MuJoCo provides: its engine and the MJCF export.
#[derive(Clone, Copy)]
struct LinkedMujoco {
    engine: fn() -> Arc<dyn DynEngine>,
    export_models: fn(Option<&Path>) -> Result<Vec<PathBuf>, BenchError>,
}

static LINKED: OnceLock<LinkedMujoco> = OnceLock::new();

/// Where this process runs the MuJoCo engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MujocoPlacement {
    /// This build has no MuJoCo (no `mujoco` feature).
    NotCompiled,
    /// In this process: its executable links the library ([`link_mujoco`] was called).
    Linked,
    /// In `rat-bench-mujoco`, which [`hand_over_to_mujoco`] starts in place of this process.
    HandedOver,
}

/// Links the MuJoCo engine into this process's registries and `export-models`: the first thing
/// `rat-bench-mujoco`'s `main` does (and tests of this library that run MuJoCo in process). The
/// executable that calls it needs `libmujoco.so.3.17.0` to start.
#[cfg(feature = "mujoco")]
pub fn link_mujoco() {
    let _ = LINKED.set(LinkedMujoco {
        engine: || Arc::new(rat_mujoco::MujocoEngine),
        export_models: |dir| {
            let dir = dir.map_or_else(rat_mujoco::export::default_dir, Path::to_path_buf);
            rat_mujoco::export::write_shipped(&dir).map_err(|e| match e {
                rat_mujoco::export::ExportError::Spec(e) => BenchError::Spec(e),
                rat_mujoco::export::ExportError::Model(e) => BenchError::Backend(e),
                rat_mujoco::export::ExportError::Io { path, source } => {
                    BenchError::Io { path, source }
                }
            })
        },
    });
}

/// Where this process runs MuJoCo (see the module docs).
pub fn placement() -> MujocoPlacement {
    if LINKED.get().is_some() {
        MujocoPlacement::Linked
    } else if cfg!(feature = "mujoco") {
        MujocoPlacement::HandedOver
    } else {
        MujocoPlacement::NotCompiled
    }
}

/// The engines of this process for work over `threads` worker threads, in report order (as
/// [`rat_eval::registry::builtin_for_threads`]): with MuJoCo [`HandedOver`](MujocoPlacement),
/// its entry is a stand-in that lists MuJoCo among the available engines (so `all` and the
/// defaults include it) and fails with [`BackendError::MissingDependency`] if a command reaches
/// it instead of being handed over.
pub fn registry(threads: usize) -> Registry {
    let mujoco: Option<Arc<dyn DynEngine>> = match (LINKED.get(), placement()) {
        (Some(linked), _) => Some((linked.engine)()),
        (None, MujocoPlacement::HandedOver) => Some(Arc::new(HandedOver)),
        (None, _) => None,
    };
    rat_eval::registry::builtin_with_mujoco(threads, mujoco)
}

/// Writes the generated MJCF of every shipped terrain into `dir` (default
/// `models/generated/mujoco/`), returning the files written.
///
/// # Errors
/// The export's spec, model and file errors; [`BackendError::MissingDependency`] in a process
/// that does not link MuJoCo (`rat-bench` hands `export-models` over first).
pub fn export_models(dir: Option<&Path>) -> Result<Vec<PathBuf>, BenchError> {
    match LINKED.get() {
        Some(linked) => (linked.export_models)(dir),
        None => Err(BenchError::Backend(not_in_this_process())),
    }
}

fn not_in_this_process() -> BackendError {
    BackendError::MissingDependency {
        backend: "mujoco".into(),
        what: format!(
            "the MuJoCo engine in this process (rat-bench hands commands that ask for MuJoCo to {MUJOCO_EXECUTABLE})"
        ),
        install: format!("{MUJOCO_EXECUTABLE} with the same arguments"),
    }
}

/// The registry entry of MuJoCo in a process that hands MuJoCo's commands over.
#[derive(Debug, Clone, Copy)]
struct HandedOver;

impl DynEngine for HandedOver {
    fn id(&self) -> EngineId {
        EngineId::Mujoco
    }
    fn compile(&self, _scene: &CompiledScene) -> Result<Arc<dyn DynCompiled>, BackendError> {
        Err(not_in_this_process())
    }
    fn simulate_canonical(
        &self,
        _scene: &CanonicalScene,
        _gravity_mps2: f64,
        _timestep_s: f64,
        _duration_s: f64,
    ) -> Option<Result<Vec<BodySample>, BackendError>> {
        Some(Err(not_in_this_process()))
    }
}

/// Where the executables look for the MuJoCo library: their RUNPATH (`MUJOCO_DYNAMIC_LINK_DIR`
/// at build time, `native/mujoco` of the workspace) and [`MUJOCO_SONAME`].
pub fn mujoco_library() -> PathBuf {
    match option_env!("MUJOCO_DYNAMIC_LINK_DIR") {
        Some(dir) => Path::new(dir).join(MUJOCO_SONAME),
        None => PathBuf::from(MUJOCO_SONAME),
    }
}

/// Loads the MuJoCo library by its soname, as the dynamic loader will for `rat-bench-mujoco`
/// (`LD_LIBRARY_PATH`, then the RUNPATH both executables carry, then the system's directories),
/// and unloads it.
///
/// # Errors
/// The loader's message when the library cannot be loaded.
pub fn probe_mujoco_library() -> Result<(), String> {
    let name = c"libmujoco.so.3.17.0";
    debug_assert_eq!(name.to_str(), Ok(MUJOCO_SONAME));
    // SAFETY: `name` is a NUL-terminated string; the handle is closed at once and no symbol of
    // the library is used. dlerror's string is copied before any other dl* call.
    unsafe {
        let handle = libc::dlopen(name.as_ptr(), libc::RTLD_LAZY | libc::RTLD_LOCAL);
        if handle.is_null() {
            let message = libc::dlerror();
            return Err(if message.is_null() {
                "the dynamic loader gave no reason".to_string()
            } else {
                std::ffi::CStr::from_ptr(message)
                    .to_string_lossy()
                    .into_owned()
            });
        }
        libc::dlclose(handle);
    }
    Ok(())
}

/// `rat-bench-mujoco` next to the running executable.
///
/// # Errors
/// [`BenchError::MujocoExecutable`] when the running executable cannot be found.
pub fn mujoco_executable() -> Result<PathBuf, BenchError> {
    std::env::current_exe()
        .map(|exe| exe.with_file_name(MUJOCO_EXECUTABLE))
        .map_err(|source| BenchError::MujocoExecutable {
            path: PathBuf::from(MUJOCO_EXECUTABLE),
            source,
        })
}

/// Replaces this process by `rat-bench-mujoco` with this process's arguments, after checking that
/// the MuJoCo library loads. Returns only on failure.
///
/// # Errors
/// (the returned value) [`BenchError::MujocoLibrary`] when the library cannot be loaded, naming
/// it and `scripts/setup-venv.sh`; [`BenchError::MujocoExecutable`] when `rat-bench-mujoco` is
/// missing or cannot be executed.
pub fn hand_over_to_mujoco() -> BenchError {
    if let Err(reason) = probe_mujoco_library() {
        return BenchError::MujocoLibrary {
            library: mujoco_library(),
            reason,
        };
    }
    let exe = match mujoco_executable() {
        Ok(exe) => exe,
        Err(e) => return e,
    };
    use std::os::unix::process::CommandExt;
    let source = std::process::Command::new(&exe)
        .args(std::env::args_os().skip(1))
        .exec();
    BenchError::MujocoExecutable { path: exe, source }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unlinked_process_lists_mujoco_but_never_runs_it_in_process() {
        // Unit tests of this library do not call link_mujoco.
        let r = registry(1);
        let ids: Vec<EngineId> = r.entries().iter().map(|e| e.id()).collect();
        assert_eq!(ids, EngineId::BUILTIN);
        let scene = CompiledScene::shipped("flat").unwrap();
        match placement() {
            MujocoPlacement::HandedOver => {
                assert!(r.available().contains(&EngineId::Mujoco));
                let e = r.compile(EngineId::Mujoco, &scene).err().unwrap();
                assert!(e.to_string().contains(MUJOCO_EXECUTABLE), "{e}");
                let e = BenchError::from(e);
                assert_eq!(e.exit_code(), 4, "{e}");
                let e = export_models(None).unwrap_err();
                assert_eq!(e.exit_code(), 4, "{e}");
            }
            MujocoPlacement::NotCompiled => {
                assert!(!r.available().contains(&EngineId::Mujoco));
            }
            MujocoPlacement::Linked => panic!("the unit tests never link MuJoCo"),
        }
    }

    #[test]
    fn a_missing_library_or_sibling_names_the_file_and_the_setup_script() {
        let e = BenchError::MujocoLibrary {
            library: mujoco_library(),
            reason: "cannot open shared object file".into(),
        };
        let m = e.to_string();
        assert!(
            m.contains(MUJOCO_SONAME) && m.contains("scripts/setup-venv.sh"),
            "{m}"
        );
        assert_eq!(e.exit_code(), 4);
        let e = BenchError::MujocoExecutable {
            path: PathBuf::from("x").join(MUJOCO_EXECUTABLE),
            source: std::io::Error::from_raw_os_error(libc::ENOENT),
        };
        let m = e.to_string();
        assert!(
            m.contains("x/rat-bench-mujoco") && m.contains("scripts/setup-venv.sh"),
            "{m}"
        );
        assert_eq!(e.exit_code(), 4);
    }
}
