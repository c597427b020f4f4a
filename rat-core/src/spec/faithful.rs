//! The faithful twin's trunk and leg mechanism (`docs/authors-model.md`, sections 2-5 and 16):
//! plain data, compiled by [`RobotModel::compile`](crate::model::RobotModel::compile).
//!
//! Frames: the trunk frame (origin at the IMU site, REP 103) for the trunk; each leg's **leg
//! frame** for the leg: origin on the hip servo's axis, axes those of the trunk turned by
//! `frame_pitch_deg` about `+y`. Every leg position is given in the leg frame with all joint angles
//! at zero (the authors' XML pose), for the left leg; right legs mirror `y`. SI units; fields ending
//! in `_deg` are degrees. Joint angles are MuJoCo's `qpos - ref` of the authors' model, so a spring
//! rest is `-ref` and no engine needs MuJoCo's `ref`.

use super::check_finite3;
use crate::error::SpecError;
use serde::{Deserialize, Serialize};

const WHAT: &str = "robot";

/// Upper bound on the colliders of one body (keeps the compiled model small).
pub const MAX_COLLIDERS: usize = 64;

/// The faithful twin: one rigid trunk, per leg a hip servo, a sprung knee and ankle, a reel servo
/// and the tendon from the reel to the shank.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaithfulSpec {
    /// The rigid trunk: the authors' composite of everything that moves with no leg joint.
    pub trunk: LinkSpec,
    /// Fore legs (LF; RF mirrored).
    pub front: TendonLegSpec,
    /// Hind legs (LH; RH mirrored).
    pub hind: TendonLegSpec,
    /// The time integrator the authors' model uses.
    pub integrator: Integrator,
    /// Softness of every contact of the scene (the authors' contact override).
    pub contact_softness: Softness,
    /// Ratio of frictional to normal constraint impedance (MuJoCo's `impratio`), in `[1, 100]`.
    pub impratio: f64,
}

/// Time integrators of the faithful twin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Semi-implicit Euler with implicit joint damping (the authors' model, MuJoCo's default).
    Euler,
    /// Implicit in velocity, without the Coriolis terms (MuJoCo's `implicitfast`).
    ImplicitFast,
}

/// A rigid link: mass, centre of mass, inertia and colliders.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// Mass (kg), in `(0, 10]`.
    pub mass_kg: f64,
    /// Centre of mass (m; trunk frame for the trunk, leg frame for a leg link), each `|x| <= 1`.
    pub com_m: [f64; 3],
    /// Inertia tensor about the centre of mass in the same axes (kg m^2): symmetric, positive
    /// definite, each entry at most 1.
    pub inertia_kgm2: [[f64; 3]; 3],
    /// Collision geometry (at most [`MAX_COLLIDERS`]).
    #[serde(default)]
    pub colliders: Vec<ColliderSpec>,
}

/// One collision primitive of a link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColliderSpec {
    /// Name (unique within the robot after the leg prefix).
    pub name: String,
    /// Shape.
    pub shape: ColliderShape,
    /// Centre (m), in the link's frame (trunk or leg frame), each `|x| <= 1`.
    pub position_m: [f64; 3],
    /// Orientation: extrinsic roll, pitch, yaw (deg), each in `[-360, 360]`; capsules and
    /// cylinders lie along the rotated local `z`.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

/// Collision primitives (sizes in m, each in `(0, 1]`; a capsule's half-length may be 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ColliderShape {
    /// Box with half-extents along local `x`, `y`, `z`.
    Box {
        /// Half-extents (m).
        half_extents_m: [f64; 3],
    },
    /// Sphere.
    Sphere {
        /// Radius (m).
        radius_m: f64,
    },
    /// Capsule along local `z`.
    Capsule {
        /// Radius (m).
        radius_m: f64,
        /// Half-length of the cylindrical part (m).
        half_length_m: f64,
    },
    /// Cylinder along local `z`.
    Cylinder {
        /// Radius (m).
        radius_m: f64,
        /// Half-height (m).
        half_length_m: f64,
    },
}

/// A passive hinge about the leg frame's `+y`: a spring, damping and the rotor-free armature.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PassiveJointSpec {
    /// Axis point in the leg frame at zero joint angles (m), each `|x| <= 1`.
    pub position_m: [f64; 3],
    /// Joint limits (deg), inside `[-180, 180]`, low < high.
    pub range_deg: [f64; 2],
    /// Spring stiffness (N m/rad), in `[0, 100]`.
    pub stiffness_nm_per_rad: f64,
    /// Spring rest angle (deg), in `[-180, 180]`.
    pub rest_deg: f64,
    /// Viscous damping (N m s/rad), in `[0, 10]`.
    pub damping_nms_per_rad: f64,
    /// Armature (kg m^2), in `[0, 1]`.
    pub armature_kgm2: f64,
}

