//! The compiled robot: a kinematic tree of rigid bodies with masses, inertias, geoms and servo
//! joints, computed once from a [`RobotSpec`] so that every backend builds the *same* robot.
//!
//! Rigid twin: body 0 is the trunk (a free body); then per leg `l` (order LF, RF, LH, RH) the thigh is body
//! `1 + 2 l` and the shank (with the foot) body `2 + 2 l`. Joint `j` of the crate-wide order connects
//! body `1 + j` to its parent. Body frames are parallel to the trunk frame at zero joint angles; the
//! thigh frame's origin is the hip axis, the shank frame's origin the knee axis. Capsules are along
//! their geom's local `z`. The faithful twin's layout (four bodies per leg, passive knees and
//! ankles, tendons) is described in `model/faithful.rs` ([`Mechanism::Tendon`]).
//!
//! ```
//! use rat_core::model::RobotModel;
//! use rat_core::spec::RobotSpec;
//! let model = RobotModel::compile(&RobotSpec::shipped()).unwrap();
//! assert_eq!(model.bodies.len(), 9);
//! assert!((model.total_mass_kg() - 0.338).abs() < 1e-12);
//! ```

use crate::error::SpecError;
use crate::kinematics::{JointAngles, LegGeometry, MotorSignals};
use crate::leg::{JointKind, Leg, NUM_JOINTS, joint_index};
use crate::spec::{Friction, RobotSpec, Shape};

mod faithful;
mod mechanism;

pub use mechanism::{
    FaithfulDynamics, Mechanism, PassiveJointModel, PassiveKind, SiteModel, ensure_rigid,
};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// A collision/visual primitive in its body's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeomShape {
    /// Box with half-extents (m).
    Box {
        /// Half-extents along local `x`, `y`, `z` (m).
        half_extents: Vector3<f64>,
    },
    /// Sphere (m).
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// Capsule along local `z` (m).
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Half-length of the cylindrical part (m).
        half_length: f64,
    },
    /// Cylinder along local `z` (m); only in the faithful twin (its reels and tail servo).
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Half-height (m).
        half_length: f64,
    },
}

/// A geom of a body.
#[derive(Debug, Clone, PartialEq)]
pub struct GeomModel {
    /// Unique name.
    pub name: String,
    /// Shape.
    pub shape: GeomShape,
    /// Centre in the body frame (m).
    pub position: Vector3<f64>,
    /// Orientation in the body frame.
    pub rotation: UnitQuaternion<f64>,
    /// Mass carried by this geom (kg), already included in the body's mass and inertia.
    pub mass_kg: f64,
    /// Friction.
    pub friction: Friction,
    /// Collides with the terrain (robot geoms never collide with each other).
    pub collide: bool,
    /// `Some(leg)` for the foot geom of that leg.
    pub foot: Option<Leg>,
}

impl GeomModel {
    /// For a capsule, its two segment end points in the body frame (m).
    pub fn capsule_endpoints(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        match self.shape {
            GeomShape::Capsule { half_length, .. } => {
                let a = self.rotation * Vector3::new(0.0, 0.0, half_length);
                Some((self.position - a, self.position + a))
            }
            _ => None,
        }
    }
}

/// A rigid body of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyModel {
    /// Unique name.
    pub name: String,
    /// Parent body, `None` for the free trunk.
    pub parent: Option<usize>,
    /// The servo joint to the parent (crate-wide joint index).
    pub joint: Option<usize>,
    /// The passive joint to the parent (index into [`RobotModel::passive_joints`]); bodies have
    /// either a servo joint, a passive joint or neither (the trunk).
    pub passive_joint: Option<usize>,
    /// Frame origin in the parent's frame at zero joint angles (m); orientation equals the parent's.
    pub position_in_parent: Vector3<f64>,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass in body axes (kg m^2).
    pub inertia: Matrix3<f64>,
    /// Geoms.
    pub geoms: Vec<GeomModel>,
}

impl BodyModel {
    /// Principal moments (kg m^2) and the rotation from principal axes to body axes.
    pub fn principal_inertia(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        principal(&self.inertia)
    }
}

