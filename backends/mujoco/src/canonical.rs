//! The canonical conformance scenes ([`rat_core::canonical`]) built natively in MuJoCo, with the
//! same solver options as the robot's model (implicitfast, elliptic cone, 5 no-slip iterations).

use crate::NAME;
use crate::backend::MujocoBackend;
use crate::guard::{self, ffi, guarded};
use mujoco_rs::prelude::*;
use rat_core::canonical::{
    BodySample, CanonicalBackend, CanonicalScene, ContactBody, ContactSceneSpec,
};
use rat_core::error::BackendError;
use rat_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::sync::Arc;

fn build_err(message: String) -> BackendError {
    BackendError::Build {
        backend: NAME.to_string(),
        message,
    }
}

fn quat(q: &UnitQuaternion<f64>) -> String {
    format!("{} {} {} {}", q.w, q.i, q.j, q.k)
}

/// The MJCF text of a canonical scene.
///
/// # Errors
/// [`BackendError::Build`] for a non-positive timestep or duration.
pub fn canonical_mjcf(
    scene: &CanonicalScene,
    gravity_mps2: f64,
    timestep_s: f64,
) -> Result<String, BackendError> {
    if !(timestep_s.is_finite() && timestep_s > 0.0) {
        return Err(build_err(format!(
            "timestep {timestep_s} s must be positive"
        )));
    }
    if let CanonicalScene::Contact(c) = scene {
        return Ok(contact_mjcf(
            c,
            gravity_mps2,
            timestep_s,
            crate::contact::IMPEDANCE,
        ));
    }
    let head = format!(
        "<mujoco model=\"canonical\">\n  <option timestep=\"{timestep_s}\" gravity=\"0 0 {}\" integrator=\"implicitfast\" cone=\"elliptic\" noslip_iterations=\"5\"/>\n  <worldbody>\n",
        -gravity_mps2
    );
    let body = match scene {
        CanonicalScene::FreeFall(s) => {
            let [x, y, z] = s.half_extents_m;
            format!(
                "    <body name=\"body\" pos=\"0 0 {}\">\n      <freejoint name=\"free\"/>\n      <geom type=\"box\" size=\"{x} {y} {z}\" mass=\"{}\" contype=\"0\" conaffinity=\"0\"/>\n    </body>\n",
                s.height_m, s.mass_kg
            )
        }
        CanonicalScene::Pendulum(p) => format!(
            "    <body name=\"body\" pos=\"0 0 {}\">\n      <joint name=\"hinge\" type=\"hinge\" axis=\"0 1 0\" damping=\"0\" armature=\"0\"/>\n      <geom type=\"sphere\" size=\"{}\" pos=\"0 0 {}\" mass=\"{}\" contype=\"0\" conaffinity=\"0\"/>\n    </body>\n",
            p.pivot_height_m, p.bob_radius_m, -p.length_m, p.mass_kg
        ),
        CanonicalScene::Contact(_) => String::new(),
        CanonicalScene::SlidingBox(b) => {
            let q = b.orientation();
            // The slope: a large slab whose top face passes through (0, 0, 1).
            let (half, thick) = (5.0, 0.05);
            let c = Vector3::new(0.0, 0.0, 1.0) - b.normal() * thick;
            let p = b.initial_position();
            let [x, y, z] = b.half_extents_m;
            format!(
                "    <geom name=\"slope\" type=\"box\" size=\"{half} {half} {thick}\" pos=\"{} {} {}\" quat=\"{}\" friction=\"{} 0 0\"/>\n    <body name=\"body\" pos=\"{} {} {}\" quat=\"{}\">\n      <freejoint name=\"free\"/>\n      <geom type=\"box\" size=\"{x} {y} {z}\" mass=\"{}\" friction=\"{} 0 0\"/>\n    </body>\n",
                c.x,
                c.y,
                c.z,
                quat(&q),
                b.friction,
                p.x,
                p.y,
                p.z,
                quat(&q),
                b.mass_kg,
                b.friction
            )
        }
    };
    Ok(format!("{head}{body}  </worldbody>\n</mujoco>\n"))
}

/// The MJCF text of a contact scene: the scene's normal contact as `solref`/`solimp` on every
/// geom ([`crate::contact::solref_solimp`]), the robot's solver options.
fn contact_mjcf(c: &ContactSceneSpec, gravity_mps2: f64, dt: f64, impedance: f64) -> String {
    let (sr, si) = crate::contact::solref_solimp_with(&c.normal, dt, impedance);
    let join = |v: &[f64]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    let q = quat(&c.orientation());
    let thick = 0.05;
    let g = c.normal() * -thick;
    let mu = c.friction;
    let mut out = format!(
        "<mujoco model=\"contact\">\n  <option timestep=\"{dt}\" gravity=\"0 0 {}\" integrator=\"implicitfast\" cone=\"elliptic\" noslip_iterations=\"5\"/>\n  <default><geom solref=\"{}\" solimp=\"{}\" friction=\"{mu} 0 0\"/></default>\n  <worldbody>\n    <geom name=\"ground\" type=\"box\" size=\"5 5 {thick}\" pos=\"{} {} {}\" quat=\"{q}\"/>\n",
        -gravity_mps2 * c.gravity_scale,
        join(&sr),
        join(&si),
        g.x,
        g.y,
        g.z
    );
    if c.step_height_m > 0.0 {
        let h = c.step_height_m / 2.0;
        out += &format!(
            "    <geom name=\"step\" type=\"box\" size=\"0.5 0.5 {h}\" pos=\"{} 0 {h}\"/>\n",
            c.step_x_m + 0.5
        );
    }
    let geom = match c.body {
        ContactBody::Sphere { radius_m } => format!("type=\"sphere\" size=\"{radius_m}\""),
        ContactBody::Box {
            half_extents_m: [x, y, z],
        } => {
            format!("type=\"box\" size=\"{x} {y} {z}\"")
        }
        ContactBody::CapsuleX {
            radius_m,
            half_length_m,
        } => format!(
            "type=\"capsule\" size=\"{radius_m} {half_length_m}\" quat=\"{}\"",
            quat(&UnitQuaternion::from_axis_angle(
                &Vector3::y_axis(),
                std::f64::consts::FRAC_PI_2
            ))
        ),
    };
    let [x, y, z] = c.position_m;
    out += &format!(
        "    <body name=\"body\" pos=\"{x} {y} {z}\" quat=\"{q}\">\n      <freejoint name=\"free\"/>\n      <geom {geom} mass=\"{}\"/>\n    </body>\n  </worldbody>\n</mujoco>\n",
        c.mass_kg
    );
    out
}

