//! `rat-bench-mujoco`: the `rat-bench` CLI with the MuJoCo engine linked in (it needs
//! `libmujoco.so.3.17.0`, see `scripts/setup-venv.sh`, to start). `rat-bench` runs it in its
//! place for commands that ask for MuJoCo ([`rat_bench::engines`]); it can also be run directly.

fn main() -> std::process::ExitCode {
    rat_bench::engines::link_mujoco();
    rat_bench::app::main()
}
