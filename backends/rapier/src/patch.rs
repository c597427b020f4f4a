//! Domain randomisation without a rebuild: a [`RapierModel`] of a sampled scene made from the
//! base scene's by writing what a sample changes (masses, inertias and centres of mass, frictions,
//! servo gains and torque limits) into a copy of its world. It covers the faithful twin's layout
//! too (its passive joints do not change with a sample; its tendon table is recomputed).
//!
//! The writes repeat what [`scene::build`] computes from those values, in the same order where
//! Rapier derives state from them, so the patched world is the freshly built world of the sampled
//! scene bit for bit (tested: the two worlds' bodies, colliders and multibody print identically,
//! and 200 physics steps of the trot give identical sensor frames). The trunk's Rapier frame sits
//! at its centre of mass, which moves (in its last bits) with the masses, so the trunk's pose, its
//! colliders' shapes and poses and its joints' anchors are rewritten too.

use crate::convert::{real, vector};
use crate::model::{RapierModel, build_err};
use crate::rapier::prelude::*;
use crate::scene::{self, RobotHandles, collider_of, frame_offset, joint_anchor};
use crate::servo::Servo;
use crate::settings::RapierSettings;
use crate::world::WorldState;
use rat_core::error::BackendError;
use rat_core::model::RobotModel;
use rat_core::nalgebra::Vector3;
use rat_core::scene::CompiledScene;
use rat_core::spec::TerrainSpec;

/// Whether `new` differs from `base` only in what a domain-randomisation sample changes.
fn same_structure(base: &RobotModel, new: &RobotModel) -> bool {
    let mut n = new.clone();
    for (nb, bb) in n.bodies.iter_mut().zip(&base.bodies) {
        nb.mass_kg = bb.mass_kg;
        nb.com = bb.com;
        nb.inertia = bb.inertia;
        for (ng, bg) in nb.geoms.iter_mut().zip(&bb.geoms) {
            ng.mass_kg = bg.mass_kg;
            ng.friction = bg.friction;
        }
    }
    for (nj, bj) in n.joints.iter_mut().zip(&base.joints) {
        nj.kp = bj.kp;
        nj.kd = bj.kd;
        nj.torque_limit = bj.torque_limit;
    }
    n == *base
}

/// Whether `new` differs from `base` only in its frictions.
fn same_terrain(base: &TerrainSpec, new: &TerrainSpec) -> bool {
    let mut n = new.clone();
    n.friction = base.friction;
    for (no, bo) in n.obstacles.iter_mut().zip(&base.obstacles) {
        no.friction = bo.friction;
    }
    n == *base
}

impl RapierModel {
    /// The model of `scene`, patched from this one, or `None` when `scene` differs from this
    /// model's scene in more than a randomisation sample changes (then it must be built).
    ///
    /// # Errors
    /// [`BackendError::Build`] when the patched mass properties do not check out (as a build).
    pub(crate) fn patched(
        &self,
        scene: &CompiledScene,
    ) -> Option<Result<RapierModel, BackendError>> {
        if !(same_structure(self.scene.model(), scene.model())
            && same_terrain(self.scene.terrain(), scene.terrain())
            && self.scene.robot().contact.model == scene.robot().contact.model)
        {
            return None;
        }
        let mut template = self.template.clone();
        let mut robot = self.robot.clone();
        Some(
            patch(
                &mut template,
                &mut robot,
                scene.model(),
                scene.terrain(),
                &self.settings,
            )
            .map_err(build_err)
            .map(|()| {
                RapierModel::assemble(
                    scene,
                    self.settings,
                    self.gravity,
                    self.params,
                    template,
                    robot,
                )
            }),
        )
    }
}

