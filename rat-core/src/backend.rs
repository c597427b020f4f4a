//! The thin physics-backend trait every engine implements.
//!
//! A backend compiles a [`Scene`](crate::spec::Scene) (through [`RobotModel`])
//! into its engine, then only steps, applies joint targets and reads sensors. Gait, kinematics,
//! time clusters and reward stay in this crate, like dm_control's split of `Physics` and `Task`.
//!
//! The trait is mockable with `mockall` (see the env's tests).

use crate::error::{BackendError, DivergenceReason};
use crate::leg::NUM_JOINTS;
use crate::model::RobotModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// What the simulated sensors read at one instant.
///
/// Velocities are those of the IMU site; the orientation rotates body vectors into the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFrame {
    /// Simulated time since reset (s).
    pub sim_time_s: f64,
    /// IMU linear velocity in the body frame (m/s).
    pub imu_velocity_body: Vector3<f64>,
    /// IMU angular velocity (gyro) in the body frame (rad/s).
    pub imu_gyro_body: Vector3<f64>,
    /// Body orientation, body to world.
    pub orientation: UnitQuaternion<f64>,
    /// IMU position in the world (m). For metrics only: the robot has no such sensor.
    pub imu_position_world: Vector3<f64>,
    /// Angles of the eight servo joints in the crate-wide joint order (rad): hip and knee (rigid
    /// twin), m1 and m2 (faithful twin).
    pub joint_positions: [f64; NUM_JOINTS],
    /// Joint velocities (rad/s).
    pub joint_velocities: [f64; NUM_JOINTS],
    /// Servo torques applied in the last step (N m), for power and cost of transport.
    pub joint_torques: [f64; NUM_JOINTS],
    /// Foot contacts LF, RF, LH, RH, where the engine reports them.
    pub foot_contacts: Option<[bool; 4]>,
}

impl Default for SensorFrame {
    fn default() -> Self {
        SensorFrame {
            sim_time_s: 0.0,
            imu_velocity_body: Vector3::zeros(),
            imu_gyro_body: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
            imu_position_world: Vector3::zeros(),
            joint_positions: [0.0; NUM_JOINTS],
            joint_velocities: [0.0; NUM_JOINTS],
            joint_torques: [0.0; NUM_JOINTS],
            foot_contacts: None,
        }
    }
}

impl SensorFrame {
    /// IMU linear velocity in the world frame (m/s).
    pub fn imu_velocity_world(&self) -> Vector3<f64> {
        self.orientation * self.imu_velocity_body
    }

    /// The first non-finite quantity, if any, as a divergence reason.
    pub fn non_finite(&self) -> Option<DivergenceReason> {
        let bad = |name: &str| {
            Some(DivergenceReason::NonFinite {
                quantity: name.to_string(),
            })
        };
        if !self.imu_velocity_body.iter().all(|v| v.is_finite()) {
            return bad("imu_velocity");
        }
        if !self.imu_gyro_body.iter().all(|v| v.is_finite()) {
            return bad("imu_gyro");
        }
        if !self.orientation.coords.iter().all(|v| v.is_finite()) {
            return bad("orientation");
        }
        if !self.imu_position_world.iter().all(|v| v.is_finite()) {
            return bad("imu_position");
        }
        if !self.joint_positions.iter().all(|v| v.is_finite()) {
            return bad("joint_positions");
        }
        if !self.joint_velocities.iter().all(|v| v.is_finite()) {
            return bad("joint_velocities");
        }
        if !self.joint_torques.iter().all(|v| v.is_finite()) {
            return bad("joint_torques");
        }
        None
    }
}

/// The state a backend resets to: the trunk pose and the joint angles, at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialState {
    /// Trunk frame origin (the IMU) in the world (m).
    pub body_position_m: Vector3<f64>,
    /// Trunk orientation, body to world.
    pub body_orientation: UnitQuaternion<f64>,
    /// Joint angles in the crate-wide order (rad).
    pub joint_angles: [f64; NUM_JOINTS],
    /// Joint targets the servos hold from the first step (rad).
    pub joint_targets: [f64; NUM_JOINTS],
}

