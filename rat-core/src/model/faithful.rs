//! Compiling the faithful twin ([`FaithfulSpec`]) into a [`RobotModel`].
//!
//! Bodies: the trunk (0), then per leg `l` (LF, RF, LH, RH) the thigh `1 + 4 l` (servo joint m1,
//! crate-wide joint `2 l`), the shank `2 + 4 l` (passive knee `2 l`), the foot `3 + 4 l` (passive
//! ankle `2 l + 1`) and the reel `4 + 4 l` (servo joint m2, crate-wide joint `2 l + 1`). Body frames
//! are parallel to the trunk's at zero joint angles (every joint turns about `+y`, so a leg frame's
//! pitch is carried by the geometry); each body's origin is its joint's axis.

use super::{
    BodyModel, FaithfulDynamics, FootModel, GeomModel, GeomShape, JointModel, Mechanism,
    PassiveJointModel, PassiveKind, RobotModel, SiteModel,
};
use crate::error::SpecError;
use crate::kinematics::LegGeometry;
use crate::leg::{JointKind, Leg, LegKind};
use crate::spec::{ColliderShape, ColliderSpec, FaithfulSpec, LinkSpec, RobotSpec, TendonLegSpec};
use crate::tendon::{TendonClosedForm, TendonModel, TendonRoute, leg_to_trunk, plane};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Margin kept between the start pose's tendon length and its maximum (m): more than the start
/// noise of the reel (0.01 rad x 8 mm).
const START_TENDON_MARGIN_M: f64 = 0.0005;

fn shape(s: &ColliderShape) -> GeomShape {
    match *s {
        ColliderShape::Box { half_extents_m } => GeomShape::Box {
            half_extents: Vector3::from(half_extents_m),
        },
        ColliderShape::Sphere { radius_m } => GeomShape::Sphere { radius: radius_m },
        ColliderShape::Capsule {
            radius_m,
            half_length_m,
        } => GeomShape::Capsule {
            radius: radius_m,
            half_length: half_length_m,
        },
        ColliderShape::Cylinder {
            radius_m,
            half_length_m,
        } => GeomShape::Cylinder {
            radius: radius_m,
            half_length: half_length_m,
        },
    }
}

/// Frame of one leg: where its leg frame sits in the trunk and how it is turned.
struct LegFrame {
    hip: Vector3<f64>,
    pitch: f64,
    side: f64,
}

impl LegFrame {
    /// A leg-frame vector in trunk axes.
    fn vec(&self, p: [f64; 3]) -> Vector3<f64> {
        leg_to_trunk(p, self.pitch, self.side)
    }

    /// A leg-frame orientation (extrinsic rpy, deg) in trunk axes.
    fn rot(&self, rpy_deg: [f64; 3]) -> UnitQuaternion<f64> {
        let [r, p, y] = rpy_deg.map(f64::to_radians);
        // Mirroring y turns (roll, pitch, yaw) into (-roll, pitch, -yaw).
        let local = UnitQuaternion::from_euler_angles(self.side * r, p, self.side * y);
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.pitch) * local
    }

    fn inertia(&self, i: [[f64; 3]; 3]) -> Matrix3<f64> {
        let m = Matrix3::from_diagonal(&Vector3::new(1.0, self.side, 1.0));
        let r = Rotation3::from_axis_angle(&Vector3::y_axis(), self.pitch);
        let i = Matrix3::from_fn(|a, b| i[a][b]);
        r.matrix() * m * i * m * r.matrix().transpose()
    }
}

fn geom(
    prefix: &str,
    c: &ColliderSpec,
    frame: &LegFrame,
    origin_leg: [f64; 3],
    friction: crate::spec::Friction,
    foot: Option<Leg>,
) -> GeomModel {
    let rel = [0, 1, 2].map(|k| c.position_m[k] - origin_leg[k]);
    GeomModel {
        name: format!("{prefix}{}", c.name),
        shape: shape(&c.shape),
        position: frame.vec(rel),
        rotation: frame.rot(c.rpy_deg),
        mass_kg: 0.0,
        friction,
        collide: true,
        foot,
    }
}