/// The reel of the reel servo (m2): a cylinder about `+y` the tendon winds on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReelSpec {
    /// Axis point in the leg frame (m), each `|x| <= 1`.
    pub axis_m: [f64; 3],
    /// Radius the tendon winds on (m), in `(0, 0.1]`.
    pub radius_m: f64,
    /// The reel's mass, inertia and colliders (leg frame).
    pub link: LinkSpec,
}

/// The tendon from the reel over the hip axis to the pickup on the shank: a rope with a maximum
/// length (slack when shorter).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TendonSpec {
    /// Where the tendon is tied to the reel (leg frame, reel at zero; m); farther from the reel
    /// axis than `reel.radius_m`, at most 0.1 m.
    pub anchor_m: [f64; 3],
    /// A point on the trunk on the side of the reel the tendon wraps around (leg frame, m).
    pub side_m: [f64; 3],
    /// The pickup on the shank (leg frame at zero angles, m). The tendon runs from the reel to a
    /// router on the hip axis (the leg frame's origin), then straight to the pickup.
    pub pickup_m: [f64; 3],
    /// Maximum length (m), in `(0, 1]`.
    pub length_max_m: f64,
    /// Softness of the length limit.
    pub limit_softness: Softness,
}

/// Constraint softness as MuJoCo's `solref` (time constant, damping ratio) and `solimp`
/// (impedance from `impedance_min` at zero violation to `impedance_max` at `width_m`, with the
/// sigmoid's `midpoint` and `power`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Softness {
    /// Time constant (s), in `(0, 1]`.
    pub time_constant_s: f64,
    /// Damping ratio, in `(0, 10]`.
    pub damping_ratio: f64,
    /// Impedance at zero violation, in `(0, 1)`.
    pub impedance_min: f64,
    /// Impedance at `width_m` and beyond, in `[impedance_min, 1)`.
    pub impedance_max: f64,
    /// Violation over which the impedance rises (m), in `(0, 0.1]`.
    pub width_m: f64,
    /// Midpoint of the impedance sigmoid, in `(0, 1)`.
    pub midpoint: f64,
    /// Power of the impedance sigmoid, in `[1, 10]`.
    pub power: f64,
}

/// One leg design of the faithful twin (left leg).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TendonLegSpec {
    /// Pitch of the leg frame about the trunk's `+y` (deg), in `[-45, 45]` (negative: nose up).
    pub frame_pitch_deg: f64,
    /// Hip servo (m1) joint limits (deg), inside `[-180, 180]`.
    pub hip_range_deg: [f64; 2],
    /// Reel servo (m2) joint limits (deg), inside `[-180, 180]`.
    pub reel_range_deg: [f64; 2],
    /// The servo command `(m1, m2)` (rad) held while the robot settles before the gait.
    pub stand_command_rad: [f64; 2],
    /// Thigh, turned by the hip servo about the leg frame's origin.
    pub thigh: LinkSpec,
    /// Knee (thigh to shank).
    pub knee: PassiveJointSpec,
    /// Shank.
    pub shank: LinkSpec,
    /// Ankle (shank to foot).
    pub ankle: PassiveJointSpec,
    /// Foot; `foot_collider` names the collider whose contacts count as the foot's.
    pub foot: LinkSpec,
    /// Name of the foot's ground collider (one of `foot.colliders`).
    pub foot_collider: String,
    /// The foot site (leg frame, m), on the foot collider's axis: where foot heights are measured.
    pub foot_site_m: [f64; 3],
    /// The reel.
    pub reel: ReelSpec,
    /// The tendon.
    pub tendon: TendonSpec,
}

pub(crate) fn check_range(
    field: &str,
    v: f64,
    lo: f64,
    hi: f64,
    open_low: bool,
) -> Result<(), SpecError> {
    let ok = v.is_finite() && v <= hi && if open_low { v > lo } else { v >= lo };
    if ok {
        Ok(())
    } else {
        let l = if open_low { "(" } else { "[" };
        Err(SpecError::invalid(
            WHAT,
            field,
            v,
            format!("must lie in {l}{lo}, {hi}]"),
        ))
    }
}

fn check_interval(field: &str, r: [f64; 2], lo: f64, hi: f64) -> Result<(), SpecError> {
    if r.iter().all(|v| v.is_finite() && (lo..=hi).contains(v)) && r[0] < r[1] {
        Ok(())
    } else {
        Err(SpecError::invalid(
            WHAT,
            field,
            format!("{r:?}"),
            format!("must be an interval low < high inside [{lo}, {hi}]"),
        ))
    }
}

