//! [`RapierBackend`]: the [`PhysicsBackend`] over a Rapier world.

use crate::NAME;
use crate::convert::{f, real, rotation, unit_quaternion, vector, vector3};
use crate::rapier::prelude::*;
use crate::scene::{self, JointSlot, RobotHandles, TERRAIN};
use crate::settings::RapierSettings;
use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::Vector3;
use rat_core::scene::CompiledScene;
use std::hash::{Hash, Hasher};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// The parts of a Rapier world that change while it steps (everything but the gravity, the
/// integration parameters and the pipelines' scratch workspaces).
#[derive(Clone)]
struct WorldState {
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
}

impl WorldState {
    fn capture(w: &PhysicsWorld) -> WorldState {
        WorldState {
            islands: w.islands.clone(),
            broad_phase: w.broad_phase.clone(),
            narrow_phase: w.narrow_phase.clone(),
            bodies: w.bodies.clone(),
            colliders: w.colliders.clone(),
            impulse_joints: w.impulse_joints.clone(),
            multibody_joints: w.multibody_joints.clone(),
            soft_bodies: w.soft_bodies.clone(),
        }
    }

    /// Writes this state into `w`, reusing `w`'s allocations where the types allow it.
    fn write_into(&self, w: &mut PhysicsWorld) {
        w.islands.clone_from(&self.islands);
        w.broad_phase.clone_from(&self.broad_phase);
        w.narrow_phase.clone_from(&self.narrow_phase);
        w.bodies.clone_from(&self.bodies);
        w.colliders.clone_from(&self.colliders);
        w.impulse_joints.clone_from(&self.impulse_joints);
        w.multibody_joints.clone_from(&self.multibody_joints);
        w.soft_bodies.clone_from(&self.soft_bodies);
    }
}

/// The backend's own state besides the world.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StepState {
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

/// One robot-terrain contact (see [`RapierBackend::contacts`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactReport {
    /// The robot geom's name (e.g. `"LF_foot"`, `"torso"`).
    pub robot_geom: String,
    /// The terrain collider's name: `"ground"` or the obstacle's name.
    pub terrain: String,
    /// Normal force of the last step (N).
    pub normal_force_n: f64,
    /// Deepest penetration (m; negative: a speculative contact not yet touching).
    pub depth_m: f64,
}

/// A captured simulation state of a [`RapierBackend`]: clones of the Rapier world's bodies,
/// colliders, joints, contacts (with their warm-start impulses), islands and broad phase, and the
/// backend's targets and clock. Restoring it continues bit-identically.
#[derive(Clone)]
pub struct RapierSnapshot {
    scene: u64,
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
    settings: RapierSettings,
    world: PhysicsWorld,
    /// The freshly built world, which `reset` starts from.
    template: WorldState,
    robot: RobotHandles,
    joint_names: Vec<String>,
    /// IMU site relative to the trunk's centre of mass, in the trunk frame (m).
    imu_from_com: Vector3<f64>,
    dt: f64,
    /// Substep length (s).
    h: f64,
    scene: u64,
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

fn fingerprint(scene: &CompiledScene, settings: &RapierSettings) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    format!("{:?}{settings:?}", scene.scene()).hash(&mut h);
    h.finish()
}

impl RapierBackend {
    /// Physics timestep of the simulation (s): the scene's.
    pub fn timestep(&self) -> f64 {
        self.dt
    }

    /// Builds the scene with the default [`RapierSettings`]. The robot starts at rest with zero
    /// joint angles and the trunk frame at the origin, i.e. partly inside the ground: call
    /// [`reset`](PhysicsBackend::reset) with a real initial state before stepping.
    ///
    /// # Errors
    /// [`BackendError::Build`] when the robot or terrain spec is invalid or Rapier refuses the
    /// model.
    pub fn new(scene: &CompiledScene) -> Result<RapierBackend, BackendError> {
        RapierBackend::with_settings(scene, RapierSettings::default())
    }

