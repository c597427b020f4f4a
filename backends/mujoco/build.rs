//! Checks that the MuJoCo 3.17.0 library that `scripts/setup-venv.sh` links into `native/mujoco/`
//! is there, and gives this crate's own tests, doctests, benches and examples a RUNPATH to it.
//!
//! mujoco-rs links `-lmujoco` from `MUJOCO_DYNAMIC_LINK_DIR`, which `.cargo/config.toml` sets to
//! the absolute path of `native/mujoco`; `native/mujoco/libmujoco.so` is a committed linker script
//! naming `libmujoco.so.3.17.0`, the SONAME the dynamic loader looks for at run time.
use std::path::PathBuf;

const VERSION: &str = "3.17.0";
const FIX: &str = "run `scripts/setup-venv.sh` from the workspace root: it installs mujoco==3.17.0 into .venv \
                   and links native/mujoco/libmujoco.so.3.17.0 to the wheel's library";

fn fail(message: String) -> ! {
    // `cargo::error` prints a clean `error:` line, without a panic and its backtrace.
    println!("cargo::error={message}");
    std::process::exit(1);
}

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR").map(PathBuf::from) else {
        fail(format!(
            "MUJOCO_DYNAMIC_LINK_DIR is not set; it comes from the workspace's .cargo/config.toml, so run cargo \
             from inside the workspace. If the MuJoCo library is missing, {FIX}."
        ));
    };
    let lib = dir.join(format!("libmujoco.so.{VERSION}"));
    // While the file is missing this makes cargo re-run the script on every build, so a deleted
    // venv is reported here rather than as the linker's `unable to find library -lmujoco`.
    println!("cargo::rerun-if-changed={}", lib.display());
    if !lib.is_file() {
        fail(format!(
            "MuJoCo {VERSION} library not found: {} is missing or a dangling link; {FIX}.",
            lib.display()
        ));
    }
    let Some(d) = dir.to_str() else {
        fail(format!(
            "MUJOCO_DYNAMIC_LINK_DIR {} is not UTF-8",
            dir.display()
        ));
    };
    if d.contains(',') {
        fail(format!(
            "MUJOCO_DYNAMIC_LINK_DIR {d} contains a comma, which -Wl,-rpath cannot carry"
        ));
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{d}");
}
