//! The engine's own body poses and contact points, checked by the kit's
//! [`rat_core::testing::body_poses`]: the trunk's frame carries the IMU where the sensors put it,
//! every leg body sits where the joint angles put it, and the contacts lie on the ground.

#[test]
fn body_poses_agree_with_the_imu_pose_and_the_joint_angles() {
    rat_core::testing::body_poses(&rat_pybullet::PyBulletEngine::default()).unwrap();
}
