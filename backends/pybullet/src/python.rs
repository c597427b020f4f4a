//! Starting the embedded CPython of the project's venv, once per process.
//!
//! The crate links Debian's `libpython3.11` (`PYO3_PYTHON = /usr/bin/python3` in the workspace's
//! `.cargo/config.toml`) and starts it without pyo3's `auto-initialize`: [`ensure`] configures the
//! interpreter with `executable = <venv>/bin/python3`, so CPython's own start-up finds the venv's
//! `pyvenv.cfg` exactly as when that python is run (`sys.prefix` is the venv, its
//! `site-packages` is on `sys.path`, system `dist-packages` are not), then imports `numpy` and
//! `pybullet` and checks pybullet's version. Nothing has to be set by hand.
//!
//! The venv is, in this order: `$RAT_VENV` if set; `<workspace>/.venv` of the workspace this crate
//! was built in (`RAT_WORKSPACE_DIR` from `.cargo/config.toml`, or the crate's ancestors); the
//! first `.venv` in an ancestor of the running executable.
//!
//! Every failure is a [`BackendError::MissingDependency`] (or
//! [`BackendError::VersionMismatch`]) whose message names `scripts/setup-venv.sh`.

use crate::stdio::with_c_stdout_on_stderr;
use pyo3::ffi;
use pyo3::prelude::*;
use rat_core::error::BackendError;
use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Backend name used in errors.
pub(crate) const BACKEND: &str = "pybullet";
/// The pybullet release this crate is written and validated against.
pub const PYBULLET_VERSION: &str = "3.2.7";
/// How to install what the backend needs.
pub const INSTALL_HINT: &str = "scripts/setup-venv.sh (or: /usr/bin/python3 -m venv .venv && .venv/bin/pip install pybullet==3.2.7 numpy)";
/// Environment variable that overrides the venv directory.
pub const VENV_ENV: &str = "RAT_VENV";

/// What [`ensure`] found and started.
#[derive(Debug, Clone, PartialEq)]
pub struct PythonInfo {
    /// The venv directory.
    pub venv: PathBuf,
    /// `sys.prefix` of the running interpreter.
    pub sys_prefix: String,
    /// `sys.executable`.
    pub sys_executable: String,
    /// The interpreter's version (`3.11.2`).
    pub python_version: String,
    /// The installed pybullet version (`3.2.7`).
    pub pybullet_version: String,
    /// The installed numpy version.
    pub numpy_version: String,
    /// `true` when this crate started the interpreter (venv-faithful); `false` when another
    /// component had started it and only the venv's `site-packages` was added to `sys.path`.
    pub started_here: bool,
}

fn missing(what: impl Into<String>) -> BackendError {
    BackendError::MissingDependency {
        backend: BACKEND.into(),
        what: what.into(),
        install: INSTALL_HINT.into(),
    }
}

fn has_venv(dir: &Path) -> bool {
    dir.join("pyvenv.cfg").is_file()
}

/// The venv the backend uses (see the module docs for the search order); `None` when none of the
/// candidates exists.
pub fn venv_dir() -> Option<PathBuf> {
    if let Some(v) = std::env::var_os(VENV_ENV).filter(|v| !v.is_empty()) {
        return Some(PathBuf::from(v));
    }
    let mut candidates: Vec<PathBuf> = vec![];
    if let Some(ws) = option_env!("RAT_WORKSPACE_DIR").filter(|s| !s.is_empty()) {
        candidates.push(Path::new(ws).join(".venv"));
    }
    candidates.extend(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .ancestors()
            .map(|a| a.join(".venv")),
    );
    if let Ok(exe) = std::env::current_exe() {
        candidates.extend(exe.ancestors().skip(1).map(|a| a.join(".venv")));
    }
    candidates.into_iter().find(|c| has_venv(c))
}

static SETUP: OnceLock<Result<PythonInfo, BackendError>> = OnceLock::new();

/// Starts Python for the venv and imports numpy and pybullet, once per process; later calls
/// return the cached outcome. Safe from any thread.
///
/// Never call this while attached to the interpreter (its one-time initialiser needs the GIL);
/// use [`with_python`] instead.
///
/// # Errors
/// [`BackendError::MissingDependency`] when there is no venv or numpy/pybullet do not import;
/// [`BackendError::VersionMismatch`] when the venv was made by another Python minor version than
/// the linked libpython ([`check_venv_python`]) or pybullet is not 3.2.7.
pub fn ensure() -> Result<&'static PythonInfo, BackendError> {
    SETUP.get_or_init(setup).as_ref().map_err(Clone::clone)
}

/// Runs `f` attached to the venv's interpreter, starting it first if needed.
///
/// # Errors
/// As [`ensure`].
pub fn with_python<R>(f: impl for<'py> FnOnce(Python<'py>) -> R) -> Result<R, BackendError> {
    ensure()?;
    Ok(Python::attach(f))
}

