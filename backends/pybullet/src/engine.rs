//! PyBullet as an [`Engine`]: in this process, or one worker process per simulation.

use crate::{PyBulletBackend, PyBulletOptions, PyBulletWorker};
use rat_core::canonical::{BodySample, CanonicalBackend, CanonicalScene};
use rat_core::engine::{DynBackend, Engine, EngineId, erase};
use rat_core::error::BackendError;
use rat_core::scene::CompiledScene;
use std::sync::Arc;

/// Where PyBullet simulations run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Placement {
    /// In this process (PyBullet holds the GIL: one simulation steps at a time).
    #[default]
    InProcess,
    /// One worker process per simulation, so parallel simulations use parallel cores.
    Worker,
}

/// The PyBullet engine with its options.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PyBulletEngine {
    /// Solver, servo and contact options of every simulation.
    pub options: PyBulletOptions,
    /// Where simulations run.
    pub placement: Placement,
}

impl Engine for PyBulletEngine {
    type Backend = DynBackend;
    type Model = ();

    fn id(&self) -> EngineId {
        EngineId::Pybullet
    }

    fn compile(&self, _scene: &CompiledScene) -> Result<(), BackendError> {
        crate::python::ensure().map(|_| ())
    }

    fn instantiate(
        &self,
        scene: &CompiledScene,
        _model: &Arc<()>,
    ) -> Result<DynBackend, BackendError> {
        Ok(match self.placement {
            Placement::InProcess => erase(PyBulletBackend::with_options(scene, self.options)?),
            Placement::Worker => erase(PyBulletWorker::with_options(scene, self.options)?),
        })
    }

    fn simulate_canonical(
        &self,
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Option<Result<Vec<BodySample>, BackendError>> {
        Some(<PyBulletBackend as CanonicalBackend>::simulate(
            scene,
            gravity_mps2,
            timestep_s,
            duration_s,
        ))
    }
}