/// A servo-driven hinge joint.
#[derive(Debug, Clone, PartialEq)]
pub struct JointModel {
    /// Unique name, e.g. `"LF_hip"`.
    pub name: String,
    /// Leg.
    pub leg: Leg,
    /// Hip or knee.
    pub kind: JointKind,
    /// Parent body.
    pub parent: usize,
    /// Child body.
    pub child: usize,
    /// Axis in the parent (and child) frame: `+y`.
    pub axis: Vector3<f64>,
    /// Joint limits (rad): what the motors can reach through the transmission (rigid twin), the
    /// servo joint's limits (faithful twin).
    pub range_rad: (f64, f64),
    /// The range servo targets are clamped to (rad): the joint range (rigid twin: targets are
    /// joint angles) or the motor command range (faithful twin: targets are motor angles).
    pub command_range_rad: (f64, f64),
    /// Servo position gain (N m/rad).
    pub kp: f64,
    /// Servo derivative gain (N m s/rad).
    pub kd: f64,
    /// Servo torque limit (N m).
    pub torque_limit: f64,
    /// Passive damping (N m s/rad).
    pub damping: f64,
    /// Reflected rotor inertia (kg m^2).
    pub armature: f64,
}

/// Where a foot is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootModel {
    /// Leg.
    pub leg: Leg,
    /// Body carrying the foot (the shank).
    pub body: usize,
    /// Index of the foot geom in that body's geoms.
    pub geom: usize,
    /// Foot point (end of `l4`) in the shank frame (m).
    pub tip: Vector3<f64>,
}

/// The compiled robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    /// Name.
    pub name: String,
    /// Timestep (s).
    pub timestep_s: f64,
    /// Gravity magnitude along `-z` (m/s^2).
    pub gravity_mps2: f64,
    /// Bodies (trunk first).
    pub bodies: Vec<BodyModel>,
    /// Joints in the crate-wide order.
    pub joints: Vec<JointModel>,
    /// IMU site in the trunk frame (m).
    pub imu_position: Vector3<f64>,
    /// Feet, LF, RF, LH, RH.
    pub feet: [FootModel; 4],
    /// Leg geometries, LF, RF, LH, RH.
    pub geometry: [LegGeometry; 4],
    /// Motor command range (rad).
    pub command_range_rad: (f64, f64),
    /// What the eight servos drive.
    pub mechanism: Mechanism,
    /// Passive sprung joints (the faithful twin's knees and ankles, LF, RF, LH, RH, knee first);
    /// empty for the rigid twin.
    pub passive_joints: Vec<PassiveJointModel>,
    /// Tendons (one per leg of the faithful twin, LF, RF, LH, RH); empty for the rigid twin.
    pub tendons: Vec<TendonModel>,
    /// Points fixed on bodies (the tendon routes' sites, the foot sites).
    pub sites: Vec<SiteModel>,
    /// Integrator and contact softness of the faithful twin; `None` for the rigid twin (whose
    /// engines use their own settings).
    pub dynamics: Option<FaithfulDynamics>,
}

pub use crate::tendon::TendonModel;

mod inertia;
use inertia::{capsule_between, composite, principal, z_to};