/// A physics engine running one robot on one terrain.
///
/// Implementations keep the state of one simulation; the env drives them as
/// `reset`, then repeatedly `set_joint_targets`, `step`, `sensors`.
pub trait PhysicsBackend: Send {
    /// An engine state that [`restore`](Self::restore) returns to exactly.
    type Snapshot: Clone + Send + 'static;

    /// Engine name (`"mujoco"`, `"rapier"`, `"pybullet"`, ...).
    fn name(&self) -> &'static str;

    /// Puts the robot in `initial`, at rest, time zero.
    ///
    /// # Errors
    /// [`BackendError`] if the engine rejects the state.
    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError>;

    /// Sets the targets of the eight servos for the following steps (rad, crate-wide joint order):
    /// for the rigid twin the hip and knee joint angles, for the faithful twin
    /// ([`Mechanism::Tendon`](crate::model::Mechanism::Tendon)) the hip servo's and reel servo's
    /// motor angles m1, m2 (the knee then follows the tendon and its spring). A servo joint is
    /// `RobotModel::joints[j]`, whatever it drives.
    fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]);

    /// Advances one timestep.
    ///
    /// # Errors
    /// [`BackendError::Diverged`] when the state blows up (the episode must end), other variants for
    /// engine failures.
    fn step(&mut self) -> Result<(), BackendError>;

    /// One engine step with nothing around it, for measuring the env's overhead. Defaults to
    /// [`step`](Self::step).
    ///
    /// # Errors
    /// As [`step`](Self::step).
    fn raw_step(&mut self) -> Result<(), BackendError> {
        self.step()
    }

    /// Reads the sensors after the last step.
    ///
    /// # Errors
    /// [`BackendError`] when the engine cannot be read (e.g. a worker process died).
    fn sensors(&mut self) -> Result<SensorFrame, BackendError>;

    /// Captures the full simulation state.
    ///
    /// # Errors
    /// [`BackendError::Snapshot`] if the engine cannot serialise its state.
    fn snapshot(&mut self) -> Result<Self::Snapshot, BackendError>;

    /// Returns to a captured state; stepping afterwards repeats the original continuation.
    ///
    /// # Errors
    /// [`BackendError::Snapshot`] if the snapshot does not fit this simulation.
    fn restore(&mut self, snapshot: &Self::Snapshot) -> Result<(), BackendError>;

    /// Writes the world pose of every body frame of `model` (the robot this backend was built
    /// from), in [`RobotModel::bodies`] order, into `out` (cleared first): frame origins in m,
    /// orientations body to world, after the last step. For viewers and recorders: it must not
    /// change the simulation (stepping afterwards continues exactly as without the call).
    ///
    /// The default computes them from [`sensors`](Self::sensors) with [`kinematic_body_poses`]
    /// (the trunk frame from the IMU pose, the legs from the joint angles), which is exact for an
    /// engine that simulates the tree in joint coordinates; the built-in engines report their own
    /// bodies' poses.
    ///
    /// # Errors
    /// [`BackendError`] when the engine cannot be read.
    fn body_poses(
        &mut self,
        model: &RobotModel,
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), BackendError> {
        let frame = self.sensors()?;
        kinematic_body_poses(model, &frame, out);
        Ok(())
    }

    /// Writes the world points of the robot-terrain contacts of the last step into `out`
    /// (cleared first, m) and returns `true`, or returns `false` when the engine does not report
    /// contact points (the default). Must not change the simulation.
    ///
    /// # Errors
    /// [`BackendError`] when the engine cannot be read.
    fn contact_points(&mut self, out: &mut Vec<Vector3<f64>>) -> Result<bool, BackendError> {
        out.clear();
        Ok(false)
    }
}

