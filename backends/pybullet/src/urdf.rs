//! The compiled robot ([`RobotModel`]) as URDF text for pybullet.
//!
//! pybullet's MJCF importer drops masses, actuators, sensors and the timestep, so the backend
//! compiles [`RobotModel`] into URDF instead and loads it with `URDF_USE_INERTIA_FROM_FILE` (without
//! that flag pybullet recomputes inertias from the collision shapes). The same text is checked in
//! at [`GENERATED_URDF_PATH`] for users who want to open the twin in pybullet directly; a test fails
//! when that file drifts from what the spec generates (`cargo run -p rat-pybullet --example
//! write-urdf` rewrites it).
//!
//! Layout:
//! - link `trunk` (the base), then per leg `<leg>_thigh` (revolute `<leg>_hip` about `+y`),
//!   `<leg>_shank` (revolute `<leg>_knee` about `+y`) and `<leg>_foot` (fixed joint
//!   `<leg>_foot_fixed` at the shank frame). Link frames are the model's body frames.
//! - The foot capsule sits in its own mass-less link because pybullet's friction is per link, not
//!   per shape: the shank capsule has the body friction, the foot the foot friction. The shank
//!   link carries the whole rigid body's mass, centre of mass and inertia (shank and foot), so the
//!   dynamics are the model's.
//! - Inertials are written in their principal frames (`<inertial><origin rpy>` plus a diagonal
//!   tensor), so pybullet does not have to diagonalise anything.
//! - Joint limits are the model's ranges. Joint damping is *not* in `<dynamics>`: pybullet applies
//!   it as an explicit torque, which is unstable on gram-scale links at 2 ms; the backend folds the
//!   spec's damping into its servo law instead (see [`crate::servo`]).
//! - `<contact>` holds each link's spec friction; the backend overrides it per terrain so that
//!   Bullet's product rule yields the spec's pair rule (see [`crate::friction`]).
//! - Collision geoms are those the model marks as colliding (the servo blocks are visual only);
//!   robot self-collision is off (pybullet's default without `URDF_USE_SELF_COLLISION`).

use rat_core::error::BackendError;
use rat_core::leg::Leg;
use rat_core::model::{GeomModel, GeomShape, RobotModel};
use rat_core::nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use std::fmt::Write;

/// Where the generated URDF is checked in, relative to the workspace root.
pub const GENERATED_URDF_PATH: &str = "models/generated/pybullet/rat.urdf";

/// Name of the foot link of `leg` in the URDF of `model`: `<leg>_foot`, or `<leg>_foot_contact`
/// when a body of the model already has that name (the faithful twin's foot body).
pub fn foot_link_name(model: &RobotModel, leg: Leg) -> String {
    let name = format!("{leg}_foot");
    if model.bodies.iter().any(|b| b.name == name) {
        format!("{name}_contact")
    } else {
        name
    }
}

/// A number with 12 significant digits, printed without exponent (shortest round-trip form of the
/// rounded value): stable across platforms and far below any physical tolerance.
fn num(x: f64) -> String {
    // Below 1e-15 (femtometres, 1e-15 kg m^2) a value is rounding noise of a zero.
    if x.abs() < 1e-15 || !x.is_finite() {
        return "0".into();
    }
    let rounded: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    if rounded == 0.0 {
        "0".into()
    } else {
        format!("{rounded}")
    }
}

fn vec3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", num(v.x), num(v.y), num(v.z))
}

fn rpy(q: &UnitQuaternion<f64>) -> String {
    let (r, p, y) = q.euler_angles();
    format!("{} {} {}", num(r), num(p), num(y))
}

