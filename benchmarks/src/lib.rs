//! Library behind the `rat-bench` CLI: backend selection, rollouts, step benchmarks and PPO
//! training, usable from tests and other tools.
#![warn(missing_docs)]

pub mod backends;
pub mod conformance;
pub mod curves;
pub mod error;
pub mod evaluate;
pub mod gait;
pub mod plot;
pub mod report;
pub mod run;
pub mod train;
pub mod transfer;

pub use backends::BackendKind;
pub use error::BenchError;