/// The world poses of every body frame of `model` for the trunk pose and joint angles of `frame`
/// (m, body to world), in [`RobotModel::bodies`] order, into `out` (cleared first): the default of
/// [`PhysicsBackend::body_poses`]. The trunk frame is the IMU pose moved back by the IMU offset
/// ([`RobotModel::imu_position`]); every other body follows by [`RobotModel::body_frames`].
pub fn kinematic_body_poses(
    model: &RobotModel,
    frame: &SensorFrame,
    out: &mut Vec<Isometry3<f64>>,
) {
    out.clear();
    let r = frame.orientation;
    let origin = frame.imu_position_world - r * model.imu_position;
    for (p, angle) in model.body_frames(&frame.joint_positions) {
        let q = r * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle);
        out.push(Isometry3::from_parts(Translation3::from(origin + r * p), q));
    }
}

impl<B: PhysicsBackend + ?Sized> PhysicsBackend for Box<B> {
    type Snapshot = B::Snapshot;
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError> {
        (**self).reset(initial)
    }
    fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]) {
        (**self).set_joint_targets(targets)
    }
    fn step(&mut self) -> Result<(), BackendError> {
        (**self).step()
    }
    fn raw_step(&mut self) -> Result<(), BackendError> {
        (**self).raw_step()
    }
    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        (**self).sensors()
    }
    fn snapshot(&mut self) -> Result<Self::Snapshot, BackendError> {
        (**self).snapshot()
    }
    fn restore(&mut self, snapshot: &Self::Snapshot) -> Result<(), BackendError> {
        (**self).restore(snapshot)
    }
    fn body_poses(
        &mut self,
        model: &RobotModel,
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), BackendError> {
        (**self).body_poses(model, out)
    }
    fn contact_points(&mut self, out: &mut Vec<Vector3<f64>>) -> Result<bool, BackendError> {
        (**self).contact_points(out)
    }
}

#[cfg(any(test, feature = "mock"))]
mockall::mock! {
    /// A `mockall` mock of [`PhysicsBackend`] (feature `mock`), for unit tests of code that drives
    /// a backend: set expectations on `reset`, `set_joint_targets`, `step`, `sensors`, ... and hand
    /// it to an [`Env`](crate::env::Env).
    ///
    /// ```
    /// use rat_core::backend::{MockBackend, PhysicsBackend, SensorFrame};
    /// use rat_core::env::Env;
    /// use rat_core::scene::CompiledScene;
    /// let mut b = MockBackend::new();
    /// b.expect_name().return_const("mock");
    /// b.expect_reset().returning(|_| Ok(()));
    /// b.expect_set_joint_targets().return_const(());
    /// b.expect_step().times(500 + 47).returning(|| Ok(()));
    /// b.expect_sensors().returning(|| {
    ///     let mut f = SensorFrame::default();
    ///     f.imu_position_world.z = 0.064;
    ///     f.imu_velocity_body.x = 0.2;
    ///     Ok(f)
    /// });
    /// let mut env = Env::new(b, &CompiledScene::shipped("flat").unwrap());
    /// env.reset(0).unwrap();
    /// let out = env.step(&[1.0; 4]).unwrap();
    /// assert!((out.reward - 4.0 * 0.2).abs() < 1e-12);
    /// ```
    pub Backend {}
    impl PhysicsBackend for Backend {
        type Snapshot = u64;
        fn name(&self) -> &'static str;
        fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError>;
        fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]);
        fn step(&mut self) -> Result<(), BackendError>;
        fn raw_step(&mut self) -> Result<(), BackendError>;
        fn sensors(&mut self) -> Result<SensorFrame, BackendError>;
        fn snapshot(&mut self) -> Result<u64, BackendError>;
        fn restore(&mut self, snapshot: &u64) -> Result<(), BackendError>;
    }
}

/// Tiny deterministic backends for this crate's unit tests.
#[cfg(test)]
pub(crate) mod testing_glide {
    use super::*;

    /// The trunk glides forward at a constant speed at the standing height.
    pub(crate) struct Glide {
        dt: f64,
        speed: f64,
        t: f64,
    }

