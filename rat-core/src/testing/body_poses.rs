//! The engine's own body poses ([`PhysicsBackend::body_poses`]) against what the kit already knows:
//! the trunk's frame carries the IMU where the sensors put it, every leg body sits where the joint
//! angles put it (the kinematic default), and the contact points lie on the ground while the robot
//! stands.

use super::{Outcome, backend_err, env_for, fail};
use crate::backend::{PhysicsBackend, kinematic_body_poses};
use crate::engine::Engine;
use nalgebra::Point3;

/// For engines that report their bodies and contact points: after the seed-0 reset the engine
/// reports at least 4 contacts, each within 3 mm of the flat ground; over 40 RL steps of the trot
/// the trunk frame puts the IMU within 1e-9 m (and 1e-9 rad) of the sensors, every other body is
/// within 1e-6 m / 1e-6 rad of the joint angles' forward kinematics, and the trunk walks more than
/// 0.05 m.
///
/// # Errors
/// [`ConformanceFailure`](super::ConformanceFailure) naming the step, the body and the deviation.
pub fn body_poses<E: Engine>(engine: &E) -> Outcome {
    const CHECK: &str = "body_poses";
    let err = backend_err(CHECK);
    let mut env = env_for(CHECK, "flat", engine)?;
    let model = env.model().clone();
    env.reset(0).map_err(|e| fail(CHECK, e.to_string()))?;
    let (mut poses, mut fk, mut contacts) = (vec![], vec![], vec![]);
    let b = env.backend_mut();
    if !b.contact_points(&mut contacts).map_err(&err)? {
        return Err(fail(CHECK, "the engine reports no contact points"));
    }
    if contacts.len() < 4 {
        return Err(fail(CHECK, format!("standing on four feet: {contacts:?}")));
    }
    if let Some(p) = contacts.iter().find(|p| p.z.abs() >= 0.003) {
        return Err(fail(
            CHECK,
            format!("a contact {:.2} mm off the ground", p.z * 1e3),
        ));
    }
    let mut start_x = None;
    for k in 0..40 {
        env.step(&[1.0; 4])
            .map_err(|e| fail(CHECK, e.to_string()))?;
        let b = env.backend_mut();
        let f = b.sensors().map_err(&err)?;
        b.body_poses(&model, &mut poses).map_err(&err)?;
        kinematic_body_poses(&model, &f, &mut fk);
        if poses.len() != model.bodies.len() {
            return Err(fail(
                CHECK,
                format!("{} poses for {} bodies", poses.len(), model.bodies.len()),
            ));
        }
        let imu = poses[0] * Point3::from(model.imu_position);
        let e = (imu.coords - f.imu_position_world).norm();
        let a = poses[0].rotation.angle_to(&f.orientation);
        if e >= 1e-9 || a >= 1e-9 {
            return Err(fail(
                CHECK,
                format!("step {k}: the trunk frame puts the IMU {e:e} m, {a:e} rad off"),
            ));
        }
        for i in 1..poses.len() {
            let d = (poses[i].translation.vector - fk[i].translation.vector).norm();
            let a = poses[i].rotation.angle_to(&fk[i].rotation);
            if d >= 1e-6 || a >= 1e-6 {
                return Err(fail(
                    CHECK,
                    format!(
                        "step {k}, {}: {d:e} m, {a:e} rad from the joint angles",
                        model.bodies[i].name
                    ),
                ));
            }
        }
        start_x.get_or_insert(poses[0].translation.x);
    }
    let walked = poses[0].translation.x - start_x.unwrap_or(0.0);
    if walked <= 0.05 {
        return Err(fail(
            CHECK,
            format!("the trunk walked {walked} m in 40 RL steps of the trot"),
        ));
    }
    Ok(())
}