/// Writes the sample-dependent values of `model` and `terrain` into a world built from a model of
/// the same structure (see the module docs for the order).
fn patch(
    w: &mut WorldState,
    robot: &mut RobotHandles,
    model: &RobotModel,
    terrain: &TerrainSpec,
    s: &RapierSettings,
) -> Result<(), String> {
    // Frictions of the terrain.
    for (k, h) in robot.terrain_colliders.iter().enumerate() {
        let f = match k {
            0 => terrain.friction,
            _ => terrain.obstacles[k - 1].friction_or(terrain.friction),
        };
        w.colliders[*h].set_friction(real(f.sliding));
    }
    // Body poses (the trunk's frame is its centre of mass) and, as right after insertion, mass
    // properties made of the colliders alone: the multibody's forward kinematics reads them.
    let mut origin: Vec<Vector3<f64>> = Vec::with_capacity(model.bodies.len());
    for (i, b) in model.bodies.iter().enumerate() {
        let o = match b.parent {
            Some(p) => origin[p] + b.position_in_parent,
            None => Vector3::zeros(),
        };
        origin.push(o);
        let rb = &mut w.bodies[robot.bodies[i]];
        rb.set_translation(vector(&(o + frame_offset(model, i))), false);
        rb.set_additional_mass_properties(MassProperties::default(), false);
    }
    for &(b, g, h) in &robot.geom_colliders {
        let geom = &model.bodies[b].geoms[g];
        let built = collider_of(geom, &frame_offset(model, b));
        let parent = *w.bodies[robot.bodies[b]].position();
        let co = &mut w.colliders[h];
        co.set_shape(built.shape);
        co.set_position_wrt_parent(built.position);
        co.set_position(parent * built.position);
        co.set_friction(real(geom.friction.sliding));
    }
    for h in &robot.bodies {
        w.bodies[*h].recompute_mass_properties_from_colliders(&w.colliders);
    }
    // Joint anchors, motors and the servo table.
    let h = model.timestep_s / s.substeps as f64;
    let mb = w
        .multibody_joints
        .get_multibody_mut(robot.multibody)
        .ok_or("missing multibody")?;
    for (j, slot) in robot.joints.iter_mut().enumerate() {
        let servo = Servo::of(&model.joints[j]);
        let motor_damping = servo.motor_damping(s.servo_law, h);
        let link = mb.link_mut(slot.link).ok_or("missing multibody link")?;
        link.joint
            .data
            .set_local_anchor1(vector(&joint_anchor(model, j)))
            .set_motor_position(JointAxis::AngX, 0.0, real(servo.kp), real(motor_damping))
            .set_motor_max_force(JointAxis::AngX, real(servo.torque_limit));
        slot.servo = servo;
        slot.motor_damping = motor_damping;
    }
    mb.forward_kinematics(&w.bodies, true);
    // The model's mass properties, as the build sets and checks them.
    for (i, h) in robot.bodies.iter().enumerate() {
        w.bodies[*h].set_additional_mass_properties(scene::mass_properties(model, i), false);
    }
    scene::check_mass_properties(&mut w.bodies, &w.colliders, model, &robot.bodies)?;
    robot.trunk_com = model.bodies[0].com;
    // The faithful twin's tendon penalties use the links' inertias (the passive joints do not
    // change with a sample: a scene that changes them is built).
    robot.tendons = crate::faithful::tendon_slots(model);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RapierBackend, RapierEngine};
    use rat_core::backend::{PhysicsBackend, SensorFrame};
    use rat_core::engine::Engine;
    use rat_core::env::Env;
    use rat_core::randomization::{DomainRandomization, Range};
    use rat_core::spec::ImuNoiseSpec;
    use std::sync::Arc;

    fn randomization() -> DomainRandomization {
        DomainRandomization {
            mass_scale: Range::new(0.85, 1.15),
            friction_scale: Range::new(0.6, 1.3),
            kp_scale: Range::new(0.7, 1.3),
            torque_limit_scale: Range::new(0.8, 1.2),
            ..DomainRandomization::default()
        }
    }

    /// 200 physics steps of the trot from the standing pose.
    fn trot(model: Arc<RapierModel>) -> Vec<SensorFrame> {
        let scene = model.scene().clone();
        let env = Env::new(RapierBackend::from_model(model), &scene);
        let init = env.initial_state(0);
        let mapper = env.mapper().clone();
        let mut b = env.into_backend();
        b.reset(&init).unwrap();
        (0..200)
            .map(|k| {
                b.set_joint_targets(&mapper.map(k, [1.0; 4]).unwrap().targets);
                b.step().unwrap();
                b.sensors().unwrap()
            })
            .collect()
    }

    #[test]
    fn a_patched_model_is_the_freshly_built_one_bit_for_bit() {
        let engine = RapierEngine::default();
        for (terrain, base) in [
            ("flat", CompiledScene::shipped("flat").unwrap()),
            ("planks", CompiledScene::shipped("planks").unwrap()),
            ("faithful flat", CompiledScene::faithful("flat").unwrap()),
        ] {
            let model = Arc::new(engine.compile(&base).unwrap());
            for seed in 0..4 {
                let (sample, _) = randomization()
                    .sample(base.scene(), ImuNoiseSpec::default(), seed)
                    .unwrap();
                let sample = CompiledScene::new(sample, base.env().clone()).unwrap();
                assert_ne!(sample.model(), base.model());
                let fresh = engine.compile(&sample).unwrap();
                assert_ne!(fresh.template.debug_text(), model.template.debug_text());
                let patched = model
                    .patched(&sample)
                    .expect("a sample is patchable")
                    .unwrap();
                assert_eq!(
                    patched.template.debug_text(),
                    fresh.template.debug_text(),
                    "{terrain}, seed {seed}"
                );
                assert_eq!(patched.robot, fresh.robot);
                assert_eq!(patched.fingerprint, fresh.fingerprint);
                assert_eq!(patched.imu_from_com, fresh.imu_from_com);
                let (a, b) = (trot(Arc::new(patched)), trot(Arc::new(fresh)));
                assert_eq!(a, b, "{terrain}, seed {seed}");
            }
        }
    }

    #[test]
    fn other_changes_are_built() {
        let engine = RapierEngine::default();
        let base = CompiledScene::shipped("flat").unwrap();
        let model = Arc::new(engine.compile(&base).unwrap());
        let mut robot = base.robot().clone();
        robot.legs.front.link_radius_m *= 1.01;
        let longer = base.with_robot(robot).unwrap();
        assert!(model.patched(&longer).is_none());
        let planks = base
            .with_terrain(TerrainSpec::named("planks").unwrap())
            .unwrap();
        assert!(model.patched(&planks).is_none());
        let rebuilt = engine.recompile(&model, &planks).unwrap();
        assert_eq!(
            rebuilt.template.debug_text(),
            engine.compile(&planks).unwrap().template.debug_text()
        );
    }
}