impl RobotModel {
    /// Compiles a validated spec.
    ///
    /// # Errors
    /// [`SpecError`] when the spec fails validation.
    pub fn compile(spec: &RobotSpec) -> Result<RobotModel, SpecError> {
        spec.validate()?;
        if let Some(f) = &spec.faithful {
            return faithful::compile(spec, f);
        }
        let c = &spec.contact;
        let mut trunk_geoms: Vec<GeomModel> = spec
            .trunk
            .parts
            .iter()
            .map(|p| {
                let (shape, rotation) = match p.shape {
                    Shape::Box { half_extents_m } => (
                        GeomShape::Box {
                            half_extents: Vector3::from(half_extents_m),
                        },
                        UnitQuaternion::identity(),
                    ),
                    Shape::Sphere { radius_m } => (
                        GeomShape::Sphere { radius: radius_m },
                        UnitQuaternion::identity(),
                    ),
                    Shape::CapsuleX {
                        radius_m,
                        half_length_m,
                    } => (
                        GeomShape::Capsule {
                            radius: radius_m,
                            half_length: half_length_m,
                        },
                        z_to(Vector3::x()),
                    ),
                };
                GeomModel {
                    name: p.name.clone(),
                    shape,
                    position: Vector3::from(p.position_m),
                    rotation,
                    mass_kg: p.mass_kg,
                    friction: c.body_friction,
                    collide: p.collide,
                    foot: None,
                }
            })
            .collect();
        let geometry = Leg::ALL
            .map(|leg| spec.geometry(leg))
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        let geometry: [LegGeometry; 4] = geometry.try_into().expect("four legs");
        let (lo, hi) = (
            spec.servo.command_range_rad[0],
            spec.servo.command_range_rad[1],
        );
        let mut bodies = vec![];
        let mut joints = vec![];
        let mut feet = vec![];
        let mut leg_bodies = vec![];
        for leg in Leg::ALL {
            let d = spec.design(leg);
            let g = &geometry[leg.index()];
            let hip = Vector3::from(spec.hip_position(leg));
            // Two servos on the trunk at the hip (non-colliding lumped masses).
            for k in 1..=2 {
                trunk_geoms.push(GeomModel {
                    name: format!("{leg}_servo{k}"),
                    shape: GeomShape::Box {
                        half_extents: Vector3::new(0.006, 0.004, 0.006),
                    },
                    position: hip - Vector3::new(0.0, leg.side_sign() * 0.006 * k as f64, 0.0),
                    rotation: UnitQuaternion::identity(),
                    mass_kg: d.servo_mass_kg,
                    friction: c.body_friction,
                    collide: false,
                    foot: None,
                });
            }
            let l1 = d.links.l1_m;
            let thigh_geom = capsule_between(
                format!("{leg}_thigh"),
                Vector3::zeros(),
                Vector3::new(0.0, 0.0, -l1),
                d.link_radius_m,
                d.thigh_mass_kg,
                c.body_friction,
                None,
            );
            let ankle = g.ankle_in_shank_frame();
            let tip = g.foot_in_shank_frame();
            let ankle = Vector3::new(ankle.x, 0.0, ankle.z);
            let tip = Vector3::new(tip.x, 0.0, tip.z);
            let shank_geom = capsule_between(
                format!("{leg}_shank"),
                Vector3::zeros(),
                ankle,
                d.link_radius_m,
                d.shank_mass_kg,
                c.body_friction,
                None,
            );
            let foot_geom = capsule_between(
                format!("{leg}_foot"),
                ankle,
                tip,
                c.foot_radius_m,
                d.foot_mass_kg,
                c.foot_friction,
                Some(leg),
            );
            // Joint ranges: the motor box mapped through the transmission.
            let hip_range = {
                let a = g
                    .motors_to_joints(MotorSignals { q1: lo, q2: 0.0 })
                    .joints
                    .hip;
                let b = g
                    .motors_to_joints(MotorSignals { q1: hi, q2: 0.0 })
                    .joints
                    .hip;
                (a.min(b), a.max(b))
            };
            let knee_range = {
                let a = g
                    .motors_to_joints(MotorSignals { q1: 0.0, q2: lo })
                    .joints
                    .knee;
                let b = g
                    .motors_to_joints(MotorSignals { q1: 0.0, q2: hi })
                    .joints
                    .knee;
                (a.min(b), a.max(b))
            };
            leg_bodies.push((
                leg,
                hip,
                l1,
                thigh_geom,
                shank_geom,
                foot_geom,
                tip,
                hip_range,
                knee_range,
                d.kp_nm_per_rad,
            ));
        }
        let (m, com, inertia) = composite(&trunk_geoms);
        bodies.push(BodyModel {
            name: "trunk".into(),
            parent: None,
            joint: None,
            passive_joint: None,
            position_in_parent: Vector3::zeros(),
            mass_kg: m,
            com,
            inertia,
            geoms: trunk_geoms,
        });
        let s = &spec.servo;
        for (leg, hip, l1, thigh_geom, shank_geom, foot_geom, tip, hip_range, knee_range, kp) in
            leg_bodies
        {
            let thigh = bodies.len();
            let (m, com, inertia) = composite(std::slice::from_ref(&thigh_geom));
            bodies.push(BodyModel {
                name: format!("{leg}_thigh"),
                parent: Some(0),
                joint: Some(joint_index(leg, JointKind::Hip)),
                passive_joint: None,
                position_in_parent: hip,
                mass_kg: m,
                com,
                inertia,
                geoms: vec![thigh_geom],
            });
            let shank = bodies.len();
            let geoms = vec![shank_geom, foot_geom];
            let (m, com, inertia) = composite(&geoms);
            bodies.push(BodyModel {
                name: format!("{leg}_shank"),
                parent: Some(thigh),
                joint: Some(joint_index(leg, JointKind::Knee)),
                passive_joint: None,
                position_in_parent: Vector3::new(0.0, 0.0, -l1),
                mass_kg: m,
                com,
                inertia,
                geoms,
            });
            feet.push(FootModel {
                leg,
                body: shank,
                geom: 1,
                tip,
            });
            for (kind, parent, child, range) in [
                (JointKind::Hip, 0, thigh, hip_range),
                (JointKind::Knee, thigh, shank, knee_range),
            ] {
                joints.push(JointModel {
                    name: format!(
                        "{leg}_{}",
                        if kind == JointKind::Hip {
                            "hip"
                        } else {
                            "knee"
                        }
                    ),
                    leg,
                    kind,
                    parent,
                    child,
                    axis: Vector3::y(),
                    range_rad: range,
                    command_range_rad: range,
                    kp,
                    kd: s.kd_nms_per_rad,
                    torque_limit: s.torque_limit_nm,
                    damping: s.joint_damping_nms_per_rad,
                    armature: s.armature_kgm2,
                });
            }
        }
        debug_assert_eq!(joints.len(), NUM_JOINTS);
        Ok(RobotModel {
            name: spec.name.clone(),
            timestep_s: spec.simulation.timestep_s,
            gravity_mps2: spec.simulation.gravity_mps2,
            bodies,
            joints,
            imu_position: Vector3::from(spec.trunk.imu_position_m),
            feet: feet.try_into().expect("four feet"),
            geometry,
            command_range_rad: (lo, hi),
            mechanism: Mechanism::Rigid,
            passive_joints: vec![],
            tendons: vec![],
            sites: vec![],
            dynamics: None,
        })
    }

