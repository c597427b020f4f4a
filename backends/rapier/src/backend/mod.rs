//! [`RapierBackend`]: the [`PhysicsBackend`](rat_core::backend::PhysicsBackend) over a Rapier
//! world.
//!
//! - `mod.rs`: the backend, its constructors and accessors;
//! - `contacts.rs`: contact forces and reports (diagnostics);
//! - `checks.rs`: the step with its divergence checks, the initial-state checks;
//! - `physics.rs`: the `PhysicsBackend` implementation.

mod checks;
mod contacts;
mod physics;

pub use contacts::ContactReport;

use crate::NAME;
use crate::convert::{f, real, vector, vector3};
use crate::model::RapierModel;
use crate::rapier::prelude::*;
use crate::scene::JointSlot;
use crate::settings::RapierSettings;
use crate::world::WorldState;
use rat_core::error::BackendError;
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::Vector3;
use rat_core::scene::CompiledScene;
use std::sync::Arc;

/// The backend's own state besides the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StepState {
    /// Physics steps since reset.
    steps: u64,
    /// Joint targets in effect (rad), clamped into the joint ranges.
    targets: [f64; NUM_JOINTS],
    /// Targets of the last step (rad).
    step_targets: [f64; NUM_JOINTS],
    /// Joint angles at the start of the last step (rad).
    q_start: [f64; NUM_JOINTS],
    /// Whether a step has been taken since reset.
    stepped: bool,
    /// A non-finite target received by `set_joint_targets` (joint index, value).
    bad_target: Option<(usize, f64)>,
}

impl StepState {
    fn new() -> StepState {
        StepState {
            steps: 0,
            targets: [0.0; NUM_JOINTS],
            step_targets: [0.0; NUM_JOINTS],
            q_start: [0.0; NUM_JOINTS],
            stepped: false,
            bad_target: None,
        }
    }
}

/// A captured simulation state of a [`RapierBackend`]: clones of the Rapier world's bodies,
/// colliders, joints, contacts (with their warm-start impulses), islands and broad phase, and the
/// backend's targets and clock. Restoring it continues bit-identically.
#[derive(Clone)]
pub struct RapierSnapshot {
    fingerprint: u64,
    world: WorldState,
    state: StepState,
}

impl std::fmt::Debug for RapierSnapshot {
    fn fmt(&self, fm: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        fm.debug_struct("RapierSnapshot")
            .field("steps", &self.state.steps)
            .field("bodies", &self.world.bodies.len())
            .field("colliders", &self.world.colliders.len())
            .finish()
    }
}

/// The rat twin on one terrain in Rapier 0.36.1: one multibody with force-based servo motors.
///
/// See the [crate docs](crate) for the design and the measurements behind the defaults.
///
/// ```
/// use rat_core::backend::PhysicsBackend;
/// use rat_core::env::Env;
/// use rat_core::scene::CompiledScene;
/// use rat_rapier::RapierBackend;
///
/// let scene = CompiledScene::shipped("flat").unwrap();
/// let env = Env::new(RapierBackend::new(&scene).unwrap(), &scene);
/// // The env knows the standing pose on this terrain.
/// let stand = env.initial_state(0);
/// let mut b = env.into_backend();
/// b.reset(&stand).unwrap();
/// b.set_joint_targets(&stand.joint_targets);
/// b.step().unwrap();
/// let f = b.sensors().unwrap();
/// assert!((f.sim_time_s - 0.002).abs() < 1e-12);
/// assert!((f.imu_position_world.z - stand.body_position_m.z).abs() < 1e-3);
/// ```
pub struct RapierBackend {
    model: Arc<RapierModel>,
    world: PhysicsWorld,
    state: StepState,
    /// Set when a step diverged or Rapier panicked: the world must be reset (or restored) before
    /// it steps again, and every step until then repeats this error.
    poisoned: Option<BackendError>,
}

fn engine(message: String) -> BackendError {
    BackendError::Engine {
        backend: NAME.into(),
        message,
    }
}

