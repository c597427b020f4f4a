//! Policies for the rat robot.
//!
//! - [`OpenLoopTrot`]: the baseline, a constant action (`a = 1` reproduces the predefined curve).
#![warn(missing_docs)]

pub use rat_core;

mod open_loop;

pub use open_loop::OpenLoopTrot;
