//! The IMU is the trunk frame's origin, not pybullet's base (inertial) frame: its reported velocity
//! and gyro match the finite differences of its reported pose while the robot trots and tumbles.
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::nalgebra::Vector3;
use rat_core::scene::CompiledScene;
use rat_pybullet::PyBulletBackend;

#[test]
fn imu_velocity_and_gyro_match_the_pose_derivatives() {
    let scene = CompiledScene::shipped("logs").unwrap();
    let mut env = Env::new(PyBulletBackend::new(&scene).unwrap(), &scene);
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let dt = env.scene().timestep_s();
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    let mut prev = b.sensors().unwrap();
    let (mut worst_v, mut worst_w, mut peak_w) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..1500u64 {
        b.set_joint_targets(&mapper.map(k, [1.0; 4]).unwrap().targets);
        b.step().unwrap();
        let f = b.sensors().unwrap();
        // Bullet integrates positions with the new velocities (semi-implicit Euler).
        let dp = (f.imu_position_world - prev.imu_position_world) / dt;
        worst_v = worst_v.max((dp - f.imu_velocity_world()).norm());
        let dq = prev.orientation.inverse() * f.orientation;
        let w_fd: Vector3<f64> = dq.scaled_axis() / dt;
        worst_w = worst_w.max((w_fd - f.imu_gyro_body).norm());
        peak_w = peak_w.max(f.imu_gyro_body.norm());
        prev = f;
    }
    let lever = env.backend().base_inertial_frame().0.norm();
    eprintln!(
        "peak gyro {peak_w:.3} rad/s, worst velocity mismatch {worst_v:.2e} m/s, worst gyro mismatch {worst_w:.2e} rad/s, lever {lever:.4} m"
    );
    assert!(peak_w > 0.5, "the trunk rotated: peak gyro {peak_w} rad/s");
    // Without the lever arm from the centre of mass the velocity would be off by up to
    // |w| |lever| (~0.1 m/s at the peak); what remains is the O(|w|^2 |lever| dt) of the step.
    assert!(
        worst_v < 0.05 * peak_w * lever,
        "IMU velocity vs d(position)/dt: {worst_v} m/s"
    );
    // Bullet integrates the orientation with the new angular velocity: the gyro is exact.
    assert!(worst_w < 1e-6, "gyro vs d(orientation)/dt: {worst_w} rad/s");
}

#[test]
fn feet_report_contact_standing_and_none_in_the_air() {
    let scene = CompiledScene::shipped("flat").unwrap();
    let mut env = Env::new(PyBulletBackend::new(&scene).unwrap(), &scene);
    let mut init = env.initial_state(0);
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    for _ in 0..200 {
        b.step().unwrap();
    }
    assert_eq!(b.sensors().unwrap().foot_contacts, Some([true; 4]));
    init.body_position_m.z = 0.5;
    b.reset(&init).unwrap();
    b.step().unwrap();
    assert_eq!(b.sensors().unwrap().foot_contacts, Some([false; 4]));
}
