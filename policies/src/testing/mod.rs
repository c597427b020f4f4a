//! Test support (feature `testing`): [`Treadmill`], a deterministic "treadmill" backend whose
//! forward speed depends on the joint targets in a learnable way, for training tests and benches
//! without a physics engine (it is not a physical model of the robot), and [`bench`](mod@bench), the fixtures
//! of the crate's benches.
//!
//! # The treadmill's dynamics
//!
//! Servos follow their targets with a speed limit (`servo_speed_rad_s`). Each leg's backward hip
//! sweep rate `r_l = max(0, -dq_hip / dt)` is low-pass filtered (`sweep_filter_s`) into `s_l`; the
//! body's forward speed relaxes (`velocity_time_constant_s`) towards
//! `v* = sum_l (gain_l s_l - cost_l s_l^2)`. Since the hip sweeps about proportionally to the
//! radius ratio `a_l` of the hierarchical action, each leg has a best ratio `a*_l` strictly inside
//! `(0, 1)`; with the defaults an episode's return is best (71) near 0.75 for the fore legs and 0.3
//! for the hind legs (56 at 0.5, the initial policy's mean), so a policy must learn four different
//! actions. The body stays at the standing height of 0.064 m: on flat ground it never falls (over
//! an obstacle the env measures a lower height above the terrain).
//!
//! `load` adds deterministic work per physics step (a 19-segment chain of coupled oscillators, like
//! the robot's tail, whose first segment's rate is reported as the gyro's `z`), to mimic the cost of
//! a physics engine when measuring parallel throughput.

pub mod bench;
mod treadmill;

pub use treadmill::{TAIL_SEGMENTS, Treadmill, TreadmillParams, TreadmillState};
