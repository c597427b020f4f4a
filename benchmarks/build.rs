// The same RUNPATH for rat-bench's binaries, tests and benches as for the workspace root package:
// a build script's link arguments reach only its own package, so both packages run this one file.
include!("../build.rs");