fn check_point(field: &str, p: [f64; 3]) -> Result<(), SpecError> {
    check_finite3(WHAT, field, p)?;
    if p.iter().all(|x| x.abs() <= 1.0) {
        Ok(())
    } else {
        Err(SpecError::invalid(
            WHAT,
            field,
            format!("{p:?}"),
            "each coordinate must lie in [-1, 1] m",
        ))
    }
}

impl Softness {
    pub(crate) fn validate(&self, f: &str) -> Result<(), SpecError> {
        check_range(
            &format!("{f}.time_constant_s"),
            self.time_constant_s,
            0.0,
            1.0,
            true,
        )?;
        check_range(
            &format!("{f}.damping_ratio"),
            self.damping_ratio,
            0.0,
            10.0,
            true,
        )?;
        check_range(
            &format!("{f}.impedance_min"),
            self.impedance_min,
            0.0,
            0.9999,
            true,
        )?;
        check_range(
            &format!("{f}.impedance_max"),
            self.impedance_max,
            self.impedance_min,
            0.9999,
            false,
        )?;
        check_range(&format!("{f}.width_m"), self.width_m, 0.0, 0.1, true)?;
        check_range(&format!("{f}.midpoint"), self.midpoint, 0.0, 0.9999, true)?;
        check_range(&format!("{f}.power"), self.power, 1.0, 10.0, false)
    }
}

impl LinkSpec {
    pub(crate) fn validate(&self, f: &str) -> Result<(), SpecError> {
        check_range(&format!("{f}.mass_kg"), self.mass_kg, 0.0, 10.0, true)?;
        check_point(&format!("{f}.com_m"), self.com_m)?;
        let i = self.inertia_kgm2;
        let field = format!("{f}.inertia_kgm2");
        let sym = (0..3).all(|r| {
            (0..3).all(|c| {
                (i[r][c] - i[c][r]).abs() <= 1e-12 * i[r][r].abs().max(i[c][c].abs()).max(1e-18)
            })
        });
        let finite = i.iter().flatten().all(|v| v.is_finite() && v.abs() <= 1.0);
        let m = nalgebra::Matrix3::from_fn(|r, c| i[r][c]);
        let pd = finite
            && sym
            && nalgebra::SymmetricEigen::new(m)
                .eigenvalues
                .iter()
                .all(|e| *e > 0.0);
        if !pd {
            return Err(SpecError::invalid(
                WHAT,
                field,
                format!("{i:?}"),
                "must be symmetric and positive definite, each entry at most 1 kg m^2",
            ));
        }
        if self.colliders.len() > MAX_COLLIDERS {
            return Err(SpecError::invalid(
                WHAT,
                format!("{f}.colliders"),
                self.colliders.len(),
                format!("at most {MAX_COLLIDERS} colliders per link"),
            ));
        }
        for (k, c) in self.colliders.iter().enumerate() {
            let g = format!("{f}.colliders[{k}]");
            if c.name.is_empty() || c.name.len() > 64 {
                return Err(SpecError::invalid(
                    WHAT,
                    format!("{g}.name"),
                    &c.name,
                    "must have 1 to 64 characters",
                ));
            }
            check_point(&format!("{g}.position_m"), c.position_m)?;
            for (a, v) in c.rpy_deg.iter().enumerate() {
                check_range(&format!("{g}.rpy_deg[{a}]"), *v, -360.0, 360.0, false)?;
            }
            let size = |name: &str, v: f64, zero_ok: bool| {
                check_range(&format!("{g}.shape.{name}"), v, 0.0, 1.0, !zero_ok)
            };
            match c.shape {
                ColliderShape::Box { half_extents_m } => {
                    for (a, h) in half_extents_m.iter().enumerate() {
                        size(&format!("half_extents_m[{a}]"), *h, false)?;
                    }
                }
                ColliderShape::Sphere { radius_m } => size("radius_m", radius_m, false)?,
                ColliderShape::Capsule {
                    radius_m,
                    half_length_m,
                } => {
                    size("radius_m", radius_m, false)?;
                    size("half_length_m", half_length_m, true)?;
                }
                ColliderShape::Cylinder {
                    radius_m,
                    half_length_m,
                } => {
                    size("radius_m", radius_m, false)?;
                    size("half_length_m", half_length_m, false)?;
                }
            }
        }
        Ok(())
    }
}

