//! Rapier as an [`Engine`].

use crate::{RapierBackend, RapierSettings};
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
/// let mut env = compiled.env().unwrap();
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
    type Model = ();

    fn id(&self) -> EngineId {
        EngineId::Rapier
    }

    fn compile(&self, _scene: &CompiledScene) -> Result<(), BackendError> {
        self.settings.validate()
    }

    fn instantiate(
        &self,
        scene: &CompiledScene,
        _model: &Arc<()>,
    ) -> Result<RapierBackend, BackendError> {
        RapierBackend::with_settings(scene, self.settings)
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
