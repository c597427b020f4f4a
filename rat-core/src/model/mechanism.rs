//! What the servos drive and the faithful twin's extra parts of a [`RobotModel`].

use super::RobotModel;
use crate::leg::Leg;
use nalgebra::Vector3;

/// For engines that implement only the rigid twin: `Ok` for it, otherwise
/// [`BackendError::Unsupported`](crate::error::BackendError::Unsupported) naming the first part
/// of the faithful twin the engine lacks.
///
/// # Errors
/// [`BackendError::Unsupported`](crate::error::BackendError::Unsupported) for a faithful twin.
pub fn ensure_rigid(model: &RobotModel, backend: &str) -> Result<(), crate::error::BackendError> {
    let part = if !model.tendons.is_empty() {
        "the faithful twin's leg tendons (spatial route, length limit, closed form in rat_core::tendon)"
    } else if !model.passive_joints.is_empty() {
        "passive sprung joints (the faithful twin's knees and ankles)"
    } else if model.mechanism != Mechanism::Rigid {
        "servo targets as motor angles (the faithful twin)"
    } else {
        return Ok(());
    };
    Err(crate::error::BackendError::Unsupported {
        backend: backend.to_string(),
        part: part.to_string(),
    })
}

/// What the eight servos of a [`RobotModel`] drive, and so what a servo target means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mechanism {
    /// The rigid twin: the servos are the hip and knee joints; targets are joint angles (rad)
    /// that the transmission of eq. 8 derives from the motor signals.
    Rigid,
    /// The faithful twin: the servos are the hip servo m1 and the reel servo m2 of each leg; targets
    /// are the motor angles themselves (rad), the knee follows the tendon and its spring.
    Tendon,
}

/// Which passive joint of a leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PassiveKind {
    /// Thigh to shank.
    Knee,
    /// Shank to foot.
    Ankle,
}

/// A sprung passive hinge about `+y`: `tau = -stiffness (q - rest) - damping qdot`, plus armature.
#[derive(Debug, Clone, PartialEq)]
pub struct PassiveJointModel {
    /// Unique name, e.g. `"LF_knee"`.
    pub name: String,
    /// Leg.
    pub leg: Leg,
    /// Knee or ankle.
    pub kind: PassiveKind,
    /// Parent body.
    pub parent: usize,
    /// Child body.
    pub child: usize,
    /// Axis (`+y`).
    pub axis: Vector3<f64>,
    /// Limits (rad).
    pub range_rad: (f64, f64),
    /// Spring stiffness (N m/rad).
    pub stiffness: f64,
    /// Spring rest angle (rad).
    pub rest_rad: f64,
    /// Damping (N m s/rad).
    pub damping: f64,
    /// Armature (kg m^2).
    pub armature: f64,
    /// Angle at the start of an episode (rad): inside the limits, the tendon within its length.
    pub start_rad: f64,
}

/// A point fixed on a body.
#[derive(Debug, Clone, PartialEq)]
pub struct SiteModel {
    /// Unique name.
    pub name: String,
    /// Body.
    pub body: usize,
    /// Position in the body frame (m).
    pub position: Vector3<f64>,
}

/// Integrator and contact settings of the faithful twin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaithfulDynamics {
    /// Time integrator.
    pub integrator: crate::spec::Integrator,
    /// Softness of every contact.
    pub contact_softness: crate::spec::Softness,
    /// Frictional to normal impedance ratio.
    pub impratio: f64,
}