/// A leg link as a body: mass properties from the spec, geoms in the body frame whose origin is
/// `origin_leg` (leg frame).
#[allow(clippy::too_many_arguments)]
fn link_body(
    name: String,
    parent: usize,
    joint: (Option<usize>, Option<usize>),
    position_in_parent: Vector3<f64>,
    link: &LinkSpec,
    frame: &LegFrame,
    origin_leg: [f64; 3],
    spec: &RobotSpec,
    leg: Leg,
    foot_collider: Option<&str>,
) -> BodyModel {
    let prefix = format!("{leg}_");
    let c = &spec.contact;
    let geoms = link
        .colliders
        .iter()
        .map(|g| {
            let is_foot = foot_collider == Some(g.name.as_str());
            let friction = if is_foot {
                c.foot_friction
            } else {
                c.body_friction
            };
            geom(
                &prefix,
                g,
                frame,
                origin_leg,
                friction,
                is_foot.then_some(leg),
            )
        })
        .collect();
    let rel = [0, 1, 2].map(|k| link.com_m[k] - origin_leg[k]);
    BodyModel {
        name,
        parent: Some(parent),
        joint: joint.0,
        passive_joint: joint.1,
        position_in_parent,
        mass_kg: link.mass_kg,
        com: frame.vec(rel),
        inertia: frame.inertia(link.inertia_kgm2),
        geoms,
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Compiles the faithful twin (the spec is validated by the caller).
pub(super) fn compile(spec: &RobotSpec, f: &FaithfulSpec) -> Result<RobotModel, SpecError> {
    let c = &spec.contact;
    let trunk_frame = LegFrame {
        hip: Vector3::zeros(),
        pitch: 0.0,
        side: 1.0,
    };
    let mut bodies = vec![BodyModel {
        name: "trunk".into(),
        parent: None,
        joint: None,
        passive_joint: None,
        position_in_parent: Vector3::zeros(),
        mass_kg: f.trunk.mass_kg,
        com: Vector3::from(f.trunk.com_m),
        inertia: Matrix3::from_fn(|a, b| f.trunk.inertia_kgm2[a][b]),
        geoms: f
            .trunk
            .colliders
            .iter()
            .map(|g| geom("", g, &trunk_frame, [0.0; 3], c.body_friction, None))
            .collect(),
    }];
    let geometry = Leg::ALL
        .map(|leg| spec.geometry(leg))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let geometry: [LegGeometry; 4] = geometry.try_into().expect("four legs");
    let (lo, hi) = (
        spec.servo.command_range_rad[0],
        spec.servo.command_range_rad[1],
    );
    let s = &spec.servo;
    let mut joints = vec![];
    let mut passive = vec![];
    let mut tendons = vec![];
    let mut sites = vec![];
    let mut feet = vec![];
    for leg in Leg::ALL {
        let l: &TendonLegSpec = match leg.kind() {
            LegKind::Front => &f.front,
            LegKind::Hind => &f.hind,
        };
        let frame = LegFrame {
            hip: Vector3::from(spec.hip_position(leg)),
            pitch: l.frame_pitch_deg.to_radians(),
            side: leg.side_sign(),
        };
        let kp = spec.design(leg).kp_nm_per_rad;
        let deg = |r: [f64; 2]| (r[0].to_radians(), r[1].to_radians());
        let (thigh, shank, foot, reel) = (
            bodies.len(),
            bodies.len() + 1,
            bodies.len() + 2,
            bodies.len() + 3,
        );
        let m1 = crate::leg::joint_index(leg, JointKind::Hip);
        let m2 = crate::leg::joint_index(leg, JointKind::Knee);
        let (knee_j, ankle_j) = (passive.len(), passive.len() + 1);
        bodies.push(link_body(
            format!("{leg}_thigh"),
            0,
            (Some(m1), None),
            frame.hip,
            &l.thigh,
            &frame,
            [0.0; 3],
            spec,
            leg,
            None,
        ));
        bodies.push(link_body(
            format!("{leg}_shank"),
            thigh,
            (None, Some(knee_j)),
            frame.vec(l.knee.position_m),
            &l.shank,
            &frame,
            l.knee.position_m,
            spec,
            leg,
            None,
        ));
        bodies.push(link_body(
            format!("{leg}_foot"),
            shank,
            (None, Some(ankle_j)),
            frame.vec(sub(l.ankle.position_m, l.knee.position_m)),
            &l.foot,
            &frame,
            l.ankle.position_m,
            spec,
            leg,
            Some(&l.foot_collider),
        ));
        bodies.push(link_body(
            format!("{leg}_reel"),
            0,
            (Some(m2), None),
            frame.hip + frame.vec(l.reel.axis_m),
            &l.reel.link,
            &frame,
            l.reel.axis_m,
            spec,
            leg,
            None,
        ));
        for (kind, child, range) in [
            (JointKind::Hip, thigh, deg(l.hip_range_deg)),
            (JointKind::Knee, reel, deg(l.reel_range_deg)),
        ] {
            joints.push((
                crate::leg::joint_index(leg, kind),
                JointModel {
                    name: format!("{leg}_{}", if kind == JointKind::Hip { "m1" } else { "m2" }),
                    leg,
                    kind,
                    parent: 0,
                    child,
                    axis: Vector3::y(),
                    range_rad: range,
                    command_range_rad: (lo, hi),
                    kp,
                    kd: s.kd_nms_per_rad,
                    torque_limit: s.torque_limit_nm,
                    damping: s.joint_damping_nms_per_rad,
                    armature: s.armature_kgm2,
                },
            ));
        }
        // The start pose: the stand command, the ankle at its spring rest, the knee at its rest
        // unless the tendon would be too long there, then where it is just short of taut.
        let closed = TendonClosedForm::new(
            plane(l.reel.axis_m),
            l.reel.radius_m,
            plane(l.tendon.anchor_m),
            plane(l.tendon.side_m),
            plane(l.knee.position_m),
            plane(l.tendon.pickup_m),
        );
        let m2_stand = l.stand_command_rad[1];
        let knee_range = deg(l.knee.range_deg);
        let inside = |r: (f64, f64), v: f64| v.clamp(r.0 + 1e-3, r.1 - 1e-3);
        let rest = l.knee.rest_deg.to_radians();
        let mut knee_start = inside(knee_range, rest);
        let limit = l.tendon.length_max_m - START_TENDON_MARGIN_M;
        if closed.length_m(m2_stand, knee_start) > limit {
            knee_start = closed
                .taut_knee_rad(m2_stand, limit, knee_range, rest)
                .ok_or_else(|| {
                    SpecError::invalid(
                        "robot",
                        format!("faithful.{}.stand_command_rad", leg.kind()),
                        format!("{:?}", l.stand_command_rad),
                        "no knee angle inside the knee's range keeps the tendon within length_max_m at this reel angle",
                    )
                })?;
        }
        let (wlo, whi) = closed.wrapped_m2_rad;
        let (rlo, rhi) = (
            lo.max(deg(l.reel_range_deg).0),
            hi.min(deg(l.reel_range_deg).1),
        );
        if !(wlo < rlo && rhi < whi) {
            return Err(SpecError::invalid(
                "robot",
                format!("faithful.{}.tendon.anchor_m", leg.kind()),
                format!("{:?}", l.tendon.anchor_m),
                format!(
                    "the tendon must stay wrapped on the reel over the reel's commands [{rlo:.3}, {rhi:.3}] rad; this route wraps for m2 in ({wlo:.3}, {whi:.3}) rad"
                ),
            ));
        }
        for (kind, j, parent, child, range) in [
            (PassiveKind::Knee, &l.knee, thigh, shank, knee_range),
            (
                PassiveKind::Ankle,
                &l.ankle,
                shank,
                foot,
                deg(l.ankle.range_deg),
            ),
        ] {
            let start = match kind {
                PassiveKind::Knee => knee_start,
                PassiveKind::Ankle => inside(range, j.rest_deg.to_radians()),
            };
            passive.push(PassiveJointModel {
                name: format!(
                    "{leg}_{}",
                    if kind == PassiveKind::Knee {
                        "knee"
                    } else {
                        "ankle"
                    }
                ),
                leg,
                kind,
                parent,
                child,
                axis: Vector3::y(),
                range_rad: range,
                stiffness: j.stiffness_nm_per_rad,
                rest_rad: j.rest_deg.to_radians(),
                damping: j.damping_nms_per_rad,
                armature: j.armature_kgm2,
                start_rad: start,
            });
        }
        let site = |sites: &mut Vec<SiteModel>, name: &str, body: usize, p: Vector3<f64>| {
            sites.push(SiteModel {
                name: format!("{leg}_{name}"),
                body,
                position: p,
            });
            sites.len() - 1
        };
        let anchor_site = site(
            &mut sites,
            "tendon_anchor",
            reel,
            frame.vec(sub(l.tendon.anchor_m, l.reel.axis_m)),
        );
        let side_site = site(
            &mut sites,
            "tendon_side",
            0,
            frame.hip + frame.vec(l.tendon.side_m),
        );
        let router_site = site(&mut sites, "tendon_router", thigh, Vector3::zeros());
        let pickup_site = site(
            &mut sites,
            "tendon_pickup",
            shank,
            frame.vec(sub(l.tendon.pickup_m, l.knee.position_m)),
        );
        let tip = frame.vec(sub(l.foot_site_m, l.ankle.position_m));
        site(&mut sites, "foot_point", foot, tip);
        let reel_geom = bodies[reel]
            .geoms
            .iter()
            .position(|g| matches!(g.shape, GeomShape::Cylinder { radius, .. } if (radius - l.reel.radius_m).abs() < 1e-12))
            .ok_or_else(|| {
                SpecError::invalid(
                    "robot",
                    format!("faithful.{}.reel.link.colliders", leg.kind()),
                    l.reel.link.colliders.len(),
                    "the reel needs a cylinder collider of radius reel.radius_m (the tendon wraps on it)",
                )
            })?;
        tendons.push(TendonModel {
            name: format!("{leg}_tendon"),
            leg,
            reel_joint: m2,
            knee_joint: knee_j,
            closed_form: closed,
            length_max_m: l.tendon.length_max_m,
            limit_softness: l.tendon.limit_softness,
            route: TendonRoute {
                anchor_site,
                reel_body: reel,
                reel_geom,
                side_site,
                router_site,
                pickup_site,
            },
        });
        let geom = bodies[foot]
            .geoms
            .iter()
            .position(|g| g.foot == Some(leg))
            .expect("the foot collider is validated");
        feet.push(FootModel {
            leg,
            body: foot,
            geom,
            tip,
        });
    }
    joints.sort_by_key(|(j, _)| *j);
    Ok(RobotModel {
        name: spec.name.clone(),
        timestep_s: spec.simulation.timestep_s,
        gravity_mps2: spec.simulation.gravity_mps2,
        bodies,
        joints: joints.into_iter().map(|(_, j)| j).collect(),
        imu_position: Vector3::from(spec.trunk.imu_position_m),
        feet: feet.try_into().expect("four feet"),
        geometry,
        command_range_rad: (lo, hi),
        mechanism: Mechanism::Tendon,
        passive_joints: passive,
        tendons,
        sites,
        dynamics: Some(FaithfulDynamics {
            integrator: f.integrator,
            contact_softness: f.contact_softness,
            impratio: f.impratio,
        }),
    })
}

#[cfg(test)]
mod tests {
    use crate::leg::Leg;
    use crate::model::{Mechanism, PassiveKind, RobotModel};
    use crate::spec::RobotSpec;
    use nalgebra::Vector3;

    fn model() -> RobotModel {
        RobotModel::compile(&RobotSpec::faithful()).unwrap()
    }

    #[test]
    fn bodies_masses_and_joints_are_the_authors() {
        let m = model();
        assert_eq!(m.mechanism, Mechanism::Tendon);
        assert_eq!(m.bodies.len(), 17);
        assert_eq!(m.passive_joints.len(), 8);
        assert_eq!(m.tendons.len(), 4);
        // docs/authors-model.md section 2: 0.338 kg (0.33799 measured), trunk 315.5 g.
        assert!(
            (m.total_mass_kg() - 0.33799).abs() < 1e-5,
            "{}",
            m.total_mass_kg()
        );
        assert_eq!(m.bodies[0].mass_kg, 0.3155);
        for leg in Leg::ALL {
            let j = &m.joints[2 * leg.index()];
            assert_eq!(j.name, format!("{leg}_m1"));
            assert_eq!(j.command_range_rad, (-1.57, 1.57));
            assert_eq!(j.armature, 6.5e-4);
            assert_eq!(m.joints[2 * leg.index() + 1].name, format!("{leg}_m2"));
        }
        let knee = &m.passive_joints[0];
        assert_eq!((knee.kind, knee.stiffness), (PassiveKind::Knee, 0.135));
        assert!((knee.rest_rad + 50f64.to_radians()).abs() < 1e-12);
        assert_eq!(knee.armature, 6.5e-5);
        let hind_knee = &m.passive_joints[4];
        assert_eq!((hind_knee.leg, hind_knee.stiffness), (Leg::LH, 0.19));
    }

    #[test]
    fn the_reference_pose_puts_every_point_where_the_authors_model_has_it() {
        // Hips, knees and foot sites from the IMU in the reference pose (all joints at zero),
        // docs/authors-model.md section 2 and authors-model-facts.json (pos_from_imu_ref_pose).
        let m = model();
        let frames = m.body_frames_with(&[0.0; 8], &[0.0; 8]);
        let near = |a: Vector3<f64>, b: [f64; 3], what: &str| {
            assert!(
                (a - Vector3::from(b)).norm() < 2e-6,
                "{what}: {a:?} vs {b:?}"
            );
        };
        near(frames[1].0, [0.0425, 0.0365, -0.0164], "LF hip");
        near(frames[2].0, [0.0425, 0.0365, -0.0459], "LF knee");
        near(frames[3].0, [0.0425, 0.0365, -0.0684], "LF ankle");
        near(frames[4].0, [0.0425, 0.0365, -0.0036], "LF reel");
        near(frames[6].0, [0.0425, -0.0365, -0.0459], "RF knee");
        near(frames[10].0, [-0.0762294, 0.0425, -0.0414265], "LH knee");
        near(frames[11].0, [-0.106618, 0.0425, -0.0440317], "LH ankle");
        near(frames[12].0, [-0.0800304, 0.0425, 0.00291083], "LH reel");
        // The LH foot site: 20.5 mm down the foot from the ankle, in the pitched leg frame.
        let f = m.feet[2];
        let (p, a) = frames[f.body];
        assert_eq!(a, 0.0);
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), -4.9f64.to_radians());
        near(
            p + f.tip,
            (frames[11].0 + r * Vector3::new(0.0, 0.0, -0.0205)).into(),
            "LH foot",
        );
    }

    #[test]
    fn faithful_fields_have_typed_errors_with_their_ranges() {
        let text = crate::spec::robot_text_faithful();
        let bad = text.replace(
            "stiffness_nm_per_rad = 0.135",
            "stiffness_nm_per_rad = -1.0",
        );
        match RobotSpec::from_toml_str(&bad, "bad.toml").unwrap_err() {
            crate::error::SpecError::Invalid { field, reason, .. } => {
                assert_eq!(field, "faithful.front.knee.stiffness_nm_per_rad");
                assert!(reason.contains("[0, 100]"), "{reason}");
            }
            e => panic!("{e}"),
        }
        let bad = text.replace("length_max_m = 0.060", "length_max_m = 2.0");
        assert!(matches!(
            RobotSpec::from_toml_str(&bad, "bad.toml").unwrap_err(),
            crate::error::SpecError::Invalid { field, .. } if field == "faithful.hind.tendon.length_max_m"
        ));
        let bad = text.replace("foot_collider = \"foot\"", "foot_collider = \"toe\"");
        assert!(matches!(
            RobotSpec::from_toml_str(&bad, "bad.toml").unwrap_err(),
            crate::error::SpecError::Invalid { field, .. } if field == "faithful.front.foot_collider"
        ));
        // A rigid-twin mass in the faithful twin's leg design is rejected, not ignored.
        let bad = text.replace(
            "kp_nm_per_rad = 300.0",
            "kp_nm_per_rad = 300.0\nthigh_mass_kg = 0.001",
        );
        assert!(matches!(
            RobotSpec::from_toml_str(&bad, "bad.toml").unwrap_err(),
            crate::error::SpecError::Invalid { field, .. } if field == "legs.front.thigh_mass_kg"
        ));
        let spec = RobotSpec::faithful();
        assert_eq!(
            RobotSpec::from_toml_str(&spec.to_toml(), "round trip").unwrap(),
            spec
        );
    }
}
