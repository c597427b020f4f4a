//! PyBullet as an [`Engine`]: a scene compiles into a [`PyBulletModel`] (URDF text, terrain
//! primitives, friction values, joint order, servo table), which every simulation builds in its
//! own pybullet client, in this process or in a worker process that receives the model over its
//! pipe.

use crate::{PyBulletBackend, PyBulletModel, PyBulletOptions, PyBulletWorker};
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
    type Model = PyBulletModel;

    fn id(&self) -> EngineId {
        EngineId::Pybullet
    }

    /// Compiles in Rust (no pybullet call); in this process's placement, also checks that Python
    /// and pybullet are there.
    ///
    /// # Errors
    /// As [`PyBulletModel::compile`]; [`BackendError::MissingDependency`] /
    /// [`BackendError::VersionMismatch`] in process without the venv or pybullet 3.2.7.
    fn compile(&self, scene: &CompiledScene) -> Result<PyBulletModel, BackendError> {
        if self.placement == Placement::InProcess {
            crate::python::ensure()?;
        }
        PyBulletModel::compile(scene, self.options)
    }

    /// # Errors
    /// As [`PyBulletBackend::from_model`] and [`PyBulletWorker::from_model`].
    fn instantiate(
        &self,
        _scene: &CompiledScene,
        model: &Arc<PyBulletModel>,
    ) -> Result<DynBackend, BackendError> {
        Ok(match self.placement {
            Placement::InProcess => erase(PyBulletBackend::from_model(model.clone())?),
            Placement::Worker => erase(PyBulletWorker::from_model(model)?),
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
