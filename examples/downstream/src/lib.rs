//! A downstream crate of `rat-locomotion`, as another rat-robot project would write one: an engine
//! of its own ([`CountingEngine`], whose backend [`CountingBackend`] runs Rapier and counts the
//! physics steps it is asked for, the way a project wraps an engine to log or to perturb it),
//! registered in a [`Registry`] next to the built-in engines so that `rat_eval`'s evaluation and
//! reports run on it, and a function generic over [`PhysicsBackend`] ([`settle`]) that its unit
//! tests drive with the public `MockBackend`.
//!
//! Its tests (`tests/downstream.rs`) are the proof that the library can be used from outside:
//! the conformance kit on the engine, a mocked backend, and `evaluate` on the registered engine.
//!
//! ```
//! use rat_downstream_example::{CountingEngine, registry_with_counting};
//! use rat_locomotion::core::engine::EngineId;
//!
//! let engine = CountingEngine::default();
//! let registry = registry_with_counting(engine.clone()).unwrap();
//! assert!(registry.available().contains(&EngineId::Custom("counting-rapier")));
//! assert!(registry.available().contains(&EngineId::Rapier));
//! assert_eq!(engine.physics_steps(), 0);
//! ```
#![warn(missing_docs)]

use rat_locomotion::core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_locomotion::core::engine::{Engine, EngineId, Registry};
use rat_locomotion::core::error::{BackendError, RegistryError};
use rat_locomotion::core::leg::NUM_JOINTS;
use rat_locomotion::core::scene::CompiledScene;
use rat_locomotion::rapier::{RapierBackend, RapierModel, RapierSettings, RapierSnapshot};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// The engine id of [`CountingEngine`].
pub const COUNTING: EngineId = EngineId::Custom("counting-rapier");

/// Rapier with a shared count of the physics steps of every simulation it made.
#[derive(Debug, Clone, Default)]
pub struct CountingEngine {
    settings: RapierSettings,
    steps: Arc<AtomicU64>,
}

impl CountingEngine {
    /// Physics steps taken so far by all the simulations this engine (and its clones) made.
    pub fn physics_steps(&self) -> u64 {
        self.steps.load(Ordering::Relaxed)
    }
}

impl Engine for CountingEngine {
    type Backend = CountingBackend;
    type Model = RapierModel;

    fn id(&self) -> EngineId {
        COUNTING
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
    ) -> Result<CountingBackend, BackendError> {
        Ok(CountingBackend {
            inner: RapierBackend::from_model(model.clone()),
            steps: self.steps.clone(),
        })
    }
}

/// A Rapier simulation that counts its physics steps in its engine's counter.
pub struct CountingBackend {
    inner: RapierBackend,
    steps: Arc<AtomicU64>,
}

impl PhysicsBackend for CountingBackend {
    type Snapshot = RapierSnapshot;

    fn name(&self) -> &'static str {
        "counting-rapier"
    }

    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError> {
        self.inner.reset(initial)
    }

    fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]) {
        self.inner.set_joint_targets(targets)
    }

    fn step(&mut self) -> Result<(), BackendError> {
        self.steps.fetch_add(1, Ordering::Relaxed);
        self.inner.step()
    }

    fn raw_step(&mut self) -> Result<(), BackendError> {
        self.steps.fetch_add(1, Ordering::Relaxed);
        self.inner.raw_step()
    }

    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        self.inner.sensors()
    }

    fn snapshot(&mut self) -> Result<RapierSnapshot, BackendError> {
        self.inner.snapshot()
    }

    fn restore(&mut self, snapshot: &RapierSnapshot) -> Result<(), BackendError> {
        self.inner.restore(snapshot)
    }
}

/// The built-in engines of this build with `engine` registered next to them.
///
/// # Errors
/// [`RegistryError::Duplicate`] if the registry already has an engine with [`COUNTING`]'s id.
pub fn registry_with_counting(engine: CountingEngine) -> Result<Registry, RegistryError> {
    let mut registry = rat_locomotion::eval::registry::builtin();
    registry.register(Arc::new(engine))?;
    Ok(registry)
}

/// Holds `targets` for `steps` physics steps and returns the IMU's height at the end (m): the
/// kind of helper a project writes against the trait and unit-tests with a mock.
///
/// # Errors
/// The backend's error of the first failing step or sensor read.
pub fn settle<B: PhysicsBackend>(
    backend: &mut B,
    targets: &[f64; NUM_JOINTS],
    steps: usize,
) -> Result<f64, BackendError> {
    backend.set_joint_targets(targets);
    for _ in 0..steps {
        backend.step()?;
    }
    Ok(backend.sensors()?.imu_position_world.z)
}