impl RapierBackend {
    /// Builds the scene with the default [`RapierSettings`]: [`RapierModel::new`], then
    /// [`from_model`](Self::from_model). The robot starts at rest with zero joint angles and the
    /// trunk frame at the origin, i.e. partly inside the ground: call
    /// [`reset`](rat_core::backend::PhysicsBackend::reset) with a real initial state before
    /// stepping. To run many simulations of one scene, build the model once (or use
    /// [`RapierEngine`](crate::RapierEngine)).
    ///
    /// # Errors
    /// As [`RapierModel::new`].
    pub fn new(scene: &CompiledScene) -> Result<RapierBackend, BackendError> {
        RapierBackend::with_settings(scene, RapierSettings::default())
    }

    /// Builds the scene with `settings`.
    ///
    /// # Errors
    /// As [`RapierModel::new`].
    pub fn with_settings(
        scene: &CompiledScene,
        settings: RapierSettings,
    ) -> Result<RapierBackend, BackendError> {
        Ok(RapierBackend::from_model(Arc::new(RapierModel::new(
            scene, settings,
        )?)))
    }

    /// A simulation of a compiled model: a copy of its world, nothing built.
    pub fn from_model(model: Arc<RapierModel>) -> RapierBackend {
        RapierBackend {
            world: model.world(),
            model,
            state: StepState::new(),
            poisoned: None,
        }
    }

    /// The compiled model this simulation runs.
    pub fn model(&self) -> &Arc<RapierModel> {
        &self.model
    }

    /// The solver settings.
    pub fn settings(&self) -> &RapierSettings {
        &self.model.settings
    }

    /// The Rapier world, read-only (for diagnostics and queries).
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// The servo targets in effect (rad, crate-wide joint order), clamped into the joint ranges.
    pub fn joint_targets(&self) -> [f64; NUM_JOINTS] {
        self.state.targets
    }

    /// The Rapier body of model body `index` (the model's order: trunk, then thigh and shank of
    /// each leg), `None` past the last body. The trunk's Rapier frame sits at its centre of mass.
    pub fn body(&self, index: usize) -> Option<&RigidBody> {
        self.model
            .robot
            .bodies
            .get(index)
            .and_then(|h| self.world.bodies.get(*h))
    }

    /// The foot colliders in the [`world`](Self::world), LF, RF, LH, RH.
    pub fn foot_colliders(&self) -> [ColliderHandle; 4] {
        self.model.robot.feet
    }

    /// World positions of the foot points (m), LF, RF, LH, RH.
    pub fn foot_positions(&self) -> [Vector3<f64>; 4] {
        std::array::from_fn(|i| {
            let body = self.model.robot.bodies[self.model.robot.foot_bodies[i]];
            vector3(self.world.bodies[body].position() * vector(&self.model.robot.foot_tips[i]))
        })
    }

    /// Angle (rad) of passive joint `index` (the model's
    /// [`passive_joints`](rat_core::model::RobotModel::passive_joints) order: the faithful twin's
    /// knee and ankle of LF, RF, LH, RH), `None` past the last one (the rigid twin has none).
    pub fn passive_angle(&self, index: usize) -> Option<f64> {
        let slot = self.model.robot.passive.get(index)?;
        let mb = self.multibody();
        mb.link(slot.link).map(|l| f(l.joint().coords()[3]))
    }