    /// Total mass (kg).
    pub fn total_mass_kg(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass_kg).sum()
    }

    /// Joint angles of `leg` from a full joint vector.
    pub(crate) fn leg_joints(q: &[f64; NUM_JOINTS], leg: Leg) -> JointAngles {
        JointAngles {
            hip: q[2 * leg.index()],
            knee: q[2 * leg.index() + 1],
        }
    }

    /// Position of every body frame in the trunk frame for joint angles `q` (m), with each body's
    /// rotation relative to the trunk (about `+y`, rad).
    /// Passive joints are at their start angles ([`PassiveJointModel::start_rad`]).
    pub fn body_frames(&self, q: &[f64; NUM_JOINTS]) -> Vec<(Vector3<f64>, f64)> {
        let passive: Vec<f64> = self.passive_joints.iter().map(|p| p.start_rad).collect();
        self.body_frames_with(q, &passive)
    }

    /// [`body_frames`](Self::body_frames) with the passive joints at `passive` (rad, one per
    /// passive joint; missing entries count as 0).
    pub fn body_frames_with(
        &self,
        q: &[f64; NUM_JOINTS],
        passive: &[f64],
    ) -> Vec<(Vector3<f64>, f64)> {
        let mut out: Vec<(Vector3<f64>, f64)> = Vec::with_capacity(self.bodies.len());
        for b in &self.bodies {
            let angle = match (b.joint, b.passive_joint) {
                (Some(j), _) => q[j],
                (None, Some(p)) => passive.get(p).copied().unwrap_or(0.0),
                (None, None) => 0.0,
            };
            match b.parent {
                Some(p) => {
                    let (pp, pa) = out[p];
                    let r = Rotation3::from_axis_angle(&Vector3::y_axis(), pa);
                    out.push((pp + r * b.position_in_parent, pa + angle));
                }
                None => out.push((Vector3::zeros(), 0.0)),
            }
        }
        out
    }

    /// Foot points of all legs in the trunk frame for joint angles `q` (m).
    pub fn feet_in_trunk(&self, q: &[f64; NUM_JOINTS]) -> [Vector3<f64>; 4] {
        let frames = self.body_frames(q);
        self.feet.map(|f| {
            let (p, a) = frames[f.body];
            p + Rotation3::from_axis_angle(&Vector3::y_axis(), a) * f.tip
        })
    }
}

#[cfg(test)]
mod tests {
    use super::inertia::solid_inertia;
    use super::*;
    use crate::kinematics::PlanePoint;

