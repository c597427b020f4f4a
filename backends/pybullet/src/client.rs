//! One pybullet DIRECT physics client and the cached callables the hot path uses.
//!
//! Every call passes the client id, positionally on the hot path (a kwargs dict costs about twice
//! as much). Bound functions are looked up once and kept as `Py<PyAny>`. The client disconnects
//! when dropped.

use crate::python::BACKEND;
use crate::stdio::with_c_stdout_on_stderr;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rat_core::error::BackendError;
use std::io::Write;

/// A `PyDict` of keyword arguments, as `Result<_, BackendError>`.
macro_rules! kwargs {
    ($py:expr; $($k:literal => $v:expr),* $(,)?) => {{
        let d = pyo3::types::PyDict::new($py);
        #[allow(unused_mut)]
        let mut filled: pyo3::PyResult<()> = Ok(());
        $(
            if filled.is_ok() {
                filled = d.set_item($k, $v);
            }
        )*
        filled.map(|_| d).map_err($crate::client::engine_err("building keyword arguments"))
    }};
}
pub(crate) use kwargs;

/// A Python error as a backend engine error, with what was being done.
pub(crate) fn engine_err(what: &str) -> impl Fn(PyErr) -> BackendError + '_ {
    move |e| BackendError::Engine {
        backend: BACKEND.into(),
        message: format!("{what}: {e}"),
    }
}

/// pybullet constants of this build.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Constants {
    pub position_control: i32,
    pub velocity_control: i32,
    pub torque_control: i32,
    pub geom_plane: i32,
    pub geom_box: i32,
    pub geom_cylinder: i32,
    pub urdf_use_inertia_from_file: i32,
}

/// Cached bound functions of the `pybullet` module.
pub(crate) struct Functions {
    pub step: Py<PyAny>,
    pub get_joint_states: Py<PyAny>,
    pub set_joint_motor_control_array: Py<PyAny>,
    pub get_base_velocity: Py<PyAny>,
    pub get_base_pose: Py<PyAny>,
    pub get_contact_points: Py<PyAny>,
    pub save_state: Py<PyAny>,
    pub restore_state: Py<PyAny>,
    pub remove_state: Py<PyAny>,
    pub reset_base_pose: Py<PyAny>,
    pub reset_base_velocity: Py<PyAny>,
    pub reset_joint_state: Py<PyAny>,
    pub set_collision_filter: Py<PyAny>,
}

/// A connected DIRECT client.
pub(crate) struct Client {
    pub module: Py<PyModule>,
    pub cid: i32,
    pub fns: Functions,
    pub c: Constants,
}

impl Client {
    /// Connects a new DIRECT client with pybullet's file cache off (a reused path, as memfd
    /// descriptors are, would otherwise load the previous file's content).
    pub fn connect(py: Python<'_>) -> Result<Client, BackendError> {
        let p = py
            .import("pybullet")
            .map_err(engine_err("import pybullet"))?;
        let err = engine_err("connecting a DIRECT client");
        let direct: i32 = p
            .getattr("DIRECT")
            .and_then(|v| v.extract())
            .map_err(&err)?;
        let cid: i32 = with_c_stdout_on_stderr(|| p.call_method1("connect", (direct,)))
            .and_then(|v| v.extract())
            .map_err(&err)?;
        if cid < 0 {
            return Err(BackendError::Engine {
                backend: BACKEND.into(),
                message: "pybullet.connect(DIRECT) returned -1".into(),
            });
        }
        let f = |name: &str| -> Result<Py<PyAny>, BackendError> {
            p.getattr(name)
                .map(Bound::unbind)
                .map_err(engine_err("looking up pybullet functions"))
        };
        let k = |name: &str| -> Result<i32, BackendError> {
            p.getattr(name)
                .and_then(|v| v.extract())
                .map_err(engine_err("looking up pybullet constants"))
        };
        let client = Client {
            fns: Functions {
                step: f("stepSimulation")?,
                get_joint_states: f("getJointStates")?,
                set_joint_motor_control_array: f("setJointMotorControlArray")?,
                get_base_velocity: f("getBaseVelocity")?,
                get_base_pose: f("getBasePositionAndOrientation")?,
                get_contact_points: f("getContactPoints")?,
                save_state: f("saveState")?,
                restore_state: f("restoreState")?,
                remove_state: f("removeState")?,
                reset_base_pose: f("resetBasePositionAndOrientation")?,
                reset_base_velocity: f("resetBaseVelocity")?,
                reset_joint_state: f("resetJointState")?,
                set_collision_filter: f("setCollisionFilterGroupMask")?,
            },
            c: Constants {
                position_control: k("POSITION_CONTROL")?,
                velocity_control: k("VELOCITY_CONTROL")?,
                torque_control: k("TORQUE_CONTROL")?,
                geom_plane: k("GEOM_PLANE")?,
                geom_box: k("GEOM_BOX")?,
                geom_cylinder: k("GEOM_CYLINDER")?,
                urdf_use_inertia_from_file: k("URDF_USE_INERTIA_FROM_FILE")?,
            },
            module: p.unbind(),
            cid,
        };
        client.call_kw(
            py,
            "setPhysicsEngineParameter",
            (),
            &kwargs!(py; "enableFileCaching" => 0)?,
        )?;
        Ok(client)
    }

