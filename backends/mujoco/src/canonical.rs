//! The canonical conformance scenes ([`rat_core::canonical`]) built natively in MuJoCo, with the
//! same solver options as the robot's model (implicitfast, elliptic cone, 5 no-slip iterations).

use crate::NAME;
use crate::backend::MujocoBackend;
use crate::guard::{self, ffi, guarded};
use mujoco_rs::prelude::*;
use rat_core::canonical::{BodySample, CanonicalBackend, CanonicalScene};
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
        crate::check_runtime()?;
        guard::install();
        let xml = canonical_mjcf(scene, gravity_mps2, timestep_s)?;
        let model = Arc::new(
            MjModel::from_xml_string(&xml)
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