fn sample(scene: &CanonicalScene, d: &MjData<Arc<MjModel>>) -> BodySample {
    let (q, v) = (d.qpos(), d.qvel());
    match scene {
        CanonicalScene::Pendulum(p) => {
            let (th, om) = (q[0], v[0]);
            let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), th);
            BodySample {
                t: d.time(),
                position: Vector3::new(0.0, 0.0, p.pivot_height_m)
                    + rot * Vector3::new(0.0, 0.0, -p.length_m),
                velocity: rot * Vector3::new(-om * p.length_m, 0.0, 0.0),
                orientation: rot,
                angular_velocity: Vector3::new(0.0, om, 0.0),
            }
        }
        _ => {
            // Free joint: world position, orientation (w, x, y, z), world linear velocity,
            // angular velocity in the body frame.
            let rot = UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[4], q[5], q[6]));
            BodySample {
                t: d.time(),
                position: Vector3::new(q[0], q[1], q[2]),
                velocity: Vector3::new(v[0], v[1], v[2]),
                orientation: rot,
                angular_velocity: rot * Vector3::new(v[3], v[4], v[5]),
            }
        }
    }
}

impl CanonicalBackend for MujocoBackend {
    fn engine_name() -> &'static str {
        NAME
    }

    fn simulate(
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Result<Vec<BodySample>, BackendError> {
        rat_core::canonical::check_simulate_arguments(NAME, gravity_mps2, timestep_s, duration_s)?;
        let xml = canonical_mjcf(scene, gravity_mps2, timestep_s)?;
        run(scene, &xml, timestep_s, duration_s)
    }
}

/// A contact scene with the compliant contact's impedance `impedance` (the calibration's knob,
/// [`crate::contact::IMPEDANCE`]), as [`CanonicalBackend::simulate`] runs it.
///
/// # Errors
/// As [`CanonicalBackend::simulate`].
pub fn simulate_contact_with(
    c: &ContactSceneSpec,
    gravity_mps2: f64,
    timestep_s: f64,
    impedance: f64,
) -> Result<Vec<BodySample>, BackendError> {
    rat_core::canonical::check_simulate_arguments(NAME, gravity_mps2, timestep_s, c.duration_s)?;
    let xml = contact_mjcf(c, gravity_mps2, timestep_s, impedance);
    run(&CanonicalScene::Contact(*c), &xml, timestep_s, c.duration_s)
}

fn run(
    scene: &CanonicalScene,
    xml: &str,
    timestep_s: f64,
    duration_s: f64,
) -> Result<Vec<BodySample>, BackendError> {
    {
        crate::check_runtime()?;
        guard::install();
        let model = Arc::new(
            MjModel::from_xml_string(xml)
                .map_err(|e| build_err(format!("MuJoCo rejected the scene: {e}")))?,
        );
        let mut data = MjData::try_new(model.clone())
            .map_err(|e| build_err(format!("cannot allocate mjData: {e}")))?;
        match scene {
            CanonicalScene::Pendulum(p) => data.qpos_mut()[0] = p.initial_angle_rad,
            CanonicalScene::SlidingBox(b) => {
                let v = b.downhill() * b.initial_speed_mps;
                data.qvel_mut()[..3].copy_from_slice(&[v.x, v.y, v.z]);
            }
            CanonicalScene::Contact(c) => data.qvel_mut()[..3].copy_from_slice(&c.velocity_mps),
            CanonicalScene::FreeFall(_) => {}
        }
        let m: *const mujoco_rs::mujoco_c::mjModel = model.ffi();
        let n = (duration_s / timestep_s).round() as usize;
        let mut out = Vec::with_capacity(n + 1);
        // SAFETY: valid model and data pointers; MuJoCo errors unwind into the guard.
        let d = unsafe { data.ffi_mut() } as *mut mujoco_rs::mujoco_c::mjData;
        guarded(|| unsafe { ffi::mj_forward(m, d) }).map_err(|e| BackendError::Engine {
            backend: NAME.into(),
            message: e.0,
        })?;
        out.push(sample(scene, &data));
        for _ in 0..n {
            guarded(|| unsafe { ffi::mj_step(m, d) }).map_err(|e| BackendError::Engine {
                backend: NAME.into(),
                message: e.0,
            })?;
            let s = sample(scene, &data);
            if !(s
                .position
                .iter()
                .chain(s.velocity.iter())
                .all(|v| v.is_finite()))
            {
                return Err(BackendError::Diverged {
                    backend: NAME.into(),
                    sim_time_s: s.t,
                    reason: rat_core::error::DivergenceReason::NonFinite {
                        quantity: "canonical body state".into(),
                    },
                });
            }
            out.push(s);
        }
        guard::clear_warnings();
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::testing::CanonicalTolerances;

    rat_core::canonical_tests!(MujocoBackend, CanonicalTolerances::default());
}
