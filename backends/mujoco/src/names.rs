//! Names of the MJCF elements the backend looks up once when a model is built.

use rat_core::leg::Leg;

/// The trunk body.
pub const TRUNK: &str = "trunk";
/// The trunk's free joint.
pub const ROOT: &str = "root";
/// The IMU site on the trunk.
pub const IMU: &str = "imu";
/// The ground plane geom.
pub const GROUND: &str = "ground";
/// `framepos` of the IMU site (world, m).
pub const SENSOR_POS: &str = "imu_pos";
/// `framequat` of the IMU site (body to world).
pub const SENSOR_QUAT: &str = "imu_quat";
/// `velocimeter` of the IMU site (site frame, m/s).
pub const SENSOR_VEL: &str = "imu_vel";
/// `gyro` of the IMU site (site frame, rad/s).
pub const SENSOR_GYRO: &str = "imu_gyro";
/// `framelinvel` of the IMU site (world frame, m/s), as the authors' model has.
pub const SENSOR_LINVEL: &str = "imu_linvel";
/// `accelerometer` of the IMU site (site frame, m/s^2).
pub const SENSOR_ACC: &str = "imu_acc";

/// Geom name of a terrain obstacle.
pub fn obstacle(name: &str) -> String {
    format!("terrain/{name}")
}

/// The touch-sensor site around a foot.
pub fn foot_site(leg: Leg) -> String {
    format!("{leg}_foot_site")
}

/// The touch sensor of a foot.
pub fn touch(leg: Leg) -> String {
    format!("{leg}_touch")
}
