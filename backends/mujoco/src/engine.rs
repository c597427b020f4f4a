//! MuJoCo as an [`Engine`]: a scene compiles into one shared [`MujocoModel`]; each simulation is
//! one `mjData` of it.

use crate::{MujocoBackend, MujocoModel};
use rat_core::canonical::{BodySample, CanonicalBackend, CanonicalScene};
use rat_core::engine::{Engine, EngineId};
use rat_core::error::BackendError;
use rat_core::scene::CompiledScene;
use std::sync::Arc;

/// The MuJoCo engine (stateless: every setting comes from the scene).
///
/// ```
/// use rat_core::engine::Compiled;
/// use rat_core::scene::CompiledScene;
/// use std::sync::Arc;
/// let scene = CompiledScene::shipped("flat").unwrap();
/// let compiled = Compiled::new(Arc::new(rat_mujoco::MujocoEngine), &scene).unwrap();
/// let mut env = compiled.env().unwrap(); // one mjData; the model is compiled once
/// env.reset(0).unwrap();
/// assert!(!env.step(&[1.0; 4]).unwrap().terminated);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MujocoEngine;

impl Engine for MujocoEngine {
    type Backend = MujocoBackend;
    type Model = MujocoModel;

    fn id(&self) -> EngineId {
        EngineId::Mujoco
    }

    fn compile(&self, scene: &CompiledScene) -> Result<MujocoModel, BackendError> {
        MujocoModel::new(scene)
    }

    fn instantiate(
        &self,
        _scene: &CompiledScene,
        model: &Arc<MujocoModel>,
    ) -> Result<MujocoBackend, BackendError> {
        MujocoBackend::from_model(model.clone())
    }

    fn simulate_canonical(
        &self,
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Option<Result<Vec<BodySample>, BackendError>> {
        Some(<MujocoBackend as CanonicalBackend>::simulate(
            scene,
            gravity_mps2,
            timestep_s,
            duration_s,
        ))
    }
}