    /// `pybullet.<name>(*args, **kwargs, physicsClientId=cid)` with C stdout kept off stdout
    /// (for set-up calls, not the hot path).
    pub fn call_kw<'py>(
        &self,
        py: Python<'py>,
        name: &str,
        args: impl pyo3::call::PyCallArgs<'py>,
        kw: &Bound<'py, PyDict>,
    ) -> Result<Bound<'py, PyAny>, BackendError> {
        let err = engine_err(name);
        kw.set_item("physicsClientId", self.cid).map_err(&err)?;
        let f = self.module.bind(py).getattr(name).map_err(&err)?;
        with_c_stdout_on_stderr(|| f.call(args, Some(kw))).map_err(&err)
    }

    /// Loads URDF text. pybullet only loads from a path: the text goes into an anonymous memory
    /// file read through `/proc/self/fd/N` (nothing on disk), or, where that is unavailable, a
    /// private temporary file removed right after loading.
    pub fn load_urdf_text(
        &self,
        py: Python<'_>,
        text: &str,
        position: [f64; 3],
        orientation: [f64; 4],
    ) -> Result<i32, BackendError> {
        let load = |path: &str| -> Result<i32, BackendError> {
            let kw = kwargs!(py;
                "basePosition" => position,
                "baseOrientation" => orientation,
                "useFixedBase" => false,
                "flags" => self.c.urdf_use_inertia_from_file,
            )?;
            self.call_kw(py, "loadURDF", (path,), &kw)?
                .extract()
                .map_err(engine_err("loadURDF result"))
        };
        // SAFETY: memfd_create with a static NUL-terminated name; the fd is owned by `file`.
        let fd = unsafe { libc::memfd_create(c"rat-pybullet.urdf".as_ptr(), libc::MFD_CLOEXEC) };
        if fd >= 0 {
            use std::os::fd::FromRawFd;
            // SAFETY: `fd` is a fresh descriptor returned above, owned from here on.
            let mut file = unsafe { std::fs::File::from_raw_fd(fd) };
            if file
                .write_all(text.as_bytes())
                .and_then(|_| file.flush())
                .is_ok()
            {
                return load(&format!("/proc/self/fd/{fd}"));
            }
        }
        static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let path =
            std::env::temp_dir().join(format!("rat-pybullet-{}-{n}.urdf", std::process::id()));
        std::fs::write(&path, text).map_err(|e| BackendError::Build {
            backend: BACKEND.into(),
            message: format!("cannot write the URDF to {}: {e}", path.display()),
        })?;
        let out = load(&path.to_string_lossy());
        let _ = std::fs::remove_file(&path);
        out
    }

    /// `getJointStates` for the cached joint tuple: `(q, qdot, applied motor torque)` per joint.
    #[inline]
    pub fn joint_states(
        &self,
        py: Python<'_>,
        body: i32,
        joints: &Bound<'_, PyTuple>,
        out: &mut [[f64; 3]],
    ) -> PyResult<()> {
        let r = self
            .fns
            .get_joint_states
            .bind(py)
            .call1((body, joints, self.cid))?;
        let states = r.cast::<PyTuple>()?;
        for (i, o) in out.iter_mut().enumerate() {
            let s = states.get_borrowed_item(i)?;
            let s = s.cast::<PyTuple>()?;
            *o = [
                s.get_borrowed_item(0)?.extract()?,
                s.get_borrowed_item(1)?.extract()?,
                s.get_borrowed_item(3)?.extract()?,
            ];
        }
        Ok(())
    }

    /// Disconnects (errors ignored: the client may already be gone at process exit).
    fn disconnect(&self) {
        let _ = Python::try_attach(|py| {
            let _ = self.module.bind(py).call_method1("disconnect", (self.cid,));
        });
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        self.disconnect();
    }
}

/// Reads a Python 3-sequence of floats.
#[inline]
pub(crate) fn vec3(t: &Bound<'_, PyAny>) -> PyResult<[f64; 3]> {
    let t = t.cast::<PyTuple>()?;
    Ok([
        t.get_borrowed_item(0)?.extract()?,
        t.get_borrowed_item(1)?.extract()?,
        t.get_borrowed_item(2)?.extract()?,
    ])
}

/// Reads a Python 4-sequence of floats.
#[inline]
pub(crate) fn vec4(t: &Bound<'_, PyAny>) -> PyResult<[f64; 4]> {
    let t = t.cast::<PyTuple>()?;
    Ok([
        t.get_borrowed_item(0)?.extract()?,
        t.get_borrowed_item(1)?.extract()?,
        t.get_borrowed_item(2)?.extract()?,
        t.get_borrowed_item(3)?.extract()?,
    ])
}
