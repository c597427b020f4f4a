//! Gives the extension module a RUNPATH to the MuJoCo library of the venv it is installed into:
//! the extension lives in `site-packages/rat_locomotion/`, the `mujoco` wheel's
//! `libmujoco.so.3.17.0` in `site-packages/mujoco/`, so `$ORIGIN/../mujoco` finds it wherever the
//! venv is. (`rat-mujoco`'s own RUNPATH covers only that crate's tests.)
fn main() {
    println!("cargo::rustc-link-arg-cdylib=-Wl,-rpath,$ORIGIN/../mujoco");
    println!("cargo::rerun-if-changed=build.rs");
}
