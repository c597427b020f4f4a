//! The engine's own body poses ([`PhysicsBackend::body_poses`]): the trunk's frame carries the
//! IMU where the sensors put it, every leg body sits where the joint angles put it (the kinematic
//! default), and the contact points lie on the ground while the robot stands.

use rat_core::backend::{PhysicsBackend, kinematic_body_poses};
use rat_core::env::Env;
use rat_core::nalgebra::Point3;
use rat_core::scene::CompiledScene;

#[test]
fn body_poses_agree_with_the_imu_pose_and_the_joint_angles() {
    let scene = CompiledScene::shipped("flat").unwrap();
    let model = scene.model().clone();
    let mut env = Env::new(rat_rapier::RapierBackend::new(&scene).unwrap(), &scene);
    env.reset(0).unwrap();
    let (mut poses, mut fk, mut contacts) = (vec![], vec![], vec![]);
    let b = env.backend_mut();
    assert!(
        b.contact_points(&mut contacts).unwrap(),
        "the engine reports contact points"
    );
    assert!(contacts.len() >= 4, "standing on four feet: {contacts:?}");
    for p in &contacts {
        assert!(
            p.z.abs() < 0.003,
            "a contact {:.2} mm off the ground",
            p.z * 1e3
        );
    }
    let mut start_x = None;
    for k in 0..40 {
        env.step(&[1.0; 4]).unwrap();
        let b = env.backend_mut();
        let f = b.sensors().unwrap();
        b.body_poses(&model, &mut poses).unwrap();
        kinematic_body_poses(&model, &f, &mut fk);
        assert_eq!(poses.len(), model.bodies.len());
        let imu = poses[0] * Point3::from(model.imu_position);
        let e = (imu.coords - f.imu_position_world).norm();
        assert!(
            e < 1e-9,
            "step {k}: the trunk frame puts the IMU {e:e} m off"
        );
        assert!(poses[0].rotation.angle_to(&f.orientation) < 1e-9);
        for i in 1..poses.len() {
            let d = (poses[i].translation.vector - fk[i].translation.vector).norm();
            let a = poses[i].rotation.angle_to(&fk[i].rotation);
            assert!(
                d < 1e-6 && a < 1e-6,
                "step {k}, {}: {d:e} m, {a:e} rad from the joint angles",
                model.bodies[i].name
            );
        }
        start_x.get_or_insert(poses[0].translation.x);
    }
    let walked = poses[0].translation.x - start_x.unwrap();
    assert!(
        walked > 0.05,
        "the trunk walked {walked} m in 40 RL steps of the trot"
    );
}
