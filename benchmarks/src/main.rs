//! `rat-bench`: rollouts, step benchmarks, training and reports for the rat robot on every engine
//! ([`rat_bench::app`]). Built with the `mujoco` feature, it does not link the MuJoCo library: it
//! hands commands that ask for MuJoCo to its sibling `rat-bench-mujoco` ([`rat_bench::engines`]).

fn main() -> std::process::ExitCode {
    rat_bench::app::main()
}
