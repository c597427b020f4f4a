//! Evaluation of rat-robot policies on any registered engine: seeded episodes and their
//! statistics, obstacle crossings, gait traces, and the reports of the `rat-bench` CLI (the
//! cross-engine transfer report, the physics conformance report and the main job), with their
//! rendering as Markdown and SVG.
//!
//! Everything takes the engines from a [`Registry`](rat_core::engine::Registry):
//! [`registry::builtin`] has the engines compiled into this build (cargo features `rapier`,
//! `mujoco`, `pybullet`); a crate with an engine of its own registers it there and gets
//! [`evaluate`](evaluate::evaluate), [`transfer`] and [`report`] for it.
//!
//! A shipped policy on the engines of this build (MuJoCo, Rapier and PyBullet with every feature;
//! Rapier alone by default, then evaluated on two seed ranges):
//!
//! ```
//! use rat_core::spec::{EnvSpec, Scene};
//! use rat_eval::evaluate::{EvalConfig, evaluate};
//! use rat_eval::policy::PolicySource;
//! use std::path::Path;
//!
//! let registry = rat_eval::registry::builtin();
//! let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/policies/flat/policy.json");
//! let policy = PolicySource::load(&file)?;
//! let engines = registry.available();
//! let runs: Vec<_> = match engines.as_slice() {
//!     [only] => vec![(*only, 0), (*only, 100)],
//!     several => several.iter().map(|&e| (e, 0)).collect(),
//! };
//! for (engine, first_seed) in runs {
//!     let cfg = EvalConfig {
//!         engine,
//!         scene: Scene::shipped("flat")?,
//!         env: EnvSpec::shipped(),
//!         episodes: 2,
//!         first_seed,
//!         rl_steps: Some(40),
//!         threads: 2,
//!     };
//!     let row = &evaluate(&registry, std::slice::from_ref(&policy), &cfg)?[0];
//!     println!("{engine}: {:.2} m, {} falls", row.mean_distance_m, row.fall_rate);
//!     // 40 time clusters (3.8 s) of a trained gait: forward, and still on its feet.
//!     assert!(row.mean_distance_m > 0.1, "{engine}: {} m", row.mean_distance_m);
//!     assert_eq!(row.per_episode.len(), 2);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Modules: [`policy`] (what is evaluated), [`evaluate`], [`stats`], [`crossing`], [`gait`],
//! [`rollout`] (one timed episode, the step benchmark), [`posture`] (clearance and posture
//! figures), [`open_loop`] (the open-loop trot with the authors' reference harness's definitions), [`jobs`] (the parallel runner),
//! [`transfer`], [`attribute`] (sim-to-sim gap attribution), [`conformance`], [`report`] (the main job), [`curves`] (training curves),
//! [`replay`] (recorded rollouts on several engines as a self-contained 3D page),
//! [`render`] (Markdown and SVG), [`registry`], [`error`].
#![warn(missing_docs)]

pub mod attribute;
pub mod conformance;
pub mod crossing;
pub mod curves;
pub mod error;
pub mod evaluate;
pub mod gait;
pub mod jobs;
pub mod open_loop;
pub mod policy;
pub mod posture;
pub mod registry;
pub mod render;
pub mod replay;
pub mod report;
pub mod rollout;
pub mod stats;
pub mod transfer;

pub use error::EvalError;
