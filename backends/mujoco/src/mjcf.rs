//! The spec-to-MJCF compiler: [`RobotModel`] + [`TerrainSpec`] to MuJoCo XML text.
//!
//! The robot is compiled by rat-core first ([`RobotModel::compile`]), so MuJoCo gets exactly the
//! bodies, masses, inertias, geoms and joints every other backend gets; this module only writes
//! them down. Nothing here reads an engine file.
//!
//! # What the text contains
//! - `<compiler angle="radian" eulerseq="XYZ" inertiafromgeom="false">`: angles in radians,
//!   Euler angles *extrinsic* X, Y, Z (`R = Rz(yaw) Ry(pitch) Rx(roll)`, the spec's convention;
//!   MuJoCo's default `xyz` is intrinsic, `R = Rx Ry Rz`), and masses only from the explicit
//!   `<inertial>` of every body.
//! - `<option>`: the spec's timestep and gravity, `implicitfast`, `cone="elliptic"`,
//!   `noslip_iterations="5"`, as in the authors' model.
//! - The trunk as a free body (`<freejoint name="root">`) whose frame is the spec's trunk frame
//!   (origin at the IMU), with `fullinertia` about the composite centre of mass. Each leg is a
//!   thigh and a shank body with `limited` hinge joints about `+y` (range from
//!   [`JointModel::range_rad`](rat_core::model::JointModel::range_rad)), the spec's damping and
//!   armature.
//! - One `position` actuator per joint: `kp`, `kv = kd`, `forcerange = +-torque_limit`,
//!   `ctrlrange` = the joint range (the env sends joint-angle targets in rad).
//! - Sensors: at the IMU site `framepos`, `framequat`, `velocimeter`, `gyro`, `framelinvel` and
//!   `accelerometer`; a `touch` sensor per foot (its site is a capsule around the foot geom,
//!   [`TOUCH_SITE_SCALE`] times its radius).
//! - Contacts only between robot and terrain: robot geoms have `contype=1 conaffinity=2`, terrain
//!   geoms `contype=2 conaffinity=1`, robot parts that do not collide `0 0`. Friction per geom from
//!   the spec; MuJoCo combines a pair with the element-wise maximum, the spec's
//!   [`Friction::combine`](rat_core::spec::Friction::combine) rule (another rule of the spec's
//!   contact model is planned, [`contact`]). `condim="3"` as in the
//!   authors' model: sliding friction only, so the spec's torsional and rolling coefficients are
//!   written but inactive.
//! - The terrain: an infinite ground plane at `z = 0` plus boxes and cylinders (axis along local
//!   `z` in both MuJoCo and the spec) with `euler` from the spec's `rpy_deg`.
//!
//! Numbers are written with Rust's shortest round-trip formatting, so MuJoCo parses exactly the
//! `f64` values of the model.

use crate::names;
use rat_core::error::BackendError;
use rat_core::model::{BodyModel, GeomModel, GeomShape, RobotModel};
use rat_core::nalgebra::{UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use rat_core::spec::{Friction, Integrator, TerrainShape, TerrainSpec};
use std::fmt::Write;

pub mod contact;
mod tendon;
use tendon::{solimp, solref, write_tendons};

/// Radius of a foot's touch-sensor site relative to the foot capsule's radius.
pub const TOUCH_SITE_SCALE: f64 = 2.0;

/// `contype` of colliding robot geoms.
const ROBOT_CONTYPE: u32 = 1;
/// `conaffinity` of colliding robot geoms.
const ROBOT_CONAFFINITY: u32 = 2;
/// `contype` of terrain geoms.
const TERRAIN_CONTYPE: u32 = 2;
/// `conaffinity` of terrain geoms.
const TERRAIN_CONAFFINITY: u32 = 1;

fn build_err(message: impl Into<String>) -> BackendError {
    BackendError::Build {
        backend: crate::NAME.to_string(),
        message: message.into(),
    }
}

/// A number as MJCF text: the shortest decimal that parses back to the same `f64`, in scientific
/// notation below 1e-4 (inertias, rounding noise).
fn num(x: f64) -> String {
    if x == 0.0 {
        // Also turns -0 into 0.
        "0".to_string()
    } else if x.abs() < 1e-4 {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn vec3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", num(v.x), num(v.y), num(v.z))
}

/// MuJoCo's quaternion order: `w x y z`.
fn quat(q: &UnitQuaternion<f64>) -> String {
    format!("{} {} {} {}", num(q.w), num(q.i), num(q.j), num(q.k))
}

fn friction(f: &Friction) -> String {
    format!("{} {} {}", num(f.sliding), num(f.torsional), num(f.rolling))
}

/// Escapes a name for an XML attribute value.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

fn check_finite(what: &str, values: &[f64]) -> Result<(), BackendError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(build_err(format!("{what} is not finite: {values:?}")))
    }
}