    impl Glide {
        pub(crate) fn new(dt: f64, speed: f64) -> Glide {
            Glide { dt, speed, t: 0.0 }
        }
    }

    impl PhysicsBackend for Glide {
        type Snapshot = f64;
        fn name(&self) -> &'static str {
            "glide"
        }
        fn reset(&mut self, _: &InitialState) -> Result<(), BackendError> {
            self.t = 0.0;
            Ok(())
        }
        fn set_joint_targets(&mut self, _: &[f64; NUM_JOINTS]) {}
        fn step(&mut self) -> Result<(), BackendError> {
            self.t += self.dt;
            Ok(())
        }
        fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
            Ok(SensorFrame {
                sim_time_s: self.t,
                imu_velocity_body: Vector3::new(self.speed, 0.0, 0.0),
                imu_position_world: Vector3::new(self.speed * self.t, 0.0, 0.064),
                ..SensorFrame::default()
            })
        }
        fn snapshot(&mut self) -> Result<f64, BackendError> {
            Ok(self.t)
        }
        fn restore(&mut self, s: &f64) -> Result<(), BackendError> {
            self.t = *s;
            Ok(())
        }
    }

    /// A backend with another snapshot type.
    pub(crate) struct Other;

    impl PhysicsBackend for Other {
        type Snapshot = String;
        fn name(&self) -> &'static str {
            "other"
        }
        fn reset(&mut self, _: &InitialState) -> Result<(), BackendError> {
            Ok(())
        }
        fn set_joint_targets(&mut self, _: &[f64; NUM_JOINTS]) {}
        fn step(&mut self) -> Result<(), BackendError> {
            Ok(())
        }
        fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
            Ok(SensorFrame::default())
        }
        fn snapshot(&mut self) -> Result<String, BackendError> {
            Ok(String::new())
        }
        fn restore(&mut self, _: &String) -> Result<(), BackendError> {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_names_the_quantity() {
        let mut f = SensorFrame::default();
        assert_eq!(f.non_finite(), None);
        f.joint_velocities[3] = f64::NAN;
        assert_eq!(
            f.non_finite(),
            Some(DivergenceReason::NonFinite {
                quantity: "joint_velocities".into()
            })
        );
    }

    #[test]
    fn kinematic_poses_put_the_trunk_frame_under_the_imu_and_the_feet_on_the_legs() {
        let model = RobotModel::compile(&crate::spec::RobotSpec::shipped()).unwrap();
        let mut q = [0.0; NUM_JOINTS];
        q[0] = 0.3;
        q[1] = -0.5;
        let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let f = SensorFrame {
            orientation: yaw,
            imu_position_world: Vector3::new(1.0, 2.0, 0.06) + yaw * model.imu_position,
            joint_positions: q,
            ..SensorFrame::default()
        };
        let mut poses = vec![];
        kinematic_body_poses(&model, &f, &mut poses);
        assert_eq!(poses.len(), model.bodies.len());
        assert!((poses[0].translation.vector - Vector3::new(1.0, 2.0, 0.06)).norm() < 1e-15);
        // The LF foot point through the world poses equals the trunk-frame kinematics, rotated.
        let foot = model.feet[0];
        let trunk_frame = model.feet_in_trunk(&q)[0];
        let world = poses[foot.body] * nalgebra::Point3::from(foot.tip);
        let expected = Vector3::new(1.0, 2.0, 0.06) + yaw * trunk_frame;
        assert!(
            (world.coords - expected).norm() < 1e-12,
            "{world} vs {expected}"
        );
        // The shank turns by hip + knee about the body y axis.
        let rel = poses[0].rotation.inverse() * poses[foot.body].rotation;
        assert!((rel.angle() - 0.2).abs() < 1e-12);
    }

    #[test]
    fn world_velocity_rotates_body_velocity() {
        let f = SensorFrame {
            imu_velocity_body: Vector3::new(1.0, 0.0, 0.0),
            orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            ..SensorFrame::default()
        };
        assert!((f.imu_velocity_world() - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
    }
}
