//! Library behind the `rat-bench` CLI: backend selection, rollouts and step benchmarks, usable
//! from tests and other tools.
#![warn(missing_docs)]

pub mod backends;
pub mod error;
pub mod report;
pub mod run;

pub use backends::BackendKind;
pub use error::BenchError;