fn shape_attrs(shape: &GeomShape) -> String {
    match *shape {
        GeomShape::Box { half_extents } => format!(r#"type="box" size="{}""#, vec3(&half_extents)),
        GeomShape::Sphere { radius } => format!(r#"type="sphere" size="{}""#, num(radius)),
        GeomShape::Capsule {
            radius,
            half_length,
        } => {
            format!(
                r#"type="capsule" size="{} {}""#,
                num(radius),
                num(half_length)
            )
        }
        GeomShape::Cylinder {
            radius,
            half_length,
        } => {
            format!(
                r#"type="cylinder" size="{} {}""#,
                num(radius),
                num(half_length)
            )
        }
    }
}

fn write_geom(out: &mut String, indent: &str, g: &GeomModel) {
    let (contype, conaffinity) = if g.collide {
        (ROBOT_CONTYPE, ROBOT_CONAFFINITY)
    } else {
        (0, 0)
    };
    let rgba = if g.foot.is_some() {
        "0.15 0.15 0.15 1"
    } else if g.collide {
        "0.75 0.6 0.45 1"
    } else {
        "0.3 0.3 0.8 0.6"
    };
    let _ = writeln!(
        out,
        r#"{indent}<geom name="{}" {} pos="{}" quat="{}" friction="{}" condim="3" contype="{contype}" conaffinity="{conaffinity}" rgba="{rgba}"/>"#,
        esc(&g.name),
        shape_attrs(&g.shape),
        vec3(&g.position),
        quat(&g.rotation),
        friction(&g.friction),
    );
}

fn write_inertial(out: &mut String, indent: &str, b: &BodyModel) {
    let i = &b.inertia;
    let _ = writeln!(
        out,
        r#"{indent}<inertial pos="{}" mass="{}" fullinertia="{} {} {} {} {} {}"/>"#,
        vec3(&b.com),
        num(b.mass_kg),
        num(i[(0, 0)]),
        num(i[(1, 1)]),
        num(i[(2, 2)]),
        num(i[(0, 1)]),
        num(i[(0, 2)]),
        num(i[(1, 2)]),
    );
}

fn check_body(b: &BodyModel) -> Result<(), BackendError> {
    check_finite(
        &format!("body {} position", b.name),
        b.position_in_parent.as_slice(),
    )?;
    check_finite(&format!("body {} centre of mass", b.name), b.com.as_slice())?;
    check_finite(&format!("body {} inertia", b.name), b.inertia.as_slice())?;
    if !(b.mass_kg.is_finite() && b.mass_kg > 0.0) {
        return Err(build_err(format!(
            "body {} has mass {} kg; MuJoCo needs a positive mass",
            b.name, b.mass_kg
        )));
    }
    for g in &b.geoms {
        check_finite(&format!("geom {} position", g.name), g.position.as_slice())?;
        check_finite(
            &format!("geom {} orientation", g.name),
            g.rotation.coords.as_slice(),
        )?;
    }
    Ok(())
}

fn write_body(
    out: &mut String,
    model: &RobotModel,
    index: usize,
    depth: usize,
) -> Result<(), BackendError> {
    let b = &model.bodies[index];
    check_body(b)?;
    let indent = "  ".repeat(depth);
    let inner = "  ".repeat(depth + 1);
    match b.joint {
        None if b.passive_joint.is_none() => {
            // The free trunk, placed so that the straight legs (all joints at zero) stand 1 mm above
            // the ground: what MuJoCo's viewer shows. Backends set the state on reset.
            let feet = model.feet_in_trunk(&[0.0; rat_core::leg::NUM_JOINTS]);
            let lowest = feet.iter().map(|f| f.z).fold(f64::INFINITY, f64::min);
            let radius = foot_radius(model);
            let z = -lowest + radius + 0.001;
            let _ = writeln!(
                out,
                r#"{indent}<body name="{}" pos="0 0 {}">"#,
                names::TRUNK,
                num(z)
            );
            let _ = writeln!(out, r#"{inner}<freejoint name="{}"/>"#, names::ROOT);
            write_inertial(out, &inner, b);
            let _ = writeln!(
                out,
                r#"{inner}<site name="{}" pos="{}" size="0.003" rgba="1 0.2 0.2 1"/>"#,
                names::IMU,
                vec3(&model.imu_position)
            );
        }
        None => {
            let pj = &model.passive_joints[b.passive_joint.unwrap_or_default()];
            let (lo, hi) = pj.range_rad;
            check_finite(
                &format!("joint {} parameters", pj.name),
                &[lo, hi, pj.stiffness, pj.rest_rad, pj.damping, pj.armature],
            )?;
            let _ = writeln!(
                out,
                r#"{indent}<body name="{}" pos="{}">"#,
                esc(&b.name),
                vec3(&b.position_in_parent)
            );
            write_inertial(out, &inner, b);
            let _ = writeln!(
                out,
                r#"{inner}<joint name="{}" type="hinge" pos="0 0 0" axis="{}" limited="true" range="{} {}" stiffness="{}" springref="{}" damping="{}" armature="{}"/>"#,
                esc(&pj.name),
                vec3(&pj.axis),
                num(lo),
                num(hi),
                num(pj.stiffness),
                num(pj.rest_rad),
                num(pj.damping),
                num(pj.armature),
            );
        }
        Some(j) => {
            let jm = &model.joints[j];
            let (lo, hi) = jm.range_rad;
            check_finite(
                &format!("joint {} parameters", jm.name),
                &[
                    lo,
                    hi,
                    jm.kp,
                    jm.kd,
                    jm.torque_limit,
                    jm.damping,
                    jm.armature,
                ],
            )?;
            check_finite(&format!("joint {} axis", jm.name), jm.axis.as_slice())?;
            let _ = writeln!(
                out,
                r#"{indent}<body name="{}" pos="{}">"#,
                esc(&b.name),
                vec3(&b.position_in_parent)
            );
            write_inertial(out, &inner, b);
            let _ = writeln!(
                out,
                r#"{inner}<joint name="{}" type="hinge" pos="0 0 0" axis="{}" limited="true" range="{} {}" damping="{}" armature="{}"/>"#,
                esc(&jm.name),
                vec3(&jm.axis),
                num(lo),
                num(hi),
                num(jm.damping),
                num(jm.armature),
            );
        }
    }
    for g in &b.geoms {
        write_geom(out, &inner, g);
        if let Some(leg) = g.foot {
            // The touch sensor's volume: the foot's shape, TOUCH_SITE_SCALE times as thick.
            let shape = match g.shape {
                GeomShape::Capsule {
                    radius,
                    half_length,
                } => {
                    format!(
                        r#"type="capsule" size="{} {}""#,
                        num(TOUCH_SITE_SCALE * radius),
                        num(half_length)
                    )
                }
                GeomShape::Sphere { radius } => {
                    format!(r#"type="sphere" size="{}""#, num(TOUCH_SITE_SCALE * radius))
                }
                GeomShape::Cylinder {
                    radius,
                    half_length,
                } => format!(
                    r#"type="cylinder" size="{} {}""#,
                    num(TOUCH_SITE_SCALE * radius),
                    num(half_length)
                ),
                GeomShape::Box { half_extents } => format!(
                    r#"type="box" size="{}""#,
                    vec3(&(half_extents * TOUCH_SITE_SCALE))
                ),
            };
            let _ = writeln!(
                out,
                r#"{inner}<site name="{}" {shape} pos="{}" quat="{}" rgba="0.2 0.9 0.2 0.3"/>"#,
                names::foot_site(leg),
                vec3(&g.position),
                quat(&g.rotation),
            );
        }
    }
    for site in model.sites.iter().filter(|s| s.body == index) {
        check_finite(&format!("site {}", site.name), site.position.as_slice())?;
        let _ = writeln!(
            out,
            r#"{inner}<site name="{}" pos="{}" size="0.001" rgba="0.9 0.9 0.2 1"/>"#,
            esc(&site.name),
            vec3(&site.position)
        );
    }
    for (child, c) in model.bodies.iter().enumerate() {
        if c.parent == Some(index) {
            write_body(out, model, child, depth + 1)?;
        }
    }
    let _ = writeln!(out, "{indent}</body>");
    Ok(())
}

fn foot_radius(model: &RobotModel) -> f64 {
    let f = model.feet[0];
    match model.bodies[f.body].geoms[f.geom].shape {
        GeomShape::Capsule { radius, .. }
        | GeomShape::Sphere { radius }
        | GeomShape::Cylinder { radius, .. } => radius,
        GeomShape::Box { half_extents } => half_extents.min(),
    }
}

fn write_terrain(out: &mut String, terrain: &TerrainSpec) -> Result<(), BackendError> {
    let style =
        format!(r#"condim="3" contype="{TERRAIN_CONTYPE}" conaffinity="{TERRAIN_CONAFFINITY}""#);
    let _ = writeln!(
        out,
        r#"    <geom name="{}" type="plane" size="0 0 0.05" friction="{}" {style} rgba="0.55 0.6 0.55 1"/>"#,
        names::GROUND,
        friction(&terrain.friction)
    );
    for o in &terrain.obstacles {
        check_finite(
            &format!("obstacle {} pose", o.name),
            &[o.position_m.as_slice(), o.rpy_deg.as_slice()].concat(),
        )?;
        let shape = match o.shape {
            TerrainShape::Box { half_extents_m } => {
                check_finite(&format!("obstacle {} size", o.name), &half_extents_m)?;
                format!(
                    r#"type="box" size="{}""#,
                    vec3(&Vector3::from(half_extents_m))
                )
            }
            TerrainShape::Cylinder {
                radius_m,
                half_length_m,
            } => {
                check_finite(
                    &format!("obstacle {} size", o.name),
                    &[radius_m, half_length_m],
                )?;
                format!(
                    r#"type="cylinder" size="{} {}""#,
                    num(radius_m),
                    num(half_length_m)
                )
            }
        };
        let rpy = Vector3::from(o.rpy_deg.map(f64::to_radians));
        let _ = writeln!(
            out,
            r#"    <geom name="{}" {shape} pos="{}" euler="{}" friction="{}" {style} rgba="0.6 0.45 0.3 1"/>"#,
            esc(&names::obstacle(&o.name)),
            vec3(&Vector3::from(o.position_m)),
            vec3(&rpy),
            friction(&o.friction_or(terrain.friction)),
        );
    }
    Ok(())
}

/// Compiles a scene into MJCF text that MuJoCo 3.17 loads (from memory, or from a file with
/// MuJoCo's own tools).
///
/// ```
/// let scene = rat_core::scene::CompiledScene::shipped("planks").unwrap();
/// let xml = rat_mujoco::mjcf(&scene).unwrap();
/// assert!(xml.contains(r#"integrator="implicitfast""#));
/// assert!(xml.contains(r#"<geom name="terrain/plank_2" type="box""#));
/// ```
///
/// # Errors
/// [`BackendError::Build`] when a value is not finite.
pub fn mjcf(scene: &CompiledScene) -> Result<String, BackendError> {
    let model = scene.model();
    check_finite(
        "timestep and gravity",
        &[model.timestep_s, model.gravity_mps2],
    )?;
    let mut out = String::with_capacity(16 * 1024);
    let _ = writeln!(
        out,
        "<!-- Generated by rat-mujoco from the robot spec `{}` and the terrain spec `{}`; do not edit. -->",
        model.name.replace("--", "- -"),
        scene.terrain().name.replace("--", "- -")
    );
    let _ = writeln!(
        out,
        r#"<mujoco model="{} on {}">"#,
        esc(&model.name),
        esc(&scene.terrain().name)
    );
    let _ = writeln!(
        out,
        r#"  <compiler angle="radian" eulerseq="XYZ" inertiafromgeom="false" autolimits="false"/>"#
    );
    let c = contact::compile(scene.robot().contact.model, model.timestep_s);
    let (cone, noslip) = (c.cone, c.noslip_iterations);
    match &model.dynamics {
        None => {
            let _ = writeln!(
                out,
                r#"  <option timestep="{}" gravity="0 0 {}" integrator="implicitfast" cone="{cone}" noslip_iterations="{noslip}"/>"#,
                num(model.timestep_s),
                num(-model.gravity_mps2)
            );
        }
        Some(d) => {
            let integrator = match d.integrator {
                Integrator::Euler => "Euler",
                Integrator::ImplicitFast => "implicitfast",
            };
            check_finite("impratio", &[d.impratio])?;
            let _ = writeln!(
                out,
                r#"  <option timestep="{}" gravity="0 0 {}" integrator="{integrator}" cone="{cone}" impratio="{}" noslip_iterations="{noslip}"/>"#,
                num(model.timestep_s),
                num(-model.gravity_mps2),
                num(d.impratio),
            );
            if !c.replaces_faithful {
                // Every contact of the scene gets the robot's softness (the authors' override).
                let _ = writeln!(
                    out,
                    r#"  <default><geom solref="{}" solimp="{}"/></default>"#,
                    solref(&d.contact_softness),
                    solimp(&d.contact_softness)
                );
            }
        }
    }
    if let Some((sr, si)) = &c.softness {
        // The spec's contact model, on every contact of the scene.
        let _ = writeln!(
            out,
            r#"  <default><geom solref="{sr}" solimp="{si}"/></default>"#
        );
    }
    let _ = writeln!(
        out,
        r#"  <visual><global offwidth="1280" offheight="720"/></visual>"#
    );
    let _ = writeln!(out, "  <worldbody>");
    let _ = writeln!(
        out,
        r#"    <light name="sun" pos="0 0 2" dir="0 0 -1" directional="true"/>"#
    );
    let planned = contact::plan_friction(model, scene.terrain(), scene.robot().friction_combine())?;
    let (model, terrain) = match &planned {
        Some((r, t)) => (r, t),
        None => (model, scene.terrain()),
    };
    write_terrain(&mut out, terrain)?;
    write_body(&mut out, model, 0, 2)?;
    let _ = writeln!(out, "  </worldbody>");
    write_tendons(&mut out, model)?;
    let _ = writeln!(out, "  <actuator>");
    for j in &model.joints {
        let (lo, hi) = j.command_range_rad;
        let _ = writeln!(
            out,
            r#"    <position name="{}" joint="{}" kp="{}" kv="{}" forcelimited="true" forcerange="{} {}" ctrllimited="true" ctrlrange="{} {}"/>"#,
            esc(&j.name),
            esc(&j.name),
            num(j.kp),
            num(j.kd),
            num(-j.torque_limit),
            num(j.torque_limit),
            num(lo),
            num(hi),
        );
    }
    let _ = writeln!(out, "  </actuator>");
    let _ = writeln!(out, "  <sensor>");
    let imu = names::IMU;
    let _ = writeln!(
        out,
        r#"    <framepos name="{}" objtype="site" objname="{imu}"/>"#,
        names::SENSOR_POS
    );
    let _ = writeln!(
        out,
        r#"    <framequat name="{}" objtype="site" objname="{imu}"/>"#,
        names::SENSOR_QUAT
    );
    let _ = writeln!(
        out,
        r#"    <velocimeter name="{}" site="{imu}"/>"#,
        names::SENSOR_VEL
    );
    let _ = writeln!(
        out,
        r#"    <gyro name="{}" site="{imu}"/>"#,
        names::SENSOR_GYRO
    );
    let _ = writeln!(
        out,
        r#"    <framelinvel name="{}" objtype="site" objname="{imu}"/>"#,
        names::SENSOR_LINVEL
    );
    let _ = writeln!(
        out,
        r#"    <accelerometer name="{}" site="{imu}"/>"#,
        names::SENSOR_ACC
    );
    for f in &model.feet {
        let _ = writeln!(
            out,
            r#"    <touch name="{}" site="{}"/>"#,
            names::touch(f.leg),
            names::foot_site(f.leg)
        );
    }
    let _ = writeln!(out, "  </sensor>");
    let _ = writeln!(out, "</mujoco>");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::error::SpecError;
    use rat_core::spec::{EnvSpec, Scene};

    #[test]
    fn numbers_round_trip_exactly() {
        for x in [
            0.002,
            1.0 / 3.0,
            -1e-9,
            2.5e-8,
            9.81,
            0.0365,
            -0.0,
            8.742895077720208e-8,
            -4.1880491829631663e-20,
        ] {
            let s = num(x);
            assert_eq!(
                s.parse::<f64>().unwrap(),
                if x == 0.0 { 0.0 } else { x },
                "{s}"
            );
        }
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(2.5e-8), "2.5e-8");
        assert_eq!(num(0.0365), "0.0365");
    }

    #[test]
    fn names_are_escaped() {
        assert_eq!(esc(r#"a<b>&"c'"#), "a&lt;b&gt;&amp;&quot;c&apos;");
    }

    #[test]
    fn non_finite_values_are_build_errors() {
        // The specs are validated once, when the scene is compiled: a bad value never reaches
        // `mjcf`.
        let mut scene = Scene::shipped("planks").unwrap();
        scene.terrain.obstacles[0].position_m[0] = f64::NAN;
        let e = CompiledScene::new(scene, EnvSpec::shipped()).unwrap_err();
        assert!(matches!(e, SpecError::Invalid { .. }), "{e}");
        let mut scene = Scene::shipped("flat").unwrap();
        scene.robot.servo.torque_limit_nm = -1.0;
        match CompiledScene::new(scene, EnvSpec::shipped()).unwrap_err() {
            e @ SpecError::Invalid { .. } => {
                let message = e.to_string();
                assert!(message.contains("torque_limit"), "{message}")
            }
            e => panic!("{e}"),
        }
    }

    #[test]
    fn every_shipped_scene_compiles_to_text_with_all_parts() {
        for t in rat_core::spec::TerrainSpec::NAMES {
            let scene = CompiledScene::shipped(t).unwrap();
            let xml = mjcf(&scene).unwrap();
            assert_eq!(xml.matches("<position ").count(), 8);
            assert_eq!(xml.matches("<touch ").count(), 4);
            assert_eq!(xml.matches("<body ").count(), 9);
            assert_eq!(xml.matches(r#"type="hinge""#).count(), 8);
            assert_eq!(
                xml.matches(r#"<geom name="terrain/"#).count(),
                scene.terrain().obstacles.len()
            );
            assert_eq!(xml.matches(r#"type="plane""#).count(), 1);
        }
    }
}
