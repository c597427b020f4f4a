//! A scene compiled and validated once: robot model, terrain, env spec and time cluster.
//!
//! Every engine and every [`Env`](crate::env::Env) is built from a [`CompiledScene`]; nothing
//! downstream parses, validates or compiles a spec again. The physics timestep has one source:
//! the robot spec, through [`CompiledScene::timestep_s`]. The scene is shared behind an [`Arc`],
//! so cloning it is cheap (a worker thread, an evaluation job and a backend can each hold one).
//!
//! ```
//! use rat_core::scene::CompiledScene;
//! let scene = CompiledScene::shipped("planks").unwrap();
//! assert_eq!(scene.terrain().name, "planks");
//! assert_eq!(scene.cluster().n_step(), 47);
//! assert_eq!(scene.timestep_s(), 0.002);
//! assert!((scene.model().total_mass_kg() - 0.338).abs() < 1e-12);
//! ```

use crate::cluster::TimeCluster;
use crate::error::SpecError;
use crate::leg::NUM_JOINTS;
use crate::mapping::ActionMapper;
use crate::model::RobotModel;
use crate::spec::{EnvSpec, RobotSpec, Scene, TerrainSpec};
use std::sync::Arc;

#[derive(Debug)]
struct Inner {
    scene: Scene,
    env: EnvSpec,
    model: RobotModel,
    mapper: ActionMapper,
    stand: [f64; NUM_JOINTS],
}

/// A robot on a terrain with an env spec, validated and compiled once (see the module docs).
#[derive(Debug, Clone)]
pub struct CompiledScene {
    inner: Arc<Inner>,
}

impl PartialEq for CompiledScene {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.inner, &other.inner)
            || (self.inner.scene == other.inner.scene && self.inner.env == other.inner.env)
    }
}

impl CompiledScene {
    /// Validates and compiles `scene` with `env`.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] naming the first offending field of the robot, terrain or env spec,
    /// or a gait that gives no whole time cluster, or a foot curve out of reach.
    pub fn new(scene: Scene, env: EnvSpec) -> Result<CompiledScene, SpecError> {
        env.validate()?;
        scene.terrain.validate()?;
        crate::limits::check_episode_cost(&scene.robot, &env)?;
        let model = RobotModel::compile(&scene.robot)?;
        let mapper = ActionMapper::new(&scene.robot, &env)?;
        let mut stand = mapper
            .stand()
            .map_err(|e| SpecError::invalid("env", "curves", "centre", e.to_string()))?
            .targets;
        if let Some(f) = &scene.robot.faithful {
            // The faithful twin stands on the authors' stand command (motor angles).
            for leg in crate::leg::Leg::ALL {
                let c = match leg.kind() {
                    crate::leg::LegKind::Front => f.front.stand_command_rad,
                    crate::leg::LegKind::Hind => f.hind.stand_command_rad,
                };
                stand[2 * leg.index()] = c[0];
                stand[2 * leg.index() + 1] = c[1];
            }
        }
        Ok(CompiledScene {
            inner: Arc::new(Inner {
                scene,
                env,
                model,
                mapper,
                stand,
            }),
        })
    }

    /// The faithful twin (`models/robot/rat-faithful.toml`, `models/env-faithful.toml`) on the
    /// named shipped terrain.
    ///
    /// # Errors
    /// [`SpecError::UnknownTerrain`] for a terrain that is not shipped.
    pub fn faithful(terrain: &str) -> Result<CompiledScene, SpecError> {
        CompiledScene::new(
            Scene {
                robot: RobotSpec::faithful(),
                terrain: TerrainSpec::named(terrain)?,
            },
            EnvSpec::faithful(),
        )
    }

    /// The shipped robot and env on the named shipped terrain.
    ///
    /// # Errors
    /// [`SpecError::UnknownTerrain`] when `terrain` is not one of [`TerrainSpec::NAMES`].
    pub fn shipped(terrain: &str) -> Result<CompiledScene, SpecError> {
        CompiledScene::new(Scene::shipped(terrain)?, EnvSpec::shipped())
    }

