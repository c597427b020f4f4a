use super::contact::ContactModel;
use super::faithful::FaithfulSpec;
use super::{check_finite3, check_non_negative, check_positive, parse_toml, read_file};
use crate::error::SpecError;
use crate::kinematics::{LegGeometry, LinkLengths};
use crate::leg::Leg;
use serde::{Deserialize, Serialize};
use std::path::Path;

const WHAT: &str = "robot";

/// The rigid-leg twin of the authors' rat robot: trunk, four two-joint legs, servos, contact.
///
/// Everything is in the body frame of the trunk (origin at the IMU, REP 103: `x` forward, `y` left,
/// `z` up), SI units. Compile it with [`RobotModel::compile`](crate::model::RobotModel::compile).
///
/// ```
/// let robot = rat_core::spec::RobotSpec::shipped();
/// assert!((robot.total_mass_kg() - 0.338).abs() < 1e-9);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Model name.
    pub name: String,
    /// Timestep and gravity.
    pub simulation: SimulationSpec,
    /// The rigid trunk (torso, hip block, head, tail and other lumped masses).
    pub trunk: TrunkSpec,
    /// Front and hind leg designs (left legs; right legs mirror `y`).
    pub legs: LegsSpec,
    /// Servo model shared by all eight servos (gains are per leg design).
    pub servo: ServoSpec,
    /// Contact parameters.
    pub contact: ContactSpec,
    /// The faithful twin's trunk and tendon legs (`models/robot/rat-faithful.toml`); absent for the
    /// rigid twin. When present, `trunk.parts` is empty, the leg designs' masses and link radius
    /// are absent (0) and `legs` holds the hip positions, the controller's leg model (their IK)
    /// and the servo gains.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faithful: Option<FaithfulSpec>,
}

/// Physics step and gravity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Physics timestep `T0` (s).
    pub timestep_s: f64,
    /// Magnitude of gravity along `-z` (m/s^2).
    pub gravity_mps2: f64,
}

/// The trunk: rigid parts lumped into one body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrunkSpec {
    /// Parts with their own mass and shape (uniform density within a part); empty for the
    /// faithful twin, whose trunk is `faithful.trunk`.
    #[serde(default)]
    pub parts: Vec<PartSpec>,
    /// Position of the IMU site in the trunk frame (m). The trunk frame's origin is the IMU.
    pub imu_position_m: [f64; 3],
}

/// One rigid part of the trunk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartSpec {
    /// Name (unique within the trunk).
    pub name: String,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Geometry, centred at `position_m`.
    pub shape: Shape,
    /// Centre of the shape in the trunk frame (m).
    pub position_m: [f64; 3],
    /// Whether the part collides with the terrain (robot parts never collide with each other).
    pub collide: bool,
}

/// Geometric primitives of robot parts, centred at their part's position, axis-aligned with the
/// trunk frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// Box with half-extents along `x`, `y`, `z` (m).
    Box {
        /// Half-extents (m).
        half_extents_m: [f64; 3],
    },
    /// Sphere (m).
    Sphere {
        /// Radius (m).
        radius_m: f64,
    },
    /// Capsule along the `x` axis (m): a cylinder of `half_length_m` with hemispherical caps.
    CapsuleX {
        /// Radius (m).
        radius_m: f64,
        /// Half-length of the cylindrical part (m).
        half_length_m: f64,
    },
}

/// Front and hind leg designs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegsSpec {
    /// Fore legs (LF, RF).
    pub front: LegDesign,
    /// Hind legs (LH, RH).
    pub hind: LegDesign,
}

/// One leg design. The left leg's hip is at `hip_position_m`; the right leg mirrors `y`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegDesign {
    /// Hip axis position of the left leg in the trunk frame (m); `y` is the sagittal plane's
    /// lateral offset from the midline.
    pub hip_position_m: [f64; 3],
    /// Link lengths of eq. 8.
    pub links: LinkLengths,
    /// Thigh link mass (kg).
    #[serde(default)]
    pub thigh_mass_kg: f64,
    /// Upper shank (`l3`) mass (kg).
    #[serde(default)]
    pub shank_mass_kg: f64,
    /// Foot segment (`l4`) mass (kg), rigidly part of the shank in the twin.
    #[serde(default)]
    pub foot_mass_kg: f64,
    /// Mass of each of the leg's two servos (kg), mounted on the trunk at the hip.
    #[serde(default)]
    pub servo_mass_kg: f64,
    /// Radius of the thigh and upper-shank capsules (m).
    #[serde(default)]
    pub link_radius_m: f64,
    /// Position gain of this design's servos (N m/rad).
    pub kp_nm_per_rad: f64,
}

