//! One-parameter-at-a-time sensitivity of the target configuration: the policy's distance and
//! pass rate with one physical parameter scaled, and its retention (distance over the source
//! configuration's distance).

use super::{AttributionConfig, Side, evaluate_side, evaluated};
use crate::error::EvalError;
use rat_core::engine::Registry;
use rat_core::randomization::DomainRandomization;
use rat_core::spec::Scene;
use serde::Serialize;
use std::fmt;

/// A parameter the sweep scales.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Knob {
    /// Every mass and inertia of the robot.
    Mass,
    /// Every sliding friction coefficient of robot and terrain.
    Friction,
    /// The servos' position gains.
    ServoKp,
    /// The servos' torque limit.
    TorqueLimit,
    /// The physics timestep (the time cluster keeps its duration in seconds).
    Timestep,
}

impl Knob {
    /// Every knob, in report order.
    pub const ALL: [Knob; 5] = [
        Knob::Mass,
        Knob::Friction,
        Knob::ServoKp,
        Knob::TorqueLimit,
        Knob::Timestep,
    ];

    /// `side` with this knob scaled by `scale` (terrain friction scales with the robot's).
    pub fn apply(
        self,
        side: &Side,
        terrain: &rat_core::spec::TerrainSpec,
        scale: f64,
    ) -> (Side, rat_core::spec::TerrainSpec) {
        let base = Scene {
            robot: side.robot.clone(),
            terrain: terrain.clone(),
        };
        let scene = match self {
            Knob::Mass => DomainRandomization::perturbed(&base, scale, 1.0, 1.0, 1.0),
            Knob::Friction => DomainRandomization::perturbed(&base, 1.0, scale, 1.0, 1.0),
            Knob::ServoKp => DomainRandomization::perturbed(&base, 1.0, 1.0, scale, 1.0),
            Knob::TorqueLimit => DomainRandomization::perturbed(&base, 1.0, 1.0, 1.0, scale),
            Knob::Timestep => {
                let mut s = base;
                s.robot.simulation.timestep_s *= scale;
                s
            }
        };
        (
            Side {
                engine: side.engine,
                robot: scene.robot,
            },
            scene.terrain,
        )
    }
}

impl fmt::Display for Knob {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Knob::Mass => "mass",
            Knob::Friction => "friction",
            Knob::ServoKp => "servo kp",
            Knob::TorqueLimit => "torque limit",
            Knob::Timestep => "timestep",
        })
    }
}

/// One point of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepPoint {
    /// The knob.
    pub knob: Knob,
    /// Its factor on the target's value.
    pub scale: f64,
    /// Mean forward distance (m).
    pub mean_distance_m: f64,
    /// Fraction of episodes that crossed the finish line.
    pub pass_rate: f64,
    /// Mean distance over the source configuration's mean distance (`None` if that is 0).
    pub retention: Option<f64>,
}

/// The most scales per knob.
pub const MAX_SCALES: usize = 16;

/// Evaluates the policy of `cfg` on its target with each knob scaled by each of `scales`;
/// `source_distance_m` is the source configuration's mean distance (the retention's reference).
///
/// # Errors
/// [`EvalError::Config`] for no scale, too many, or one that is not finite and positive;
/// [`EvalError`] from an evaluation (a scaled spec that fails validation names its field).
pub fn sweep(
    registry: &Registry,
    cfg: &AttributionConfig,
    source_distance_m: f64,
    scales: &[f64],
    progress: &mut dyn FnMut(&SweepPoint),
) -> Result<Vec<SweepPoint>, EvalError> {
    if scales.is_empty() || scales.len() > MAX_SCALES {
        return Err(EvalError::Config {
            field: "scales",
            value: scales.len().to_string(),
            reason: "1 to 16 scales per knob",
        });
    }
    if let Some(bad) = scales.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
        return Err(EvalError::Config {
            field: "scales",
            value: bad.to_string(),
            reason: "a scale is a finite factor > 0",
        });
    }
    let mut out = vec![];
    for knob in Knob::ALL {
        for &scale in scales {
            let (side, terrain) = knob.apply(&cfg.to, &cfg.terrain, scale);
            let scaled = AttributionConfig {
                terrain,
                ..cfg.clone()
            };
            let e = evaluated(&side, vec![], &evaluate_side(registry, &scaled, &side)?);
            let p = SweepPoint {
                knob,
                scale,
                mean_distance_m: e.mean_distance_m,
                pass_rate: e.pass_rate,
                retention: (source_distance_m != 0.0)
                    .then(|| e.mean_distance_m / source_distance_m),
            };
            progress(&p);
            out.push(p);
        }
    }
    Ok(out)
}
