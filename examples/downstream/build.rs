// The RUNPATH to the workspace's MuJoCo library when the `mujoco` feature links it (a build
// script's link arguments reach only its own package): the root package's script, shared.
include!("../../build.rs");
