//! Plain serde specifications of robot, terrain, gait and environment.
//!
//! Specs are the one source of truth: every backend compiles the same [`RobotSpec`] and
//! [`TerrainSpec`] into its engine, nothing parses engine files. The shipped specs live in the
//! workspace's `models/` directory as TOML and are embedded in this crate ([`RobotSpec::shipped`],
//! [`TerrainSpec::named`], [`EnvSpec::shipped`]); users can load their own with `load`/`from_toml_str`.
//!
//! Axis convention (REP 103): world and body frames have `x` forward (the walking direction), `y`
//! left, `z` up. Units are SI throughout: metres, kilograms, seconds, radians (fields ending in
//! `_deg` are degrees, converted when compiled).

mod contact;
mod env;
mod faithful;
mod gait;
mod robot;
mod terrain;

pub use contact::{
    BULLET_DEFAULT_ERP, ContactModel, ContactParameters, FrictionCone,
    MUJOCO_DEFAULT_SOLREF_SOLIMP, NormalContact, Preset,
};
pub use env::{
    ActionSpace, CurveSpec, CurveTiming, CurvesSpec, EnvSpec, EpisodeSpec, ImuNoiseSpec,
    InitNoiseSpec, MAX_IMU_LATENCY_STEPS, ObservedAction, RewardSpec, TiltPivot, VelocityFrame,
};
pub use faithful::{
    ColliderShape, ColliderSpec, FaithfulSpec, Integrator, LinkSpec, MAX_COLLIDERS,
    PassiveJointSpec, ReelSpec, Softness, TendonLegSpec, TendonSpec,
};
pub use gait::{CycleTiming, GaitSpec};
#[cfg(test)]
pub(crate) use robot::robot_text_faithful;
pub use robot::{
    ContactSpec, Friction, FrictionCombine, LegDesign, LegsSpec, PartSpec, RobotSpec, ServoSpec,
    Shape, SimulationSpec, TrunkSpec,
};
pub use terrain::{Obstacle, TerrainShape, TerrainSpec};

use crate::error::SpecError;
use serde::de::DeserializeOwned;
use std::path::Path;

/// A robot and a terrain: what a backend compiles into one simulation.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scene {
    /// The robot.
    pub robot: RobotSpec,
    /// The terrain.
    pub terrain: TerrainSpec,
}

impl Scene {
    /// The shipped robot on the named shipped terrain.
    ///
    /// # Errors
    /// [`SpecError::UnknownTerrain`] when `terrain` is not one of [`TerrainSpec::NAMES`].
    pub fn shipped(terrain: &str) -> Result<Scene, SpecError> {
        Ok(Scene {
            robot: RobotSpec::shipped(),
            terrain: TerrainSpec::named(terrain)?,
        })
    }
}

pub(crate) fn parse_toml<T: DeserializeOwned>(
    what: &'static str,
    origin: &str,
    text: &str,
) -> Result<T, SpecError> {
    toml::from_str(text).map_err(|e| SpecError::Parse {
        what,
        origin: origin.to_string(),
        message: e.to_string(),
    })
}

pub(crate) fn read_file(path: &Path) -> Result<String, SpecError> {
    if let Some(bytes) = crate::limits::file_size_over(path, crate::limits::MAX_SPEC_FILE_BYTES) {
        return Err(SpecError::TooLarge {
            path: path.to_path_buf(),
            bytes,
            limit: crate::limits::MAX_SPEC_FILE_BYTES,
        });
    }
    std::fs::read_to_string(path).map_err(|source| SpecError::Io {
        path: path.to_path_buf(),
        source,
    })
}

pub(crate) fn check_positive(what: &'static str, field: &str, v: f64) -> Result<(), SpecError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SpecError::invalid(
            what,
            field,
            v,
            "must be positive and finite",
        ))
    }
}

pub(crate) fn check_non_negative(what: &'static str, field: &str, v: f64) -> Result<(), SpecError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SpecError::invalid(
            what,
            field,
            v,
            "must be non-negative and finite",
        ))
    }
}

pub(crate) fn check_finite3(what: &'static str, field: &str, v: [f64; 3]) -> Result<(), SpecError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(SpecError::invalid(
            what,
            field,
            format!("{v:?}"),
            "must be finite",
        ))
    }
}
