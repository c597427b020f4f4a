//! MuJoCo as an [`Engine`]: a scene compiles into one shared [`MujocoModel`]; each simulation is
//! one `mjData` of it.
//!
//! # Domain randomisation compiles the sample
//! [`Engine::recompile`] keeps its default, a full compile of the sampled scene: patching a copy of
//! the base `mjModel` is not bit-identical to compiling the sample. Measured (flat, three samples
//! of `models/randomization.toml`): writing `body_mass`, `body_ipos`, `body_inertia` and
//! `body_iquat` (from `mju_eig3` of the full inertia), `geom_friction`, the actuators' `gainprm`,
//! `biasprm` and `forcerange`, then `mj_setConst` and the two statistics it leaves alone
//! (`stat.meanmass`, `stat.meaninertia`, which then match exactly) leaves 30 numbers (95 of 36355
//! bytes of the model buffer) different: MuJoCo's compiler turns `fullinertia` into `body_iquat`
//! differently from `mju_eig3` (up to 6.7e-16 on one thigh's quaternion; the eigenvalues match),
//! which moves `dof_M0`, `body_invweight0` and `dof_invweight0` by about 4e-15 (relative). The
//! trot's sensor frames then part within the first 40 physics steps (at steps 0, 4 and 39 for the
//! three samples; over 200 steps joint angles differ by up to 2.2e-13 rad, the IMU position by
//! 3e-15 m). A compile costs about 3 ms per randomised episode
//! (`cargo bench -p rat-mujoco --bench step -- engine`: compile 3.2-3.7 ms, instantiate 52 µs).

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