/// Principal moments (kg m^2) of an inertia tensor and the rotation from the principal frame to
/// the body frame, chosen as close to the identity as possible (for readable, stable URDF).
///
/// A tensor whose only coupling is `xz` (every body of the twin: all its geoms lie in the `xz`
/// plane of their body) is diagonalised in closed form by a rotation about `y`; anything else by
/// a symmetric eigen-decomposition with the axes matched to the body axes.
pub fn principal_frame(inertia: &Matrix3<f64>) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let i = inertia;
    let scale = i.trace().abs().max(f64::MIN_POSITIVE);
    let tiny = |v: f64| v.abs() <= 1e-12 * scale;
    let rot = if tiny(i[(0, 1)]) && tiny(i[(1, 2)]) {
        if tiny(i[(0, 2)]) {
            Rotation3::identity()
        } else {
            // The root of tan(2 phi) = 2 Ixz / (Izz - Ixx) in (-pi/4, pi/4]: the smallest rotation.
            let d = i[(2, 2)] - i[(0, 0)];
            let phi = if d.abs() <= 1e-15 * scale {
                std::f64::consts::FRAC_PI_4.copysign(i[(0, 2)])
            } else {
                0.5 * (2.0 * i[(0, 2)] / d).atan()
            };
            Rotation3::from_axis_angle(&Vector3::y_axis(), phi)
        }
    } else {
        let eig = rat_core::nalgebra::SymmetricEigen::new(*i);
        let mut used = [false; 3];
        let mut m = Matrix3::zeros();
        for k in 0..3 {
            let (best, _) = (0..3)
                .filter(|c| !used[*c])
                .map(|c| (c, eig.eigenvectors[(k, c)].abs()))
                .fold(
                    (usize::MAX, -1.0),
                    |acc, x| if x.1 > acc.1 { x } else { acc },
                );
            used[best] = true;
            let mut col = eig.eigenvectors.column(best).into_owned();
            if col[k] < 0.0 {
                col = -col;
            }
            m.set_column(k, &col);
        }
        if m.determinant() < 0.0 {
            let c = -m.column(2).into_owned();
            m.set_column(2, &c);
        }
        Rotation3::from_matrix(&m)
    };
    let d = rot.matrix().transpose() * i * rot.matrix();
    (
        Vector3::new(d[(0, 0)], d[(1, 1)], d[(2, 2)]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

fn geometry(shape: &GeomShape) -> String {
    match *shape {
        GeomShape::Box { half_extents } => {
            format!("<box size=\"{}\"/>", vec3(&(half_extents * 2.0)))
        }
        GeomShape::Sphere { radius } => format!("<sphere radius=\"{}\"/>", num(radius)),
        GeomShape::Capsule {
            radius,
            half_length,
        } => {
            format!(
                "<capsule radius=\"{}\" length=\"{}\"/>",
                num(radius),
                num(2.0 * half_length)
            )
        }
        GeomShape::Cylinder {
            radius,
            half_length,
        } => {
            format!(
                "<cylinder radius=\"{}\" length=\"{}\"/>",
                num(radius),
                num(2.0 * half_length)
            )
        }
    }
}

fn write_geom(out: &mut String, g: &GeomModel, collision: bool) {
    let origin = format!(
        "<origin xyz=\"{}\" rpy=\"{}\"/>",
        vec3(&g.position),
        rpy(&g.rotation)
    );
    let geom = geometry(&g.shape);
    let _ = writeln!(
        out,
        "    <visual name=\"{}\">\n      {origin}\n      <geometry>{geom}</geometry>\n    </visual>",
        g.name
    );
    if collision {
        let _ = writeln!(
            out,
            "    <collision name=\"{}\">\n      {origin}\n      <geometry>{geom}</geometry>\n    </collision>",
            g.name
        );
    }
}

fn write_inertial(out: &mut String, mass: f64, com: &Vector3<f64>, inertia: &Matrix3<f64>) {
    let (moments, frame) = principal_frame(inertia);
    let _ = writeln!(
        out,
        "    <inertial>\n      <origin xyz=\"{}\" rpy=\"{}\"/>\n      <mass value=\"{}\"/>\n      <inertia ixx=\"{}\" ixy=\"0\" ixz=\"0\" iyy=\"{}\" iyz=\"0\" izz=\"{}\"/>\n    </inertial>",
        vec3(com),
        rpy(&frame),
        num(mass),
        num(moments.x),
        num(moments.y),
        num(moments.z)
    );
}

fn write_contact(out: &mut String, sliding: f64, torsional: f64, rolling: f64) {
    let _ = writeln!(
        out,
        "    <contact>\n      <lateral_friction value=\"{}\"/>\n      <spinning_friction value=\"{}\"/>\n      <rolling_friction value=\"{}\"/>\n    </contact>",
        num(sliding),
        num(torsional),
        num(rolling)
    );
}

/// Structural checks `robot_urdf` relies on (what [`RobotModel::compile`] guarantees).
fn check_tree(model: &RobotModel) -> Result<(), String> {
    if model.bodies.is_empty() || model.bodies[0].parent.is_some() {
        return Err("the first body must be the free trunk".into());
    }
    for (i, b) in model.bodies.iter().enumerate() {
        match (b.parent, b.joint, b.passive_joint) {
            (None, None, None) if i == 0 => {}
            (Some(p), Some(j), None) if p < i && j < model.joints.len() => {}
            (Some(p), None, Some(j)) if p < i && j < model.passive_joints.len() => {}
            _ => {
                return Err(format!(
                    "body {} ({i}) needs a parent listed before it and one valid servo or passive joint",
                    b.name
                ));
            }
        }
    }
    Ok(())
}

/// The URDF text of `model` (deterministic: the same model gives the same bytes).
///
/// # Errors
/// [`BackendError::Build`] when `model` is not a tree with the trunk first and every other body
/// after its parent, joined by one of its joints (models from [`RobotModel::compile`] always are).
pub fn robot_urdf(model: &RobotModel) -> Result<String, BackendError> {
    check_tree(model).map_err(|message| BackendError::Build {
        backend: crate::python::BACKEND.into(),
        message,
    })?;
    let mut out = String::new();
    let _ = writeln!(out, "<?xml version=\"1.0\"?>");
    if model.passive_joints.is_empty() {
        let _ = writeln!(
            out,
            "<!-- Generated by rat-pybullet from models/robot/rat.toml (rat_core::model::RobotModel); do not edit.\n     Regenerate: cargo run -p rat-pybullet --example write-urdf\n     Load with flags=URDF_USE_INERTIA_FROM_FILE. Servos, joint damping and the spec's pair friction rule are\n     applied by the backend (rat_pybullet), not by this file. Units: SI. Axes: REP 103. -->"
        );
    } else {
        let _ = writeln!(
            out,
            "<!-- Generated by rat-pybullet from the faithful twin (rat_core::model::RobotModel of models/robot/rat-faithful.toml); do not edit.\n     Load with flags=URDF_USE_INERTIA_FROM_FILE. Servos, the passive joints' springs, damping and armature, the tendons\n     and the spec's pair friction rule are applied by the backend (rat_pybullet::faithful), not by this file. Units: SI. -->"
        );
    }
    let _ = writeln!(out, "<robot name=\"{}\">", model.name);
    for body in &model.bodies {
        let _ = writeln!(out, "  <link name=\"{}\">", body.name);
        write_inertial(&mut out, body.mass_kg, &body.com, &body.inertia);
        let non_feet: Vec<&GeomModel> = body.geoms.iter().filter(|g| g.foot.is_none()).collect();
        for g in &non_feet {
            write_geom(&mut out, g, g.collide);
        }
        if let Some(g) = non_feet.iter().find(|g| g.collide) {
            write_contact(
                &mut out,
                g.friction.sliding,
                g.friction.torsional,
                g.friction.rolling,
            );
        }
        let _ = writeln!(out, "  </link>");
        if let (Some(parent), None, Some(p)) = (body.parent, body.joint, body.passive_joint) {
            let joint = &model.passive_joints[p];
            let _ = writeln!(
                out,
                "  <joint name=\"{}\" type=\"revolute\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n    <axis xyz=\"{}\"/>\n    <limit lower=\"{}\" upper=\"{}\" effort=\"0\" velocity=\"1000\"/>\n    <dynamics damping=\"0\" friction=\"0\"/>\n  </joint>",
                joint.name,
                model.bodies[parent].name,
                body.name,
                vec3(&body.position_in_parent),
                vec3(&joint.axis),
                num(joint.range_rad.0),
                num(joint.range_rad.1),
            );
        }
        if let (Some(parent), Some(j)) = (body.parent, body.joint) {
            let joint = &model.joints[j];
            let _ = writeln!(
                out,
                "  <joint name=\"{}\" type=\"revolute\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n    <axis xyz=\"{}\"/>\n    <limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"1000\"/>\n    <dynamics damping=\"0\" friction=\"0\"/>\n  </joint>",
                joint.name,
                model.bodies[parent].name,
                body.name,
                vec3(&body.position_in_parent),
                vec3(&joint.axis),
                num(joint.range_rad.0),
                num(joint.range_rad.1),
                num(joint.torque_limit)
            );
        }
        for g in body.geoms.iter().filter(|g| g.foot.is_some()) {
            let leg = g.foot.unwrap_or(Leg::LF);
            let name = foot_link_name(model, leg);
            let _ = writeln!(out, "  <link name=\"{name}\">");
            let _ = writeln!(
                out,
                "    <inertial>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"0\"/>\n      <inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/>\n    </inertial>"
            );
            write_geom(&mut out, g, g.collide);
            write_contact(
                &mut out,
                g.friction.sliding,
                g.friction.torsional,
                g.friction.rolling,
            );
            let _ = writeln!(out, "  </link>");
            let _ = writeln!(
                out,
                "  <joint name=\"{name}_fixed\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"{name}\"/>\n    <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n  </joint>",
                body.name
            );
        }
    }
    let _ = writeln!(out, "</robot>");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::spec::RobotSpec;

    #[test]
    fn principal_frame_reconstructs_the_tensor() {
        let model = RobotModel::compile(&RobotSpec::shipped()).unwrap();
        let mut coupled = Matrix3::new(3.0, 0.2, 0.1, 0.2, 2.0, 0.3, 0.1, 0.3, 1.0) * 1e-6;
        coupled[(1, 0)] = coupled[(0, 1)];
        let mut tensors: Vec<Matrix3<f64>> = model.bodies.iter().map(|b| b.inertia).collect();
        tensors.push(coupled);
        for i in tensors {
            let (d, q) = principal_frame(&i);
            let r = q.to_rotation_matrix();
            let back = r.matrix() * Matrix3::from_diagonal(&d) * r.matrix().transpose();
            assert!((back - i).norm() <= 1e-9 * i.norm(), "{i} vs {back}");
            assert!(d.iter().all(|v| *v > 0.0));
        }
    }

    #[test]
    fn principal_frames_are_small_rotations_about_y() {
        let model = RobotModel::compile(&RobotSpec::shipped()).unwrap();
        for b in &model.bodies {
            let (_, q) = principal_frame(&b.inertia);
            let (r, p, y) = q.euler_angles();
            assert!(
                r.abs() < 1e-12
                    && y.abs() < 1e-12
                    && p.abs() <= std::f64::consts::FRAC_PI_4 + 1e-12,
                "{}: {r} {p} {y}",
                b.name
            );
        }
    }

    #[test]
    fn numbers_are_rounded_to_twelve_digits() {
        assert_eq!(num(0.0365), "0.0365");
        assert_eq!(num(1.0 / 3.0), "0.333333333333");
        assert_eq!(num(-2.5e-7), "-0.00000025");
        assert_eq!(num(0.0), "0");
    }

    #[test]
    fn malformed_models_are_typed_errors() {
        let mut model = RobotModel::compile(&RobotSpec::shipped()).unwrap();
        model.bodies[2].parent = Some(7);
        assert!(matches!(
            robot_urdf(&model),
            Err(BackendError::Build { .. })
        ));
        model.bodies.clear();
        assert!(matches!(
            robot_urdf(&model),
            Err(BackendError::Build { .. })
        ));
    }

    #[test]
    fn urdf_has_every_link_and_joint_once() {
        let model = RobotModel::compile(&RobotSpec::shipped()).unwrap();
        let text = robot_urdf(&model).unwrap();
        assert_eq!(text.matches("<link ").count(), 13);
        assert_eq!(text.matches("type=\"revolute\"").count(), 8);
        assert_eq!(text.matches("type=\"fixed\"").count(), 4);
        assert_eq!(text.matches("<collision").count(), 5 + 4 * 3);
        for j in &model.joints {
            assert_eq!(
                text.matches(&format!("<joint name=\"{}\"", j.name)).count(),
                1
            );
        }
    }
}