/// Position servo model (the semantics of MuJoCo's `position` actuator):
/// `torque = clamp(kp (target - q) - kd qdot, -torque_limit, torque_limit)`, plus passive joint
/// damping `-damping qdot` and the rotor's reflected inertia `armature` on the joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// Torque limit (N m).
    pub torque_limit_nm: f64,
    /// Motor signal command range (rad); eq. 1's `[-pi/2, pi/2]`, `+-1.57` in the authors' model.
    pub command_range_rad: [f64; 2],
    /// Servo derivative gain `kd` (N m s/rad); 0 in the authors' model.
    pub kd_nms_per_rad: f64,
    /// Passive joint damping (N m s/rad).
    pub joint_damping_nms_per_rad: f64,
    /// Reflected rotor inertia added to each actuated joint (kg m^2).
    pub armature_kgm2: f64,
}

/// Contact parameters. Pair friction follows MuJoCo's rule, the larger of the two geoms' values,
/// unless [`model`](Self::model) names another rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// The engine-neutral contact model (`[contact.model]`); absent: each engine's own contact,
    /// as before the model existed (the faithful twin: its `faithful.contact_softness`).
    #[serde(
        default,
        with = "super::contact::serde_model",
        skip_serializing_if = "Option::is_none"
    )]
    pub model: Option<ContactModel>,
    /// Foot capsule radius (m).
    pub foot_radius_m: f64,
    /// Foot friction.
    pub foot_friction: Friction,
    /// Friction of every other robot geom.
    pub body_friction: Friction,
}

/// Friction coefficients (dimensionless sliding; torsional and rolling in m, MuJoCo's meaning;
/// engines without torsional/rolling friction ignore them and say so).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// Coulomb sliding friction coefficient.
    pub sliding: f64,
    /// Torsional friction (m).
    #[serde(default)]
    pub torsional: f64,
    /// Rolling friction (m).
    #[serde(default)]
    pub rolling: f64,
}

/// How the friction of a contact pair follows from the frictions of its two geoms (each backend
/// says which it does natively and which it plans).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionCombine {
    /// The element-wise maximum: MuJoCo's rule, Rapier's `CoefficientCombineRule::Max`; PyBullet's
    /// product rule is made to give it (see `rat-pybullet`'s friction planning).
    Max,
    /// The element-wise minimum (Rapier's `Min`).
    Min,
    /// The product (Bullet's rule for sliding friction, Rapier's `Multiply`).
    Multiply,
    /// The mean (Rapier's default, `Average`).
    Average,
}

impl FrictionCombine {
    /// The pair's coefficient from the two geoms' coefficients.
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            FrictionCombine::Max => a.max(b),
            FrictionCombine::Min => a.min(b),
            FrictionCombine::Multiply => a * b,
            FrictionCombine::Average => 0.5 * (a + b),
        }
    }

    /// The lowercase name used in TOML.
    pub fn name(self) -> &'static str {
        match self {
            FrictionCombine::Max => "max",
            FrictionCombine::Min => "min",
            FrictionCombine::Multiply => "multiply",
            FrictionCombine::Average => "average",
        }
    }
}

impl Friction {
    /// The pair rule of the specs, which every backend reproduces.
    pub const COMBINE: FrictionCombine = FrictionCombine::Max;

    /// Pure sliding friction.
    pub const fn sliding(mu: f64) -> Self {
        Friction {
            sliding: mu,
            torsional: 0.0,
            rolling: 0.0,
        }
    }

    /// The friction of a contact pair under the specs' default rule, [`Friction::COMBINE`].
    pub fn combine(self, other: Friction) -> Friction {
        self.combine_with(other, Friction::COMBINE)
    }

    /// The friction of a contact pair under `rule`, element-wise.
    pub fn combine_with(self, other: Friction, rule: FrictionCombine) -> Friction {
        Friction {
            sliding: rule.apply(self.sliding, other.sliding),
            torsional: rule.apply(self.torsional, other.torsional),
            rolling: rule.apply(self.rolling, other.rolling),
        }
    }