    /// Builds the scene with `settings`.
    ///
    /// # Errors
    /// [`BackendError::Build`] when a setting or spec is invalid or Rapier refuses the model.
    pub fn with_settings(
        scene: &CompiledScene,
        settings: RapierSettings,
    ) -> Result<RapierBackend, BackendError> {
        settings.validate()?;
        let build = |message: String| BackendError::Build {
            backend: NAME.into(),
            message,
        };
        let model = scene.model();
        let (world, robot) = scene::build(model, scene.terrain(), &settings).map_err(build)?;
        let template = WorldState::capture(&world);
        Ok(RapierBackend {
            imu_from_com: model.imu_position - robot.trunk_com,
            joint_names: model.joints.iter().map(|j| j.name.clone()).collect(),
            dt: model.timestep_s,
            h: model.timestep_s / settings.substeps as f64,
            scene: fingerprint(scene, &settings),
            settings,
            world,
            template,
            robot,
            state: StepState::new(),
            poisoned: None,
        })
    }

    /// The solver settings.
    pub fn settings(&self) -> &RapierSettings {
        &self.settings
    }

    /// The Rapier world, read-only (for diagnostics and queries).
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// The servo targets in effect (rad, crate-wide joint order), clamped into the joint ranges.
    pub fn joint_targets(&self) -> [f64; NUM_JOINTS] {
        self.state.targets
    }

    /// Normal force of the terrain on each foot in the last step (N), LF, RF, LH, RH: the normal
    /// contact impulses divided by the timestep.
    pub fn foot_normal_forces(&self) -> [f64; 4] {
        self.robot.feet.map(|foot| {
            let impulse: f64 = self
                .world
                .narrow_phase
                .contact_pairs_with(foot)
                .filter(|p| self.is_terrain_pair(p))
                .map(|p| f(p.total_impulse_magnitude()))
                .sum();
            impulse / self.dt
        })
    }

    /// Deepest penetration of a robot collider into the terrain (m), 0 without contact.
    pub fn max_penetration_m(&self) -> f64 {
        let mut deepest: Real = 0.0;
        for pair in self.world.narrow_phase.contact_pairs() {
            if let Some((_, c)) = pair.find_deepest_contact() {
                deepest = deepest.max(-c.dist);
            }
        }
        f(deepest)
    }

    /// The Rapier body of model body `index` (the model's order: trunk, then thigh and shank of
    /// each leg), `None` past the last body. The trunk's Rapier frame sits at its centre of mass.
    pub fn body(&self, index: usize) -> Option<&RigidBody> {
        self.robot
            .bodies
            .get(index)
            .and_then(|h| self.world.bodies.get(*h))
    }

    /// The foot colliders in the [`world`](Self::world), LF, RF, LH, RH.
    pub fn foot_colliders(&self) -> [ColliderHandle; 4] {
        self.robot.feet
    }

    /// World positions of the foot points (m), LF, RF, LH, RH.
    pub fn foot_positions(&self) -> [Vector3<f64>; 4] {
        std::array::from_fn(|i| {
            let body = self.robot.bodies[self.robot.foot_bodies[i]];
            vector3(self.world.bodies[body].position() * vector(&self.robot.foot_tips[i]))
        })
    }