fn linked_python_version() -> String {
    // SAFETY: Py_GetVersion returns a static NUL-terminated string and may be called before
    // the interpreter is initialised.
    let v = unsafe { CStr::from_ptr(ffi::Py_GetVersion()) };
    v.to_string_lossy()
        .split_whitespace()
        .next()
        .unwrap_or("")
        .to_string()
}

fn minor(v: &str) -> String {
    v.split('.').take(2).collect::<Vec<_>>().join(".")
}

/// The Python this build links, as the workspace names it (`PYO3_PYTHON` at build time).
const LINKED_PYTHON: &str = match option_env!("PYO3_PYTHON") {
    Some(p) => p,
    None => "/usr/bin/python3",
};

/// Checks that the venv `venv` (whose `pyvenv.cfg` reads `cfg`) was made by the Python minor
/// version `linked` (the libpython this build links, e.g. `3.11.2`).
///
/// # Errors
/// [`BackendError::VersionMismatch`] naming the venv, the Python it was made with (`pyvenv.cfg`'s
/// `version` and `executable` or `home`), the one required, and the command that recreates it.
pub fn check_venv_python(venv: &Path, cfg: &str, linked: &str) -> Result<(), BackendError> {
    let field = |names: &[&str]| {
        cfg.lines()
            .filter_map(|l| l.split_once('='))
            .find(|(k, _)| names.contains(&k.trim()))
            .map(|(_, v)| v.trim().to_string())
            .filter(|v| !v.is_empty())
    };
    let version = field(&["version", "version_info"]);
    if version.as_deref().map(minor) == Some(minor(linked)) {
        return Ok(());
    }
    let made_by = match (
        &version,
        field(&["executable"]).or_else(|| field(&["home"])),
    ) {
        (Some(v), Some(exe)) => format!("Python {v} ({exe})"),
        (Some(v), None) => format!("Python {v}"),
        (None, Some(exe)) => format!("an unknown Python version ({exe})"),
        (None, None) => "an unknown Python (its pyvenv.cfg names no version)".to_string(),
    };
    let rat_python = if LINKED_PYTHON == "/usr/bin/python3" {
        String::new()
    } else {
        format!("RAT_PYTHON={LINKED_PYTHON} ")
    };
    Err(BackendError::VersionMismatch {
        backend: BACKEND.into(),
        found: format!("the venv {} made by {made_by}", venv.display()),
        expected: format!(
            "a venv made by CPython {} ({LINKED_PYTHON}, the libpython {linked} it links)",
            minor(linked)
        ),
        install: format!(
            "rm -rf {} && {rat_python}scripts/setup-venv.sh",
            venv.display()
        ),
    })
}

fn setup() -> Result<PythonInfo, BackendError> {
    let venv = venv_dir().ok_or_else(|| {
        missing(format!(
            "the project's Python venv (no .venv with pyvenv.cfg found; looked in ${VENV_ENV}, the workspace {} and the executable's ancestors)",
            option_env!("RAT_WORKSPACE_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR"))
        ))
    })?;
    let exe = venv.join("bin").join("python3");
    if !has_venv(&venv) || !exe.exists() {
        return Err(missing(format!(
            "a Python venv at {} (no pyvenv.cfg or bin/python3)",
            venv.display()
        )));
    }
    let cfg = std::fs::read_to_string(venv.join("pyvenv.cfg")).map_err(|e| {
        missing(format!(
            "a readable {} ({e})",
            venv.join("pyvenv.cfg").display()
        ))
    })?;
    check_venv_python(&venv, &cfg, &linked_python_version())?;
    // SAFETY: querying the initialisation flag has no preconditions.
    let started_here = unsafe { ffi::Py_IsInitialized() } == 0;
    if started_here {
        start_interpreter(&exe)?;
    }
    Python::attach(|py| import_modules(py, &venv, started_here))
}