    fn model() -> RobotModel {
        RobotModel::compile(&RobotSpec::shipped()).unwrap()
    }

    #[test]
    fn masses_add_up_to_the_authors_total() {
        let m = model();
        assert!((m.total_mass_kg() - 0.338).abs() < 1e-12);
        assert!((m.bodies[1].mass_kg - 0.001).abs() < 1e-15);
        assert!((m.bodies[2].mass_kg - 0.0026).abs() < 1e-15);
    }

    #[test]
    fn inertias_are_physical() {
        for b in model().bodies {
            let (p, _) = b.principal_inertia();
            assert!(p.iter().all(|v| *v > 0.0), "{}: {p:?}", b.name);
            // Triangle inequality of principal moments.
            assert!(
                p[0] + p[1] >= p[2] - 1e-15
                    && p[1] + p[2] >= p[0] - 1e-15
                    && p[0] + p[2] >= p[1] - 1e-15
            );
        }
    }

    #[test]
    fn box_inertia_matches_closed_form() {
        let i = solid_inertia(
            &GeomShape::Box {
                half_extents: Vector3::new(0.048, 0.0115, 0.025),
            },
            0.15,
        );
        assert!((i[(0, 0)] - 0.15 * (0.023f64.powi(2) + 0.05f64.powi(2)) / 12.0).abs() < 1e-15);
    }

    #[test]
    fn capsule_tends_to_rod_and_sphere() {
        // Very long thin capsule ~ rod m L^2 / 12.
        let i = solid_inertia(
            &GeomShape::Capsule {
                radius: 1e-6,
                half_length: 0.5,
            },
            1.0,
        );
        assert!((i[(0, 0)] - 1.0 / 12.0).abs() < 1e-5);
        let i = solid_inertia(
            &GeomShape::Capsule {
                radius: 0.1,
                half_length: 0.0,
            },
            1.0,
        );
        assert!((i[(0, 0)] - 0.4 * 0.01).abs() < 1e-12);
    }

    #[test]
    fn tree_fk_matches_leg_kinematics() {
        let m = model();
        let spec = RobotSpec::shipped();
        let mut q = [0.0; NUM_JOINTS];
        let targets = [
            PlanePoint::new(0.02, -0.04),
            PlanePoint::new(-0.01, -0.05),
            PlanePoint::new(0.0, -0.05),
            PlanePoint::new(0.025, -0.047),
        ];
        for leg in Leg::ALL {
            let s = m.geometry[leg.index()]
                .inverse(targets[leg.index()])
                .unwrap();
            q[2 * leg.index()] = s.joints.hip;
            q[2 * leg.index() + 1] = s.joints.knee;
        }
        let feet = m.feet_in_trunk(&q);
        for leg in Leg::ALL {
            let hip = Vector3::from(spec.hip_position(leg));
            let f = feet[leg.index()] - hip;
            let t = targets[leg.index()];
            assert!(
                (f.x - t.x).abs() < 1e-12 && (f.z - t.z).abs() < 1e-12 && f.y.abs() < 1e-12,
                "{leg}: {f:?}"
            );
        }
    }

    #[test]
    fn foot_geom_ends_at_the_foot_point() {
        let m = model();
        for f in m.feet {
            let g = &m.bodies[f.body].geoms[f.geom];
            assert_eq!(g.foot, Some(f.leg));
            let (_, b) = g.capsule_endpoints().unwrap();
            assert!((b - f.tip).norm() < 1e-12);
        }
    }

    #[test]
    fn joint_ranges_contain_the_stand_pose() {
        let m = model();
        for leg in Leg::ALL {
            let c = if leg.kind() == crate::leg::LegKind::Front {
                -0.045
            } else {
                -0.05
            };
            let s = m.geometry[leg.index()]
                .inverse(PlanePoint::new(0.0, c))
                .unwrap();
            let hip = &m.joints[2 * leg.index()];
            let knee = &m.joints[2 * leg.index() + 1];
            assert!(hip.range_rad.0 < s.joints.hip && s.joints.hip < hip.range_rad.1);
            assert!(
                knee.range_rad.0 < s.joints.knee && s.joints.knee < knee.range_rad.1,
                "{leg} {:?} {}",
                knee.range_rad,
                s.joints.knee
            );
        }
    }
}