    fn validate(&self, field: &str) -> Result<(), SpecError> {
        check_non_negative(WHAT, &format!("{field}.sliding"), self.sliding)?;
        check_non_negative(WHAT, &format!("{field}.torsional"), self.torsional)?;
        check_non_negative(WHAT, &format!("{field}.rolling"), self.rolling)
    }
}

/// The shipped robot file, `models/robot/rat.toml`.
pub(crate) const SHIPPED_ROBOT: &str = include_str!("../../../models/robot/rat.toml");

/// The shipped faithful twin's text (for tests that edit it).
#[cfg(test)]
pub(crate) fn robot_text_faithful() -> &'static str {
    SHIPPED_FAITHFUL
}

/// The shipped faithful twin, `models/robot/rat-faithful.toml`.
pub(crate) const SHIPPED_FAITHFUL: &str = include_str!("../../../models/robot/rat-faithful.toml");

impl RobotSpec {
    /// This spec with the contact model `model` (`None`: each engine's own contact), for callers
    /// that vary the contact of a loaded spec.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] when `model` is out of range (see [`ContactModel::validate`]).
    pub fn with_contact_model(mut self, model: Option<ContactModel>) -> Result<Self, SpecError> {
        if let Some(m) = &model {
            m.validate()?;
        }
        self.contact.model = model;
        Ok(self)
    }

    /// The pair friction rule: the contact model's, or [`Friction::COMBINE`] without one.
    pub fn friction_combine(&self) -> FrictionCombine {
        self.contact
            .model
            .map_or(Friction::COMBINE, |m| m.parameters().combine)
    }

    /// The shipped twin (`models/robot/rat.toml`, embedded at compile time; validated by tests).
    pub fn shipped() -> RobotSpec {
        RobotSpec::from_toml_str(SHIPPED_ROBOT, "models/robot/rat.toml")
            .expect("the embedded robot spec is validated by the crate's tests")
    }

    /// The faithful twin (`models/robot/rat-faithful.toml`, embedded; validated by tests): the
    /// authors' leg mechanism with tendons and springs on a rigid trunk.
    ///
    /// ```
    /// let robot = rat_core::spec::RobotSpec::faithful();
    /// assert!((robot.total_mass_kg() - 0.338).abs() < 1e-4);
    /// ```
    pub fn faithful() -> RobotSpec {
        RobotSpec::from_toml_str(SHIPPED_FAITHFUL, "models/robot/rat-faithful.toml")
            .expect("the embedded faithful robot spec is validated by the crate's tests")
    }