fn import_modules(
    py: Python<'_>,
    venv: &Path,
    started_here: bool,
) -> Result<PythonInfo, BackendError> {
    let py_err = |e: PyErr| BackendError::Engine {
        backend: BACKEND.into(),
        message: format!("Python start-up: {e}"),
    };
    if !started_here {
        // Someone else started the interpreter: put the venv's site-packages first.
        let code = format!(
            "import sys, site\nsp = {:?} + '/lib/python%d.%d/site-packages' % sys.version_info[:2]\nif sp not in sys.path:\n    sys.path.insert(0, sp)\nsite.addsitedir(sp)\n",
            venv.display().to_string()
        );
        let code = CString::new(code)
            .map_err(|e| missing(format!("a venv path without NUL bytes ({e})")))?;
        py.run(&code, None, None).map_err(py_err)?;
    }
    let sys = py.import("sys").map_err(py_err)?;
    let attr = |name: &str| -> String {
        sys.getattr(name)
            .and_then(|v| v.str())
            .map(|s| s.to_string())
            .unwrap_or_default()
    };
    let import = |m: &str| {
        with_c_stdout_on_stderr(|| py.import(m)).map_err(|e| {
            missing(format!(
                "the Python package `{m}` in the venv {} ({e})",
                venv.display()
            ))
        })
    };
    let numpy = import("numpy")?;
    import("pybullet")?;
    let metadata = py.import("importlib.metadata").map_err(py_err)?;
    let pybullet_version: String = metadata
        .call_method1("version", ("pybullet",))
        .and_then(|v| v.extract())
        .map_err(py_err)?;
    if pybullet_version != PYBULLET_VERSION {
        return Err(BackendError::VersionMismatch {
            backend: BACKEND.into(),
            expected: format!("pybullet {PYBULLET_VERSION}"),
            found: format!("pybullet {pybullet_version}"),
            install: INSTALL_HINT.into(),
        });
    }
    Ok(PythonInfo {
        venv: venv.to_path_buf(),
        sys_prefix: attr("prefix"),
        sys_executable: attr("executable"),
        python_version: attr("version")
            .split_whitespace()
            .next()
            .unwrap_or("")
            .to_string(),
        pybullet_version,
        numpy_version: numpy
            .getattr("__version__")
            .and_then(|v| v.extract())
            .unwrap_or_default(),
        started_here,
    })
}

/// `Py_InitializeFromConfig` with `executable = <venv>/bin/python3`, no signal handlers and no
/// argv parsing; then releases the GIL so that any thread can attach.
fn start_interpreter(exe: &Path) -> Result<(), BackendError> {
    let exe_c = CString::new(exe.as_os_str().as_encoded_bytes())
        .map_err(|e| missing(format!("a venv path without NUL bytes ({e})")))?;
    // SAFETY: the PyConfig is initialised by PyConfig_InitPythonConfig before use and cleared
    // afterwards; this runs once per process (inside the OnceLock) before any other Python use,
    // and Py_IsInitialized was checked by the caller.
    unsafe {
        let mut config = std::mem::MaybeUninit::<ffi::PyConfig>::uninit();
        ffi::PyConfig_InitPythonConfig(config.as_mut_ptr());
        let mut config = config.assume_init();
        config.install_signal_handlers = 0;
        config.parse_argv = 0;
        let status =
            ffi::PyConfig_SetBytesString(&mut config, &mut config.executable, exe_c.as_ptr());
        if ffi::PyStatus_Exception(status) != 0 {
            ffi::PyConfig_Clear(&mut config);
            return Err(missing(format!(
                "a usable Python executable at {} (PyConfig rejected it)",
                exe.display()
            )));
        }
        let status = ffi::Py_InitializeFromConfig(&config);
        ffi::PyConfig_Clear(&mut config);
        if ffi::PyStatus_Exception(status) != 0 {
            let msg = if status.err_msg.is_null() {
                "unknown error".to_string()
            } else {
                CStr::from_ptr(status.err_msg)
                    .to_string_lossy()
                    .into_owned()
            };
            return Err(missing(format!(
                "a working CPython for {} (Py_InitializeFromConfig: {msg})",
                exe.display()
            )));
        }
        ffi::PyEval_SaveThread();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_venv_of_another_python_names_it_the_required_one_and_the_fix() {
        let venv = Path::new("some/where/.venv");
        let cfg = "home = /opt/py312/bin\ninclude-system-site-packages = false\nversion = 3.12.4\nexecutable = /opt/py312/bin/python3.12\ncommand = /opt/py312/bin/python3.12 -m venv some/where/.venv\n";
        let e = check_venv_python(venv, cfg, "3.11.2").unwrap_err();
        assert!(matches!(e, BackendError::VersionMismatch { .. }), "{e:?}");
        let m = e.to_string();
        for needle in [
            "the venv some/where/.venv made by Python 3.12.4 (/opt/py312/bin/python3.12)",
            "a venv made by CPython 3.11",
            "libpython 3.11.2",
            "rm -rf some/where/.venv && ",
            "scripts/setup-venv.sh",
        ] {
            assert!(m.contains(needle), "{needle:?} in {m}");
        }
        // Older venvs have `home` only, some `version_info`; a cfg without a version is named so.
        let e = check_venv_python(
            venv,
            "home = /usr/local/bin\nversion_info = 3.10.1.final.0\n",
            "3.11.2",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("Python 3.10.1.final.0 (/usr/local/bin)"), "{e}");
        let e = check_venv_python(venv, "home = /usr/bin\n", "3.11.2")
            .unwrap_err()
            .to_string();
        assert!(e.contains("an unknown Python version (/usr/bin)"), "{e}");
        // The same minor version passes, whatever the patch level.
        assert!(check_venv_python(venv, "version = 3.11.9\n", "3.11.2").is_ok());
        assert!(check_venv_python(venv, "version_info = 3.11.2.final.0\n", "3.11.2").is_ok());
    }
}
