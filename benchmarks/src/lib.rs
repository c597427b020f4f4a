//! The `rat-bench` CLI as a library: one module per command ([`cli`]), the training driver
//! ([`train`]) and the CLI's errors with their exit codes ([`error`]). Evaluations and reports
//! live in [`rat_eval`].
#![warn(missing_docs)]

pub mod app;
pub mod cli;
pub mod engines;
pub mod error;
pub mod lock;
pub mod output;
pub mod signal;
pub mod train;

pub use error::BenchError;