impl PassiveJointSpec {
    fn validate(&self, f: &str) -> Result<(), SpecError> {
        check_point(&format!("{f}.position_m"), self.position_m)?;
        check_interval(&format!("{f}.range_deg"), self.range_deg, -180.0, 180.0)?;
        check_range(
            &format!("{f}.stiffness_nm_per_rad"),
            self.stiffness_nm_per_rad,
            0.0,
            100.0,
            false,
        )?;
        check_range(
            &format!("{f}.rest_deg"),
            self.rest_deg,
            -180.0,
            180.0,
            false,
        )?;
        check_range(
            &format!("{f}.damping_nms_per_rad"),
            self.damping_nms_per_rad,
            0.0,
            10.0,
            false,
        )?;
        check_range(
            &format!("{f}.armature_kgm2"),
            self.armature_kgm2,
            0.0,
            1.0,
            false,
        )
    }
}

impl TendonLegSpec {
    pub(crate) fn validate(&self, f: &str) -> Result<(), SpecError> {
        check_range(
            &format!("{f}.frame_pitch_deg"),
            self.frame_pitch_deg,
            -45.0,
            45.0,
            false,
        )?;
        check_interval(
            &format!("{f}.hip_range_deg"),
            self.hip_range_deg,
            -180.0,
            180.0,
        )?;
        check_interval(
            &format!("{f}.reel_range_deg"),
            self.reel_range_deg,
            -180.0,
            180.0,
        )?;
        for (k, v) in self.stand_command_rad.iter().enumerate() {
            check_range(
                &format!("{f}.stand_command_rad[{k}]"),
                *v,
                -std::f64::consts::PI,
                std::f64::consts::PI,
                false,
            )?;
        }
        self.thigh.validate(&format!("{f}.thigh"))?;
        self.knee.validate(&format!("{f}.knee"))?;
        self.shank.validate(&format!("{f}.shank"))?;
        self.ankle.validate(&format!("{f}.ankle"))?;
        self.foot.validate(&format!("{f}.foot"))?;
        if !self
            .foot
            .colliders
            .iter()
            .any(|c| c.name == self.foot_collider)
        {
            return Err(SpecError::invalid(
                WHAT,
                format!("{f}.foot_collider"),
                &self.foot_collider,
                "must name one of foot.colliders",
            ));
        }
        check_point(&format!("{f}.foot_site_m"), self.foot_site_m)?;
        check_point(&format!("{f}.reel.axis_m"), self.reel.axis_m)?;
        check_range(
            &format!("{f}.reel.radius_m"),
            self.reel.radius_m,
            0.0,
            0.1,
            true,
        )?;
        self.reel.link.validate(&format!("{f}.reel.link"))?;
        let t = &self.tendon;
        check_point(&format!("{f}.tendon.anchor_m"), t.anchor_m)?;
        check_point(&format!("{f}.tendon.side_m"), t.side_m)?;
        check_point(&format!("{f}.tendon.pickup_m"), t.pickup_m)?;
        let planar = |p: [f64; 3]| (p[0] - self.reel.axis_m[0]).hypot(p[2] - self.reel.axis_m[2]);
        let r = self.reel.radius_m;
        let anchor = planar(t.anchor_m);
        if !(anchor > r && anchor <= 0.1) {
            return Err(SpecError::invalid(
                WHAT,
                format!("{f}.tendon.anchor_m"),
                format!("{:?} ({anchor} m from the reel axis)", t.anchor_m),
                format!(
                    "must lie farther than reel.radius_m = {r} m and at most 0.1 m from the reel axis"
                ),
            ));
        }
        let hip = self.reel.axis_m[0].hypot(self.reel.axis_m[2]);
        if hip <= r {
            return Err(SpecError::invalid(
                WHAT,
                format!("{f}.reel.axis_m"),
                format!("{:?}", self.reel.axis_m),
                format!(
                    "the hip axis (the tendon's router) must lie outside the reel (radius {r} m)"
                ),
            ));
        }
        if planar(t.side_m) <= r {
            return Err(SpecError::invalid(
                WHAT,
                format!("{f}.tendon.side_m"),
                format!("{:?}", t.side_m),
                "must lie outside the reel",
            ));
        }
        check_range(
            &format!("{f}.tendon.length_max_m"),
            t.length_max_m,
            0.0,
            1.0,
            true,
        )?;
        t.limit_softness
            .validate(&format!("{f}.tendon.limit_softness"))
    }
}

impl FaithfulSpec {
    /// Checks every field against its physical range.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] naming the first offending field (dotted, under `faithful.`), its
    /// value and the allowed range.
    pub fn validate(&self) -> Result<(), SpecError> {
        self.trunk.validate("faithful.trunk")?;
        self.front.validate("faithful.front")?;
        self.hind.validate("faithful.hind")?;
        self.contact_softness
            .validate("faithful.contact_softness")?;
        check_range("faithful.impratio", self.impratio, 1.0, 100.0, false)?;
        Ok(())
    }
}