    /// Parses and validates a robot spec from TOML text; `origin` names the source in errors.
    ///
    /// # Errors
    /// [`SpecError::Parse`] for malformed TOML or unknown fields, [`SpecError::Invalid`] for values
    /// that fail [`validate`](Self::validate).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<RobotSpec, SpecError> {
        let spec: RobotSpec = parse_toml(WHAT, origin, text)?;
        spec.validate()?;
        Ok(spec)
    }

    /// Loads and validates a robot spec file.
    ///
    /// # Errors
    /// [`SpecError::Io`] when the file cannot be read, otherwise as [`from_toml_str`](Self::from_toml_str).
    pub fn load(path: impl AsRef<Path>) -> Result<RobotSpec, SpecError> {
        let path = path.as_ref();
        RobotSpec::from_toml_str(&read_file(path)?, &path.display().to_string())
    }

    /// Serialises to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("robot spec serialises to TOML")
    }

    /// The leg design of `leg`.
    pub fn design(&self, leg: Leg) -> &LegDesign {
        match leg.kind() {
            crate::leg::LegKind::Front => &self.legs.front,
            crate::leg::LegKind::Hind => &self.legs.hind,
        }
    }

    /// Hip axis position of `leg` in the trunk frame (m), mirrored for right legs.
    pub fn hip_position(&self, leg: Leg) -> [f64; 3] {
        let p = self.design(leg).hip_position_m;
        [p[0], leg.side_sign() * p[1].abs(), p[2]]
    }

    /// Validated leg geometry of `leg`.
    ///
    /// # Errors
    /// As [`LegGeometry::new`].
    pub fn geometry(&self, leg: Leg) -> Result<LegGeometry, SpecError> {
        LegGeometry::new(leg, &self.design(leg).links)
    }

    /// Total mass: trunk parts, leg links and servos (kg).
    pub fn total_mass_kg(&self) -> f64 {
        if let Some(f) = &self.faithful {
            let leg = |l: &super::faithful::TendonLegSpec| {
                2.0 * (l.thigh.mass_kg + l.shank.mass_kg + l.foot.mass_kg + l.reel.link.mass_kg)
            };
            return f.trunk.mass_kg + leg(&f.front) + leg(&f.hind);
        }
        let trunk: f64 = self.trunk.parts.iter().map(|p| p.mass_kg).sum();
        let leg = |d: &LegDesign| {
            2.0 * (d.thigh_mass_kg + d.shank_mass_kg + d.foot_mass_kg + 2.0 * d.servo_mass_kg)
        };
        trunk + leg(&self.legs.front) + leg(&self.legs.hind)
    }

    /// Checks every field for physical meaning.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] naming the first offending field.
    pub fn validate(&self) -> Result<(), SpecError> {
        check_positive(WHAT, "simulation.timestep_s", self.simulation.timestep_s)?;
        check_non_negative(
            WHAT,
            "simulation.gravity_mps2",
            self.simulation.gravity_mps2,
        )?;
        if let Some(f) = &self.faithful {
            f.validate()?;
            if !self.trunk.parts.is_empty() {
                return Err(SpecError::invalid(
                    WHAT,
                    "trunk.parts",
                    self.trunk.parts.len(),
                    "must be empty for the faithful twin (its trunk is faithful.trunk)",
                ));
            }
        } else if self.trunk.parts.is_empty() {
            return Err(SpecError::invalid(
                WHAT,
                "trunk.parts",
                "[]",
                "the trunk needs at least one part",
            ));
        }
        check_finite3(WHAT, "trunk.imu_position_m", self.trunk.imu_position_m)?;
        let mut names = std::collections::HashSet::new();
        for (i, p) in self.trunk.parts.iter().enumerate() {
            let f = format!("trunk.parts[{i}]");
            if !names.insert(p.name.as_str()) {
                return Err(SpecError::invalid(
                    WHAT,
                    format!("{f}.name"),
                    &p.name,
                    "duplicate part name",
                ));
            }
            check_positive(WHAT, &format!("{f}.mass_kg"), p.mass_kg)?;
            check_finite3(WHAT, &format!("{f}.position_m"), p.position_m)?;
            match p.shape {
                Shape::Box { half_extents_m } => {
                    for (k, h) in half_extents_m.iter().enumerate() {
                        check_positive(WHAT, &format!("{f}.shape.half_extents_m[{k}]"), *h)?;
                    }
                }
                Shape::Sphere { radius_m } => {
                    check_positive(WHAT, &format!("{f}.shape.radius_m"), radius_m)?
                }
                Shape::CapsuleX {
                    radius_m,
                    half_length_m,
                } => {
                    check_positive(WHAT, &format!("{f}.shape.radius_m"), radius_m)?;
                    check_non_negative(WHAT, &format!("{f}.shape.half_length_m"), half_length_m)?;
                }
            }
        }
        for (name, d) in [("front", &self.legs.front), ("hind", &self.legs.hind)] {
            let f = format!("legs.{name}");
            check_finite3(WHAT, &format!("{f}.hip_position_m"), d.hip_position_m)?;
            for (field, v) in [
                ("thigh_mass_kg", d.thigh_mass_kg),
                ("shank_mass_kg", d.shank_mass_kg),
                ("foot_mass_kg", d.foot_mass_kg),
                ("servo_mass_kg", d.servo_mass_kg),
                ("link_radius_m", d.link_radius_m),
                ("kp_nm_per_rad", d.kp_nm_per_rad),
            ] {
                if self.faithful.is_none() || field == "kp_nm_per_rad" {
                    check_positive(WHAT, &format!("{f}.{field}"), v)?;
                } else if v != 0.0 {
                    return Err(SpecError::invalid(
                        WHAT,
                        format!("{f}.{field}"),
                        v,
                        "must be absent (0) for the faithful twin: its links are faithful.front and faithful.hind",
                    ));
                }
            }
        }
        for leg in [Leg::LF, Leg::LH] {
            self.geometry(leg)?;
        }
        let s = &self.servo;
        check_positive(WHAT, "servo.torque_limit_nm", s.torque_limit_nm)?;
        check_non_negative(WHAT, "servo.kd_nms_per_rad", s.kd_nms_per_rad)?;
        check_non_negative(
            WHAT,
            "servo.joint_damping_nms_per_rad",
            s.joint_damping_nms_per_rad,
        )?;
        check_non_negative(WHAT, "servo.armature_kgm2", s.armature_kgm2)?;
        let [lo, hi] = s.command_range_rad;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(SpecError::invalid(
                WHAT,
                "servo.command_range_rad",
                format!("[{lo}, {hi}]"),
                "must be a finite interval with low < high",
            ));
        }
        check_positive(WHAT, "contact.foot_radius_m", self.contact.foot_radius_m)?;
        self.contact
            .foot_friction
            .validate("contact.foot_friction")?;
        self.contact
            .body_friction
            .validate("contact.body_friction")?;
        if let Some(m) = &self.contact.model {
            m.validate()?;
        }
        crate::limits::check_robot(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pair_friction_is_the_element_wise_maximum() {
        let foot = Friction {
            sliding: 1.4,
            torsional: 0.0,
            rolling: 0.002,
        };
        let ground = Friction {
            sliding: 1.0,
            torsional: 0.01,
            rolling: 0.0,
        };
        assert_eq!(Friction::COMBINE, FrictionCombine::Max);
        let pair = foot.combine(ground);
        assert_eq!(pair, ground.combine(foot));
        assert_eq!(
            (pair.sliding, pair.torsional, pair.rolling),
            (1.4, 0.01, 0.002)
        );
    }

    #[test]
    fn shipped_spec_has_the_authors_figures() {
        let r = RobotSpec::shipped();
        assert!(
            (r.total_mass_kg() - 0.338).abs() < 1e-9,
            "{}",
            r.total_mass_kg()
        );
        let torso = r.trunk.parts.iter().find(|p| p.name == "torso").unwrap();
        assert_eq!(torso.mass_kg, 0.15);
        assert_eq!(
            torso.shape,
            Shape::Box {
                half_extents_m: [0.048, 0.0115, 0.025]
            }
        );
        assert_eq!(r.hip_position(Leg::RF)[1], -0.0365);
        assert_eq!(r.hip_position(Leg::LH)[1], 0.0425);
        let dx = r.hip_position(Leg::LF)[0] - r.hip_position(Leg::LH)[0];
        assert!((dx - 0.12).abs() < 1e-12);
        assert_eq!(r.legs.front.kp_nm_per_rad, 300.0);
        assert_eq!(r.legs.hind.kp_nm_per_rad, 200.0);
        assert_eq!(r.servo.torque_limit_nm, 0.4);
        assert_eq!(r.simulation.timestep_s, 0.002);
        assert_eq!(r.contact.foot_friction.sliding, 1.4);
    }

    #[test]
    fn round_trips_through_toml() {
        let r = RobotSpec::shipped();
        let back = RobotSpec::from_toml_str(&r.to_toml(), "roundtrip").unwrap();
        assert_eq!(r, back);
    }

    #[test]
    fn malformed_and_invalid_specs_are_typed_errors() {
        let e = RobotSpec::from_toml_str("name = 3", "bad.toml").unwrap_err();
        assert!(matches!(e, SpecError::Parse { .. }), "{e}");
        let text = SHIPPED_ROBOT.replace("torque_limit_nm = 0.4", "torque_limit_nm = -0.4");
        let e = RobotSpec::from_toml_str(&text, "neg.toml").unwrap_err();
        match e {
            SpecError::Invalid { field, .. } => assert_eq!(field, "servo.torque_limit_nm"),
            other => panic!("{other}"),
        }
        let text = SHIPPED_ROBOT.replace("name = \"rat-twin\"", "name = \"rat-twin\"\nbogus = 1");
        assert!(matches!(
            RobotSpec::from_toml_str(&text, "x").unwrap_err(),
            SpecError::Parse { .. }
        ));
        let e = RobotSpec::load("/nonexistent/robot.toml").unwrap_err();
        assert!(matches!(e, SpecError::Io { .. }));
    }
}