    /// Puts passive joint `index` at `angle_rad` at rest (for tests and diagnostics: a spring's
    /// free response); the other coordinates keep their values.
    ///
    /// # Errors
    /// [`BackendError::Invalid`] naming the joint when `index` is past the last passive joint or
    /// the angle is not finite or outside the joint's range.
    pub fn set_passive_angle(&mut self, index: usize, angle_rad: f64) -> Result<(), BackendError> {
        let model = self.model.scene.model();
        let Some(pj) = model.passive_joints.get(index) else {
            return Err(BackendError::Invalid {
                backend: NAME.into(),
                field: "passive joint index".into(),
                value: index.to_string(),
                reason: format!(
                    "the robot has {} passive joints",
                    model.passive_joints.len()
                ),
            });
        };
        let (lo, hi) = pj.range_rad;
        if !(lo..=hi).contains(&angle_rad) {
            return Err(BackendError::Invalid {
                backend: NAME.into(),
                field: format!("angle of {}", pj.name),
                value: angle_rad.to_string(),
                reason: format!("must be finite and inside [{lo}, {hi}] rad"),
            });
        }
        let slot = self.model.robot.passive[index];
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.model.robot.multibody)
            .expect("the robot's multibody exists for the lifetime of the world");
        let mut disp = vec![real(0.0); mb.ndofs()];
        disp[slot.dof] =
            real(angle_rad) - mb.link(slot.link).map_or(0.0, |l| l.joint().coords()[3]);
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut()[slot.dof] = 0.0;
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        Ok(())
    }

    /// Rate (rad/s) of passive joint `index`, as [`passive_angle`](Self::passive_angle).
    pub fn passive_velocity(&self, index: usize) -> Option<f64> {
        let slot = self.model.robot.passive.get(index)?;
        Some(f(self.multibody().generalized_velocity()[slot.dof]))
    }

    /// The trunk's centre-of-mass velocity and angular velocity in the world (m/s, rad/s): the
    /// free root's generalized velocities (Rapier's `RigidBody` velocities of multibody links are
    /// one step stale after `step`), zero on the fixed stand.
    fn trunk_velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        if self.model.settings.fixed_trunk {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let v = self.multibody().generalized_velocity();
        (
            Vector3::new(f(v[0]), f(v[1]), f(v[2])),
            Vector3::new(f(v[3]), f(v[4]), f(v[5])),
        )
    }

    fn multibody(&self) -> &Multibody {
        self.world
            .multibody_joints
            .get_multibody(self.model.robot.multibody)
            .expect("the robot's multibody exists for the lifetime of the world")
    }

    fn multibody_mut(&mut self) -> &mut Multibody {
        self.world
            .multibody_joints
            .get_multibody_mut(self.model.robot.multibody)
            .expect("the robot's multibody exists for the lifetime of the world")
    }

    /// Joint angle of a slot (rad): the revolute's coordinate (Rapier's `AngX` of the joint frame,
    /// which the builder aligns with the body `+y` axis).
    fn joint_angle(mb: &Multibody, slot: &JointSlot) -> f64 {
        mb.link(slot.link)
            .map_or(f64::NAN, |l| f(l.joint().coords()[3]))
    }

    fn write_motor(&mut self, j: usize) {
        let slot = self.model.robot.joints[j];
        let target = self.state.targets[j];
        if let Some(link) = self.multibody_mut().link_mut(slot.link) {
            link.joint.data.set_motor_position(
                JointAxis::AngX,
                real(target),
                real(slot.servo.kp),
                real(slot.motor_damping),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::backend::PhysicsBackend;
    use rat_core::env::Env;
    use rat_core::spec::{EnvSpec, Scene};

    fn whole_com(b: &RapierBackend) -> Vector3<f64> {
        let (mut m, mut c) = (0.0, Vector3::zeros());
        for i in 0..b.model.robot.bodies.len() {
            let rb = b.body(i).expect("body");
            m += f(rb.mass());
            c += f(rb.mass()) * vector3(rb.center_of_mass());
        }
        c / m
    }

    /// A free robot spinning without gravity: its centre of mass moves uniformly. (Rapier integrates
    /// a free multibody root's position with its centre-of-mass velocity; with the root frame away
    /// from the centre of mass the trunk's centre of mass would circle around the frame origin.)
    #[test]
    fn a_spinning_robot_keeps_its_centre_of_mass_on_a_straight_line() {
        let mut scene = Scene::shipped("flat").expect("shipped");
        scene.robot.simulation.gravity_mps2 = 0.0;
        let scene = CompiledScene::new(scene, EnvSpec::shipped()).expect("env");
        let env = Env::new(RapierBackend::new(&scene).expect("build"), &scene);
        let mut init = env.initial_state(0);
        init.body_position_m.z = 1.0;
        let mut b = env.into_backend();
        b.reset(&init).expect("reset");
        b.step().expect("step");
        // Spin the trunk about an axis tilted from every principal axis.
        let mb = b.multibody_mut();
        let mut v = mb.generalized_velocity_mut();
        v[3] = 1.0;
        v[4] = 2.0;
        v[5] = 3.0;
        let mut com = vec![whole_com(&b)];
        for _ in 0..2 {
            for _ in 0..250 {
                b.step().expect("step");
            }
            com.push(whole_com(&b));
        }
        let travel = (com[2] - com[0]).norm();
        let curvature = (com[2] - 2.0 * com[1] + com[0]).norm();
        assert!(
            curvature < 1e-4,
            "centre of mass path bends by {curvature} m over a travel of {travel} m"
        );
        assert!(
            b.sensors().expect("sensors").imu_gyro_body.norm() > 1.0,
            "still spinning"
        );
    }
}