    /// The same terrain and env with another robot (a domain-randomisation sample, a variant).
    ///
    /// # Errors
    /// As [`new`](Self::new) for the new robot.
    pub fn with_robot(&self, robot: RobotSpec) -> Result<CompiledScene, SpecError> {
        CompiledScene::new(
            Scene {
                robot,
                terrain: self.inner.scene.terrain.clone(),
            },
            self.inner.env.clone(),
        )
    }

    /// The same robot and terrain with another env spec.
    ///
    /// # Errors
    /// As [`new`](Self::new) for the new env spec.
    pub fn with_env(&self, env: EnvSpec) -> Result<CompiledScene, SpecError> {
        CompiledScene::new(self.inner.scene.clone(), env)
    }

    /// The same robot and env on another terrain.
    ///
    /// # Errors
    /// As [`new`](Self::new) for the new terrain.
    pub fn with_terrain(&self, terrain: TerrainSpec) -> Result<CompiledScene, SpecError> {
        CompiledScene::new(
            Scene {
                robot: self.inner.scene.robot.clone(),
                terrain,
            },
            self.inner.env.clone(),
        )
    }

    /// Robot and terrain specs.
    pub fn scene(&self) -> &Scene {
        &self.inner.scene
    }

    /// The robot spec.
    pub fn robot(&self) -> &RobotSpec {
        &self.inner.scene.robot
    }

    /// The terrain spec.
    pub fn terrain(&self) -> &TerrainSpec {
        &self.inner.scene.terrain
    }

    /// The env spec.
    pub fn env(&self) -> &EnvSpec {
        &self.inner.env
    }

    /// The compiled robot.
    pub fn model(&self) -> &RobotModel {
        &self.inner.model
    }

    /// The hierarchical action mapper (eq. 2-8) of this robot and env.
    pub fn mapper(&self) -> &ActionMapper {
        &self.inner.mapper
    }

    /// The time-cluster layout (eq. 9).
    pub fn cluster(&self) -> TimeCluster {
        self.inner.mapper.cluster()
    }

    /// The physics timestep (s): the one source every engine and the env use.
    pub fn timestep_s(&self) -> f64 {
        self.inner.model.timestep_s
    }

    /// Servo targets of the standing pose (rad): every foot at its motion centre (rigid twin), the
    /// robot's `stand_command_rad` (faithful twin).
    pub fn stand(&self) -> [f64; NUM_JOINTS] {
        self.inner.stand
    }

    /// Whether two handles share one compilation (cheap identity, for caches).
    pub fn same_compilation(&self, other: &CompiledScene) -> bool {
        Arc::ptr_eq(&self.inner, &other.inner)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compiles_once_and_shares() {
        let a = CompiledScene::shipped("flat").unwrap();
        let b = a.clone();
        assert!(a.same_compilation(&b));
        assert_eq!(a.cluster().n_step(), 47);
        assert_eq!(a.stand(), a.mapper().stand().unwrap().targets);
    }

    #[test]
    fn invalid_parts_are_typed_errors() {
        let mut env = EnvSpec::shipped();
        env.reward.k_vel = f64::NAN;
        let e = CompiledScene::new(Scene::shipped("flat").unwrap(), env).unwrap_err();
        assert!(matches!(e, SpecError::Invalid { .. }), "{e}");
        let scene = CompiledScene::shipped("flat").unwrap();
        let mut robot = scene.robot().clone();
        robot.servo.torque_limit_nm = -1.0;
        assert!(matches!(
            scene.with_robot(robot),
            Err(SpecError::Invalid { field, .. }) if field == "servo.torque_limit_nm"
        ));
    }

    #[test]
    fn variants_keep_the_other_parts() {
        let scene = CompiledScene::shipped("flat").unwrap();
        let planks = scene
            .with_terrain(TerrainSpec::named("planks").unwrap())
            .unwrap();
        assert_eq!(planks.robot(), scene.robot());
        assert_eq!(planks.env(), scene.env());
        assert_ne!(planks, scene);
    }
}
