//! [`RapierModel`]: a scene compiled once into a Rapier world template.

use crate::NAME;
use crate::rapier::prelude::*;
use crate::scene::{self, RobotHandles};
use crate::settings::RapierSettings;
use crate::world::WorldState;
use rat_core::error::BackendError;
use rat_core::nalgebra::Vector3;
use rat_core::scene::CompiledScene;
use std::hash::{Hash, Hasher};

/// A scene compiled into Rapier: the built world (bodies with the model's masses and inertias,
/// colliders with their frictions, the multibody with its joints, limits, motors, damping and
/// armature) before its first step, with the servo table and every handle the backend needs.
///
/// Building it is the expensive part ([`new`](Self::new)); a simulation clones its world
/// ([`RapierBackend::from_model`](crate::RapierBackend::from_model)), and every
/// [`reset`](rat_core::backend::PhysicsBackend::reset) copies it back. Share it in an
/// [`Arc`](std::sync::Arc) between the simulations of one scene.
///
/// ```
/// use rat_core::scene::CompiledScene;
/// use rat_rapier::{RapierBackend, RapierModel, RapierSettings};
/// use std::sync::Arc;
/// let scene = CompiledScene::shipped("flat").unwrap();
/// let model = Arc::new(RapierModel::new(&scene, RapierSettings::default()).unwrap());
/// let backends: Vec<_> = (0..3).map(|_| RapierBackend::from_model(model.clone())).collect();
/// assert_eq!(backends.len(), 3);
/// ```
pub struct RapierModel {
    pub(crate) scene: CompiledScene,
    pub(crate) settings: RapierSettings,
    pub(crate) gravity: Vector,
    pub(crate) params: IntegrationParameters,
    pub(crate) template: WorldState,
    pub(crate) robot: RobotHandles,
    pub(crate) joint_names: Vec<String>,
    /// IMU site relative to the trunk's centre of mass, in the trunk frame (m).
    pub(crate) imu_from_com: Vector3<f64>,
    /// Physics timestep (s): the scene's.
    pub(crate) dt: f64,
    /// Substep length (s).
    pub(crate) h: f64,
    pub(crate) fingerprint: u64,
}

impl std::fmt::Debug for RapierModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierModel")
            .field("robot", &self.scene.model().name)
            .field("terrain", &self.scene.terrain().name)
            .field("bodies", &self.template.bodies.len())
            .field("colliders", &self.template.colliders.len())
            .field("fingerprint", &format_args!("{:016x}", self.fingerprint))
            .finish_non_exhaustive()
    }
}

fn fingerprint(scene: &CompiledScene, settings: &RapierSettings) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    format!("{:?}{settings:?}", scene.scene()).hash(&mut h);
    h.finish()
}

impl RapierModel {
    /// Builds the world of `scene` with `settings`: the robot at rest with zero joint angles and
    /// the trunk frame at the origin (every simulation is reset to a real initial state before it
    /// steps).
    ///
    /// # Errors
    /// [`BackendError::Invalid`] naming a setting out of its range;
    /// [`BackendError::Build`] when Rapier refuses the model (a joint that would close a loop, mass properties it cannot
    /// represent).
    pub fn new(
        scene: &CompiledScene,
        settings: RapierSettings,
    ) -> Result<RapierModel, BackendError> {
        settings.validate()?;
        let (world, robot) = scene::build(
            scene.model(),
            scene.terrain(),
            scene.robot().contact.model,
            &settings,
        )
        .map_err(build_err)?;
        Ok(RapierModel::assemble(
            scene,
            settings,
            world.gravity,
            world.integration_parameters,
            WorldState::capture(&world),
            robot,
        ))
    }

    pub(crate) fn assemble(
        scene: &CompiledScene,
        settings: RapierSettings,
        gravity: Vector,
        params: IntegrationParameters,
        template: WorldState,
        robot: RobotHandles,
    ) -> RapierModel {
        let model = scene.model();
        RapierModel {
            imu_from_com: model.imu_position - robot.trunk_com,
            joint_names: model.joints.iter().map(|j| j.name.clone()).collect(),
            dt: scene.timestep_s(),
            h: scene.timestep_s() / settings.substeps as f64,
            fingerprint: fingerprint(scene, &settings),
            scene: scene.clone(),
            settings,
            gravity,
            params,
            template,
            robot,
        }
    }

    /// The scene this model was compiled from.
    pub fn scene(&self) -> &CompiledScene {
        &self.scene
    }

    /// The solver settings.
    pub fn settings(&self) -> &RapierSettings {
        &self.settings
    }

    /// A hash of the scene and settings: snapshots only restore into simulations of the same one.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// A new world holding a copy of the template.
    pub(crate) fn world(&self) -> PhysicsWorld {
        let mut world = PhysicsWorld::new();
        world.gravity = self.gravity;
        world.integration_parameters = self.params;
        self.template.write_into(&mut world);
        world
    }
}

pub(crate) fn build_err(message: String) -> BackendError {
    BackendError::Build {
        backend: NAME.into(),
        message,
    }
}
