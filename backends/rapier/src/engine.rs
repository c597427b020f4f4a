//! Rapier as an [`Engine`]: a scene compiles into a [`RapierModel`] (the built world), each
//! simulation is a copy of its world, and a domain-randomisation sample patches a copy of the
//! base model instead of building the world again.

use crate::{RapierBackend, RapierModel, RapierSettings};
use rat_core::canonical::{BodySample, CanonicalBackend, CanonicalScene};
use rat_core::engine::{Engine, EngineId};
use rat_core::error::BackendError;
use rat_core::scene::CompiledScene;
use std::sync::Arc;

/// The Rapier engine with its solver settings.
///
/// ```
/// use rat_core::engine::Compiled;
/// use rat_core::scene::CompiledScene;
/// use std::sync::Arc;
/// let scene = CompiledScene::shipped("flat").unwrap();
/// let compiled = Compiled::new(Arc::new(rat_rapier::RapierEngine::default()), &scene).unwrap();
/// let mut env = compiled.env().unwrap(); // a copy of the compiled world
/// env.reset(0).unwrap();
/// assert!(!env.step(&[1.0; 4]).unwrap().terminated);
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RapierEngine {
    /// Solver settings of every simulation.
    pub settings: RapierSettings,
}

impl Engine for RapierEngine {
    type Backend = RapierBackend;
    type Model = RapierModel;

    fn id(&self) -> EngineId {
        EngineId::Rapier
    }

    /// # Errors
    /// As [`RapierModel::new`].
    fn compile(&self, scene: &CompiledScene) -> Result<RapierModel, BackendError> {
        RapierModel::new(scene, self.settings)
    }

    /// Never fails: a copy of the model's world.
    fn instantiate(
        &self,
        _scene: &CompiledScene,
        model: &Arc<RapierModel>,
    ) -> Result<RapierBackend, BackendError> {
        Ok(RapierBackend::from_model(model.clone()))
    }

    /// Patches a copy of `base` when `scene` differs from its scene only in masses, inertias,
    /// centres of mass, frictions, servo gains and torque limits (the patched world equals the
    /// freshly built one bit for bit); otherwise builds `scene`.
    ///
    /// # Errors
    /// As [`compile`](Self::compile).
    fn recompile(
        &self,
        base: &Arc<RapierModel>,
        scene: &CompiledScene,
    ) -> Result<RapierModel, BackendError> {
        match (base.settings == self.settings)
            .then(|| base.patched(scene))
            .flatten()
        {
            Some(patched) => patched,
            None => self.compile(scene),
        }
    }

    fn simulate_canonical(
        &self,
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Option<Result<Vec<BodySample>, BackendError>> {
        Some(<RapierBackend as CanonicalBackend>::simulate(
            scene,
            gravity_mps2,
            timestep_s,
            duration_s,
        ))
    }
}
