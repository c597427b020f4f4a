//! How the workers build their environments: the only code that makes backends.
//!
//! A pool gets the user's engine (an [`Engine`], as [`Trainer::new`](crate::trainer::Trainer::new)
//! takes it) once, as an [`EnvBuilder`], which compiles the run's scene into the engine's model
//! ([`Compiled::new`]) before any worker starts. Every worker instantiates its first env from that
//! model with [`EnvBuilder::build`] and, under domain randomisation, the env of every new episode
//! with [`EnvBuilder::randomized`]: the sampled scene's model comes from
//! [`Compiled::randomized`], which lets the engine patch the base model instead of compiling the
//! sample. Replacing the engine API changes this file and the two constructors of the trainer,
//! nothing else.

use crate::error::{CheckpointError, TrainError};
use rat_core::backend::PhysicsBackend;
use rat_core::engine::{Compiled, Engine};
use rat_core::env::Env;
use rat_core::error::BackendError;
use rat_core::randomization::DomainRandomization;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use std::sync::Arc;

/// Salt of the randomisation seed, so the sampled dynamics are independent of the reset noise
/// drawn from the same episode seed.
const RANDOMIZATION_SALT: u64 = 0x5EED_D0A1_2A4D_0415;

/// A compiled scene of some engine whose backends are `B`s (a [`Compiled`] behind a trait object,
/// so that the pool is generic over the backend only).
trait Instances<B>: Send + Sync {
    /// The compiled scene.
    fn scene(&self) -> &CompiledScene;
    /// A new simulation of the compiled scene.
    fn backend(&self) -> Result<B, BackendError>;
    /// A new simulation of `scene`, a variant of the compiled scene, through
    /// [`Engine::recompile`].
    fn variant(&self, scene: &CompiledScene) -> Result<B, BackendError>;
}

impl<E: Engine> Instances<E::Backend> for Compiled<E> {
    fn scene(&self) -> &CompiledScene {
        Compiled::scene(self)
    }
    fn backend(&self) -> Result<E::Backend, BackendError> {
        Compiled::backend(self)
    }
    fn variant(&self, scene: &CompiledScene) -> Result<E::Backend, BackendError> {
        self.randomized(scene)?.backend()
    }
}

/// The compiled scene, the env spec and the domain randomisation every environment of a pool is
/// built with.
pub(crate) struct EnvBuilder<B> {
    compiled: Arc<dyn Instances<B>>,
    spec: EnvSpec,
    randomization: DomainRandomization,
}

impl<B: PhysicsBackend> EnvBuilder<B> {
    /// A builder of envs of `spec` on `scene`, compiled once by `engine`, with `randomization`
    /// (the identity for none).
    ///
    /// # Errors
    /// [`TrainError::Spec`] for invalid randomisation ranges or an invalid scene;
    /// [`TrainError::Backend`] (as environment 0's) when the engine cannot compile the scene.
    pub(crate) fn new<E: Engine<Backend = B>>(
        engine: Arc<E>,
        scene: &Scene,
        spec: EnvSpec,
        randomization: DomainRandomization,
    ) -> Result<EnvBuilder<B>, TrainError> {
        randomization.validate()?;
        let scene = CompiledScene::new(scene.clone(), spec.clone())?;
        let compiled = Compiled::new(engine, &scene)
            .map_err(|source| TrainError::Backend { env: 0, source })?;
        Ok(EnvBuilder {
            compiled: Arc::new(compiled),
            spec,
            randomization,
        })
    }

    /// Environment `env`'s env on `scene` (the compiled scene's, in a pool; another scene is
    /// compiled as a variant of it). With `expected_backend`, a backend of another name is refused
    /// before the env is built.
    ///
    /// # Errors
    /// [`TrainError::Backend`] if the engine fails, [`CheckpointError::Mismatch`] for an
    /// unexpected backend, [`TrainError::Spec`] if the env cannot be built.
    pub(crate) fn build(
        &self,
        env: usize,
        scene: &Scene,
        expected_backend: Option<&str>,
    ) -> Result<Env<B>, TrainError> {
        let backend_err = |source| TrainError::Backend { env, source };
        let (backend, scene) = if scene == self.compiled.scene().scene() {
            let base = self.compiled.scene().clone();
            (self.compiled.backend().map_err(backend_err)?, base)
        } else {
            let scene = CompiledScene::new(scene.clone(), self.spec.clone())?;
            (self.compiled.variant(&scene).map_err(backend_err)?, scene)
        };
        if let Some(expected) = expected_backend.filter(|e| backend.name() != *e) {
            return Err(TrainError::Checkpoint(CheckpointError::Mismatch {
                field: "backend".into(),
                checkpoint: expected.to_string(),
                requested: backend.name().into(),
            }));
        }
        Ok(Env::new(backend, &scene))
    }

    /// Under domain randomisation, environment `env`'s env for the episode of reset seed
    /// `episode_seed`: a scene and IMU noise sampled around `base` (with the salted episode seed)
    /// on a new backend of the sample's model ([`Compiled::randomized`]). `None` without
    /// randomisation (the env is kept across episodes).
    ///
    /// # Errors
    /// As [`build`](Self::build); [`TrainError::Spec`] if a sampled scene is invalid.
    pub(crate) fn randomized(
        &self,
        env: usize,
        base: &Scene,
        episode_seed: u64,
    ) -> Result<Option<Env<B>>, TrainError> {
        if self.randomization.is_identity() {
            return Ok(None);
        }
        let (scene, imu) = self.randomization.sample(
            base,
            self.spec.episode.imu,
            episode_seed ^ RANDOMIZATION_SALT,
        )?;
        let scene = CompiledScene::new(scene, self.spec.clone())?;
        let backend = self
            .compiled
            .variant(&scene)
            .map_err(|source| TrainError::Backend { env, source })?;
        let mut e = Env::new(backend, &scene);
        e.set_imu_noise(imu)?;
        Ok(Some(e))
    }
}