    /// Every robot-terrain contact of the last step: which geom touches which obstacle
    /// (`"ground"` for the ground plane), with the normal force and the deepest penetration.
    /// Allocates; meant for diagnostics, not for the control loop.
    pub fn contacts(&self) -> Vec<ContactReport> {
        let name = |h: ColliderHandle| {
            self.robot
                .collider_names
                .iter()
                .find(|(c, _)| *c == h)
                .map_or_else(|| "?".to_string(), |(_, n)| n.clone())
        };
        let mut out = vec![];
        for pair in self.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (robot, terrain) = if self.is_terrain_collider(pair.collider1) {
                (pair.collider2, pair.collider1)
            } else {
                (pair.collider1, pair.collider2)
            };
            let depth = pair.find_deepest_contact().map_or(0.0, |(_, c)| f(-c.dist));
            out.push(ContactReport {
                robot_geom: name(robot),
                terrain: name(terrain),
                normal_force_n: f(pair.total_impulse_magnitude()) / self.dt,
                depth_m: depth,
            });
        }
        out
    }

    fn is_terrain_collider(&self, c: ColliderHandle) -> bool {
        self.world
            .colliders
            .get(c)
            .is_some_and(|c| c.collision_groups().memberships.contains(TERRAIN))
    }

    fn is_terrain_pair(&self, pair: &ContactPair) -> bool {
        self.is_terrain_collider(pair.collider1) || self.is_terrain_collider(pair.collider2)
    }

    /// The trunk's centre-of-mass velocity and angular velocity in the world (m/s, rad/s): the
    /// free root's generalized velocities (Rapier's `RigidBody` velocities of multibody links are
    /// one step stale after `step`), zero on the fixed stand.
    fn trunk_velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        if self.settings.fixed_trunk {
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
            .get_multibody(self.robot.multibody)
            .expect("the robot's multibody exists for the lifetime of the world")
    }

    fn multibody_mut(&mut self) -> &mut Multibody {
        self.world
            .multibody_joints
            .get_multibody_mut(self.robot.multibody)
            .expect("the robot's multibody exists for the lifetime of the world")
    }

    /// Joint angle of a slot (rad): the revolute's coordinate (Rapier's `AngX` of the joint frame,
    /// which the builder aligns with the body `+y` axis).
    fn joint_angle(mb: &Multibody, slot: &JointSlot) -> f64 {
        mb.link(slot.link)
            .map_or(f64::NAN, |l| f(l.joint().coords()[3]))
    }

    fn write_motor(&mut self, j: usize) {
        let slot = self.robot.joints[j];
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

    fn diverged(&self, reason: DivergenceReason) -> BackendError {
        BackendError::Diverged {
            backend: NAME.into(),
            sim_time_s: self.state.steps as f64 * self.dt,
            reason,
        }
    }

    fn out_of_bounds(&self, quantity: String, value: f64, limit: f64) -> BackendError {
        self.diverged(DivergenceReason::OutOfBounds {
            quantity,
            value,
            limit,
        })
    }

    /// Refuses to step a poisoned world or with a non-finite target.
    fn check_ready(&self) -> Result<(), BackendError> {
        if let Some(e) = &self.poisoned {
            return Err(e.clone());
        }
        if let Some((j, v)) = self.state.bad_target {
            return Err(engine(format!(
                "joint target of {} is {v}; targets must be finite (rad)",
                self.joint_names[j]
            )));
        }
        Ok(())
    }

    /// One Rapier step, with the bookkeeping the sensors need.
    fn advance(&mut self) -> Result<(), BackendError> {
        self.check_ready()?;
        let mb = self.multibody();
        let mut q = [0.0; NUM_JOINTS];
        for (qj, slot) in q.iter_mut().zip(&self.robot.joints) {
            *qj = Self::joint_angle(mb, slot);
        }
        self.state.q_start = q;
        self.state.step_targets = self.state.targets;
        let world = &mut self.world;
        let outcome = catch_unwind(AssertUnwindSafe(|| world.step()));
        self.state.steps += 1;
        self.state.stepped = true;
        if let Err(payload) = outcome {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            return self.poison(self.diverged(DivergenceReason::EngineWarning {
                message: format!("Rapier panicked: {msg}"),
            }));
        }
        if !self.world.quarantine().bodies().is_empty() {
            let n = self.world.quarantine().bodies().len();
            return self.poison(self.diverged(DivergenceReason::NonFinite {
                quantity: format!("body pose or velocity ({n} bodies quarantined by Rapier)"),
            }));
        }
        Ok(())
    }

    /// Records a divergence so that further steps repeat it until `reset` or `restore`.
    fn poison(&mut self, e: BackendError) -> Result<(), BackendError> {
        self.poisoned = Some(e.clone());
        Err(e)
    }

    /// Checks the state after a step against the divergence limits.
    fn check_divergence(&self) -> Result<(), BackendError> {
        let lim = self.settings.divergence;
        let mb = self.multibody();
        let v = mb.generalized_velocity();
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(self.diverged(DivergenceReason::NonFinite {
                quantity: format!("generalized velocity {i}"),
            }));
        }
        let trunk = self.world.bodies[self.robot.trunk].position();
        if !(trunk.translation.is_finite() && trunk.rotation.is_finite()) {
            return Err(self.diverged(DivergenceReason::NonFinite {
                quantity: "trunk pose".into(),
            }));
        }
        let (v_com, w) = self.trunk_velocity();
        let lin = v_com.norm();
        if lin > lim.max_linear_speed_mps {
            return Err(self.out_of_bounds(
                "trunk speed (m/s)".into(),
                lin,
                lim.max_linear_speed_mps,
            ));
        }
        let ang = w.norm();
        if ang > lim.max_angular_speed_radps {
            return Err(self.out_of_bounds(
                "trunk angular speed (rad/s)".into(),
                ang,
                lim.max_angular_speed_radps,
            ));
        }
        for (j, slot) in self.robot.joints.iter().enumerate() {
            let w = f(v[slot.dof]).abs();
            if w > lim.max_angular_speed_radps {
                return Err(self.out_of_bounds(
                    format!("joint speed of {} (rad/s)", self.joint_names[j]),
                    w,
                    lim.max_angular_speed_radps,
                ));
            }
        }
        let pen = self.max_penetration_m();
        if pen > lim.max_penetration_m {
            return Err(self.out_of_bounds(
                "penetration depth into the terrain (m)".into(),
                pen,
                lim.max_penetration_m,
            ));
        }
        Ok(())
    }

    fn check_initial(&self, init: &InitialState) -> Result<(), BackendError> {
        let finite = init.body_position_m.iter().all(|v| v.is_finite())
            && init.body_orientation.coords.iter().all(|v| v.is_finite())
            && init
                .joint_angles
                .iter()
                .chain(&init.joint_targets)
                .all(|v| v.is_finite());
        if !finite {
            return Err(engine(format!(
                "initial state has a non-finite value: {init:?}"
            )));
        }
        for (j, slot) in self.robot.joints.iter().enumerate() {
            let (lo, hi) = slot.servo.range;
            let q = init.joint_angles[j];
            if q < lo - 1e-9 || q > hi + 1e-9 {
                return Err(engine(format!(
                    "initial angle {q} rad of {} lies outside its range [{lo}, {hi}] rad",
                    self.joint_names[j]
                )));
            }
        }
        Ok(())
    }
}

