// The same RUNPATH for rat-eval's tests and doctests as for the workspace root package: a build
// script's link arguments reach only its own package, so every package that links MuJoCo runs this
// one file.
include!("../build.rs");
