//! [`PhysicsBackend`] for [`RapierBackend`].

use super::{RapierBackend, RapierSnapshot, StepState};
use crate::NAME;
use crate::convert::{f, real, rotation, unit_quaternion, vector, vector3};
use crate::rapier::prelude::*;
use crate::world::WorldState;
use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::error::BackendError;
use rat_core::leg::NUM_JOINTS;
use rat_core::model::RobotModel;
use rat_core::nalgebra::{Isometry3, Translation3, Vector3};

impl PhysicsBackend for RapierBackend {
    type Snapshot = RapierSnapshot;

    fn name(&self) -> &'static str {
        NAME
    }

    /// # Errors
    /// [`BackendError::Engine`] for a non-finite value or a joint angle outside its range.
    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError> {
        self.check_initial(initial)?;
        self.model.template.write_into(&mut self.world);
        self.poisoned = None;
        let rot = initial.body_orientation;
        let com = initial.body_position_m + rot * self.model.robot.trunk_com;
        let trunk = self.model.robot.trunk;
        self.world.bodies[trunk].set_position(Pose::from_parts(vector(&com), rotation(&rot)), true);
        let mut disp = vec![real(0.0); self.model.robot.ndofs];
        for (j, slot) in self.model.robot.joints.iter().enumerate() {
            disp[slot.dof] = real(initial.joint_angles[j]);
        }
        // The faithful twin's passive joints start at their `start_rad`, as in MuJoCo.
        for slot in &self.model.robot.passive {
            disp[slot.dof] = real(slot.start);
        }
        let bodies = &mut self.world.bodies;
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.model.robot.multibody)
            .expect("the robot's multibody exists for the lifetime of the world");
        mb.apply_displacements(&disp);
        mb.forward_kinematics(bodies, true);
        mb.update_rigid_bodies(bodies, true);
        self.state = StepState::new();
        for (j, slot) in self.model.robot.joints.iter().enumerate() {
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
            self.state.targets[j] = self.model.robot.joints[j].servo.clamp_target(t);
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
        let pose = self.world.bodies[self.model.robot.trunk].position();
        let orientation = unit_quaternion(pose.rotation);
        let inv = orientation.inverse();
        let com = vector3(pose.translation);
        let (v_com, w) = self.trunk_velocity();
        let gyro = inv * w;
        let r = self.model.imu_from_com;
        let mut frame = SensorFrame {
            sim_time_s: self.state.steps as f64 * self.model.dt,
            imu_velocity_body: inv * v_com + gyro.cross(&r),
            imu_gyro_body: gyro,
            orientation,
            imu_position_world: com + orientation * r,
            foot_contacts: None,
            ..SensorFrame::default()
        };
        let law = self.model.settings.servo_law;
        for (j, slot) in self.model.robot.joints.iter().enumerate() {
            frame.joint_positions[j] = Self::joint_angle(mb, slot);
            frame.joint_velocities[j] = f(v[slot.dof]);
            if self.state.stepped {
                frame.joint_torques[j] = slot.servo.torque(
                    law,
                    self.model.h,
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
            fingerprint: self.model.fingerprint,
            world: WorldState::capture(&self.world),
            state: self.state,
        })
    }

    /// # Errors
    /// [`BackendError::Snapshot`] when the snapshot was taken on a different scene or settings.
    fn restore(&mut self, snapshot: &RapierSnapshot) -> Result<(), BackendError> {
        if snapshot.fingerprint != self.model.fingerprint {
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

    /// The Rapier bodies' poses, moved from their Rapier frames to the model's body frames (the
    /// trunk's Rapier frame sits at its centre of mass). Never fails; reads only. `model` must be
    /// the robot this backend was built from (its body count is this world's).
    fn body_poses(
        &mut self,
        _model: &RobotModel,
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), BackendError> {
        out.clear();
        for (i, h) in self.model.robot.bodies.iter().enumerate() {
            let pose = self.world.bodies[*h].position();
            let rot = unit_quaternion(pose.rotation);
            let offset = if i == 0 {
                self.model.robot.trunk_com
            } else {
                Vector3::zeros()
            };
            let origin = vector3(pose.translation) - rot * offset;
            out.push(Isometry3::from_parts(Translation3::from(origin), rot));
        }
        Ok(())
    }

    /// The touching points (signed distance at most zero) of every robot-terrain contact
    /// manifold, on the robot's collider, in the world. Never fails; reads only.
    fn contact_points(&mut self, out: &mut Vec<Vector3<f64>>) -> Result<bool, BackendError> {
        out.clear();
        for pair in self.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (robot, on_first) = if self.is_terrain_collider(pair.collider1) {
                (pair.collider2, false)
            } else if self.is_terrain_collider(pair.collider2) {
                (pair.collider1, true)
            } else {
                continue;
            };
            let Some(collider) = self.world.colliders.get(robot) else {
                continue;
            };
            let pose = collider.position();
            for m in pair.manifolds() {
                for p in &m.points {
                    if f(p.dist) > 0.0 {
                        continue;
                    }
                    let local = if on_first { p.local_p1 } else { p.local_p2 };
                    out.push(vector3(pose.transform_point(local)));
                }
            }
        }
        Ok(true)
    }
}