impl PhysicsBackend for RapierBackend {
    type Snapshot = RapierSnapshot;

    fn name(&self) -> &'static str {
        NAME
    }

    /// # Errors
    /// [`BackendError::Engine`] for a non-finite value or a joint angle outside its range.
    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError> {
        self.check_initial(initial)?;
        self.template.write_into(&mut self.world);
        self.poisoned = None;
        let rot = initial.body_orientation;
        let com = initial.body_position_m + rot * self.robot.trunk_com;
        let trunk = self.robot.trunk;
        self.world.bodies[trunk].set_position(Pose::from_parts(vector(&com), rotation(&rot)), true);
        let mut disp = vec![real(0.0); self.robot.ndofs];
        for (j, slot) in self.robot.joints.iter().enumerate() {
            disp[slot.dof] = real(initial.joint_angles[j]);
        }
        let bodies = &mut self.world.bodies;
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.robot.multibody)
            .expect("the robot's multibody exists for the lifetime of the world");
        mb.apply_displacements(&disp);
        mb.forward_kinematics(bodies, true);
        mb.update_rigid_bodies(bodies, true);
        self.state = StepState::new();
        for (j, slot) in self.robot.joints.iter().enumerate() {
            self.state.targets[j] = slot.servo.clamp_target(initial.joint_targets[j]);
        }
        for j in 0..NUM_JOINTS {
            self.write_motor(j);
        }
        Ok(())
    }

    /// Targets are clamped into the joint ranges (as MuJoCo clamps to `ctrlrange`). A non-finite
    /// target is not applied; the next `step` fails with [`BackendError::Engine`] naming it.
    fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]) {
        self.state.bad_target = None;
        for (j, &t) in targets.iter().enumerate() {
            if !t.is_finite() {
                self.state.bad_target.get_or_insert((j, t));
                continue;
            }
            self.state.targets[j] = self.robot.joints[j].servo.clamp_target(t);
            self.write_motor(j);
        }
    }

    /// # Errors
    /// [`BackendError::Diverged`] for a non-finite state, a speed or penetration beyond
    /// [`DivergenceLimits`](crate::DivergenceLimits), or a panic inside Rapier; the same error
    /// again on every step until `reset` or `restore`. [`BackendError::Engine`] after a non-finite
    /// target (until finite targets are set).
    fn step(&mut self) -> Result<(), BackendError> {
        self.advance()?;
        match self.check_divergence() {
            Ok(()) => Ok(()),
            Err(e) => self.poison(e),
        }
    }

    /// A Rapier step without the divergence checks (non-finite bodies quarantined by Rapier and
    /// panics are still reported).
    ///
    /// # Errors
    /// As [`step`](Self::step), without the speed and penetration limits.
    fn raw_step(&mut self) -> Result<(), BackendError> {
        self.advance()
    }

    /// Never fails: every quantity is read from the world in memory.
    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        let mb = self.multibody();
        let v = mb.generalized_velocity();
        let pose = self.world.bodies[self.robot.trunk].position();
        let orientation = unit_quaternion(pose.rotation);
        let inv = orientation.inverse();
        let com = vector3(pose.translation);
        let (v_com, w) = self.trunk_velocity();
        let gyro = inv * w;
        let r = self.imu_from_com;
        let mut frame = SensorFrame {
            sim_time_s: self.state.steps as f64 * self.dt,
            imu_velocity_body: inv * v_com + gyro.cross(&r),
            imu_gyro_body: gyro,
            orientation,
            imu_position_world: com + orientation * r,
            foot_contacts: None,
            ..SensorFrame::default()
        };
        let law = self.settings.servo_law;
        for (j, slot) in self.robot.joints.iter().enumerate() {
            frame.joint_positions[j] = Self::joint_angle(mb, slot);
            frame.joint_velocities[j] = f(v[slot.dof]);
            if self.state.stepped {
                frame.joint_torques[j] = slot.servo.torque(
                    law,
                    self.h,
                    self.state.step_targets[j],
                    self.state.q_start[j],
                    frame.joint_velocities[j],
                );
            }
        }
        let forces = self.foot_normal_forces();
        frame.foot_contacts = Some(forces.map(|fz| fz > 0.0));
        Ok(frame)
    }

    /// Never fails.
    fn snapshot(&mut self) -> Result<RapierSnapshot, BackendError> {
        Ok(RapierSnapshot {
            scene: self.scene,
            world: WorldState::capture(&self.world),
            state: self.state,
        })
    }

    /// # Errors
    /// [`BackendError::Snapshot`] when the snapshot was taken on a different scene or settings.
    fn restore(&mut self, snapshot: &RapierSnapshot) -> Result<(), BackendError> {
        if snapshot.scene != self.scene {
            return Err(BackendError::Snapshot {
                backend: NAME.into(),
                message: "the snapshot was taken on a backend with a different scene or settings"
                    .into(),
            });
        }
        snapshot.world.write_into(&mut self.world);
        self.state = snapshot.state;
        self.poisoned = None;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::env::Env;
    use rat_core::spec::{EnvSpec, Scene};

    fn whole_com(b: &RapierBackend) -> Vector3<f64> {
        let (mut m, mut c) = (0.0, Vector3::zeros());
        for i in 0..b.robot.bodies.len() {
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
