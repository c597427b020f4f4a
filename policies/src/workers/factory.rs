//! How the workers build their environments: the only code that calls the backend factory.
//!
//! A pool gets the user's factory (`Fn(&CompiledScene) -> Result<B, BackendError>`, as
//! [`Trainer::new`](crate::trainer::Trainer::new) takes it) once, as an [`EnvBuilder`]; every
//! worker builds its first env with [`EnvBuilder::build`] and, under domain randomisation, the env
//! of every new episode with [`EnvBuilder::randomized`]. Replacing the factory by another way of
//! making engines changes this file and the two constructors of the trainer, nothing else.

use crate::error::{CheckpointError, TrainError};
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::error::BackendError;
use rat_core::randomization::DomainRandomization;
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Scene};
use std::sync::Arc;

/// A backend factory behind a trait object.
pub(crate) type DynFactory<B> = dyn Fn(&CompiledScene) -> Result<B, BackendError> + Send + Sync;

/// Salt of the randomisation seed, so the sampled dynamics are independent of the reset noise
/// drawn from the same episode seed.
const RANDOMIZATION_SALT: u64 = 0x5EED_D0A1_2A4D_0415;

/// The backend factory, the env spec and the domain randomisation every environment of a pool is
/// built with.
pub(crate) struct EnvBuilder<B> {
    factory: Arc<DynFactory<B>>,
    spec: EnvSpec,
    randomization: DomainRandomization,
}

impl<B: PhysicsBackend> EnvBuilder<B> {
    /// A builder of envs of `spec` on the backends `factory` makes, with `randomization` (the
    /// identity for none).
    ///
    /// # Errors
    /// [`TrainError::Spec`] for invalid randomisation ranges.
    pub(crate) fn new(
        factory: Arc<DynFactory<B>>,
        spec: EnvSpec,
        randomization: DomainRandomization,
    ) -> Result<EnvBuilder<B>, TrainError> {
        randomization.validate()?;
        Ok(EnvBuilder {
            factory,
            spec,
            randomization,
        })
    }

    /// Environment `env`'s env on `scene`. With `expected_backend`, a backend of another name is
    /// refused before the env is built.
    ///
    /// # Errors
    /// [`TrainError::Backend`] if the factory fails, [`CheckpointError::Mismatch`] for an
    /// unexpected backend, [`TrainError::Spec`] if the env cannot be built.
    pub(crate) fn build(
        &self,
        env: usize,
        scene: &Scene,
        expected_backend: Option<&str>,
    ) -> Result<Env<B>, TrainError> {
        let scene = CompiledScene::new(scene.clone(), self.spec.clone())?;
        let backend =
            (self.factory)(&scene).map_err(|source| TrainError::Backend { env, source })?;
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
    /// on a fresh backend. `None` without randomisation (the env is kept across episodes).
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
        let mut e = self.build(env, &scene, None)?;
        e.set_imu_noise(imu)?;
        Ok(Some(e))
    }
}
