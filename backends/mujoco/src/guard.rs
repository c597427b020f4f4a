//! MuJoCo's fatal errors must not end the process.
//!
//! MuJoCo reports a fatal error (`mju_error`) through its log handler and expects the handler not to
//! return; its default handler, and mujoco-rs's, call `exit(1)`. This module installs a process-wide
//! handler instead. Inside [`guarded`], a fatal error unwinds out of MuJoCo's C frames (the library
//! ships unwind tables) back to [`guarded`]'s `catch_unwind`, which turns it into [`MjFatal`].
//! Unwinding through a foreign frame is only defined behaviour through a `C-unwind` ABI, so the
//! few entry points called under the guard are re-declared here with that ABI. After a fatal error
//! the `mjData` involved is reset by the caller: its arena markers are stale.
//!
//! Outside a guard (e.g. inside mujoco-rs's own safe wrappers) returning from the handler would be
//! undefined behaviour, so the handler then prints the message and exits like MuJoCo's default.
//! Every call of this crate that can raise an engine error goes through [`guarded`].
//!
//! Warnings (e.g. "Nan, Inf or huge value in QACC") are kept per thread, capped, for the
//! divergence reason of the step that raised them.

use mujoco_rs::mujoco_c::{mjData, mjLogMessage, mjModel, mjtLogLevel};
use mujoco_rs::wrappers::mj_logging::MjLogMessage;
use std::cell::{Cell, RefCell};
use std::sync::Once;

/// A fatal MuJoCo error caught by [`guarded`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MjFatal(pub String);

/// `C-unwind` re-declarations of the MuJoCo functions called under [`guarded`].
pub(crate) mod ffi {
    use super::{mjData, mjLogMessage, mjModel};
    pub type Handler = Option<unsafe extern "C-unwind" fn(*const mjLogMessage)>;
    #[allow(clashing_extern_declarations)]
    unsafe extern "C-unwind" {
        pub fn mj_step(m: *const mjModel, d: *mut mjData);
        pub fn mj_forward(m: *const mjModel, d: *mut mjData);
        pub fn mj_kinematics(m: *const mjModel, d: *mut mjData);
        pub fn mj_resetData(m: *const mjModel, d: *mut mjData);
        pub fn mj_setState(m: *const mjModel, d: *mut mjData, state: *const f64, sig: i32);
        pub fn mj_getState(m: *const mjModel, d: *const mjData, state: *mut f64, sig: i32);
        #[cfg(test)]
        pub fn mju_error(msg: *const std::ffi::c_char, ...);
        pub fn mju_setLogHandler(h: Handler) -> Handler;
    }
}

/// Most warnings kept per thread between two [`take_warnings`] calls.
const MAX_WARNINGS: usize = 16;

thread_local! {
    static DEPTH: Cell<u32> = const { Cell::new(0) };
    static WARNINGS: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
}

fn text_of(m: &MjLogMessage) -> String {
    let mut text = match m.func() {
        Some(f) if !f.is_empty() => format!("{f}: {}", m.subject()),
        _ => m.subject().to_string(),
    };
    if let Some(b) = m.body().filter(|b| !b.is_empty()) {
        text.push_str(": ");
        text.push_str(b);
    }
    text
}

unsafe extern "C-unwind" fn handler(raw: *const mjLogMessage) {
    // SAFETY: MuJoCo passes a valid message that lives for the duration of the call.
    let m: &MjLogMessage = unsafe { &*raw };
    // Formatting panics on non-UTF-8 text; never let that escape outside a guard.
    let text = std::panic::catch_unwind(|| text_of(m))
        .unwrap_or_else(|_| "<MuJoCo message that is not UTF-8>".into());
    let level = std::panic::catch_unwind(|| m.level()).unwrap_or(mjtLogLevel::mjLOG_ERROR);
    match level {
        mjtLogLevel::mjLOG_ERROR => {
            if DEPTH.with(Cell::get) > 0 {
                // resume_unwind skips the panic hook: no "thread panicked" message.
                std::panic::resume_unwind(Box::new(MjFatal(text)));
            }
            eprintln!("rat-mujoco: fatal MuJoCo error outside a guarded call: {text}");
            std::process::exit(1);
        }
        mjtLogLevel::mjLOG_WARNING => WARNINGS.with(|w| {
            let mut w = w.borrow_mut();
            if w.len() < MAX_WARNINGS {
                w.push(text);
            }
        }),
        _ => {}
    }
}

static INSTALL: Once = Once::new();

/// Installs the handler (idempotent, process-wide). It replaces MuJoCo's default handler, which
/// would also write `MUJOCO_LOG.TXT` into the working directory.
pub(crate) fn install() {
    INSTALL.call_once(|| {
        // SAFETY: the handler has the signature MuJoCo expects; it is a plain function.
        unsafe { ffi::mju_setLogHandler(Some(handler)) };
    });
}

/// Takes the warnings MuJoCo logged on this thread since the last call.
pub(crate) fn take_warnings() -> Vec<String> {
    WARNINGS.with(|w| std::mem::take(&mut *w.borrow_mut()))
}

/// Discards this thread's logged warnings without allocating.
pub(crate) fn clear_warnings() {
    WARNINGS.with(|w| w.borrow_mut().clear());
}

/// Runs `f`, turning a MuJoCo fatal error raised inside it into `Err(MjFatal)`. Only MuJoCo
/// functions declared in [`ffi`] may raise inside `f`.
#[inline]
pub(crate) fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, MjFatal> {
    DEPTH.with(|d| d.set(d.get() + 1));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    DEPTH.with(|d| d.set(d.get() - 1));
    r.map_err(|payload| match payload.downcast::<MjFatal>() {
        Ok(e) => *e,
        // A genuine Rust panic: let it continue.
        Err(p) => std::panic::resume_unwind(p),
    })
}

/// Raises a real `mju_error` with `message` under the guard (for tests of the error path).
#[cfg(test)]
pub(crate) fn raise(message: &str) -> Result<(), MjFatal> {
    install();
    let c =
        std::ffi::CString::new(message.replace('%', "%%").replace('\0', " ")).unwrap_or_default();
    guarded(|| {
        // SAFETY: a NUL-terminated format string without conversions.
        unsafe { ffi::mju_error(c.as_ptr()) }
    })
}
