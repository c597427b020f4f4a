//! Building a [`CompiledScene`] and an engine from the arguments Python passes.

use crate::error::{BindingError, Result};
use rat_core::engine::{EngineId, Registry};
use rat_core::scene::CompiledScene;
use rat_core::spec::{ActionSpace, EnvSpec, RobotSpec, Scene, TerrainSpec};
use std::path::Path;
use std::sync::Arc;

/// A spec argument: `None` (the shipped one), a path to a TOML file, or TOML text.
fn source(text: &str) -> Option<&Path> {
    let p = Path::new(text);
    (!text.contains('\n') && p.is_file()).then_some(p)
}

/// The robot spec: `None` is `models/robot/rat.toml`, otherwise a path or TOML text.
///
/// # Errors
/// [`BindingError::Spec`] naming the file or `<python robot>` and the offending field.
pub fn robot(arg: Option<&str>) -> Result<RobotSpec> {
    Ok(match arg {
        None => RobotSpec::shipped(),
        Some(t) => match source(t) {
            Some(p) => RobotSpec::load(p)?,
            None => RobotSpec::from_toml_str(t, "<python robot>")?,
        },
    })
}

/// The env spec: `None` is `models/env.toml`, otherwise a path or TOML text.
///
/// # Errors
/// [`BindingError::Spec`] naming the file or `<python env>` and the offending field.
pub fn env(arg: Option<&str>) -> Result<EnvSpec> {
    Ok(match arg {
        None => EnvSpec::shipped(),
        Some(t) => match source(t) {
            Some(p) => EnvSpec::load(p)?,
            None => EnvSpec::from_toml_str(t, "<python env>")?,
        },
    })
}

/// The terrain: a shipped name ([`TerrainSpec::NAMES`]), a path, or TOML text.
///
/// # Errors
/// [`BindingError::Spec`] for an unknown name or a spec that does not load.
pub fn terrain(arg: &str) -> Result<TerrainSpec> {
    if TerrainSpec::NAMES.contains(&arg) {
        return Ok(TerrainSpec::named(arg)?);
    }
    Ok(match source(arg) {
        Some(p) => TerrainSpec::load(p)?,
        None if arg.contains('=') => TerrainSpec::from_toml_str(arg, "<python terrain>")?,
        None => TerrainSpec::named(arg)?,
    })
}

/// An action space by name (`"hierarchical"`, `"joint"`).
///
/// # Errors
/// [`BindingError::Argument`] for another name.
pub fn action_space(name: &str) -> Result<ActionSpace> {
    match name {
        "hierarchical" => Ok(ActionSpace::Hierarchical),
        "joint" => Ok(ActionSpace::Joint),
        other => Err(BindingError::Argument {
            field: "action_space",
            value: other.into(),
            expected: "\"hierarchical\" or \"joint\"".into(),
        }),
    }
}

/// What a Python env is built from.
#[derive(Debug, Clone, Default)]
pub struct SceneArgs {
    /// Engine name (`rapier`, `mujoco`, `pybullet`).
    pub engine: String,
    /// Terrain: shipped name, path or TOML text.
    pub terrain: String,
    /// Robot: path or TOML text (`None`: shipped).
    pub robot: Option<String>,
    /// Env spec: path or TOML text (`None`: shipped).
    pub env: Option<String>,
    /// Overrides the env spec's action space.
    pub action_space: Option<String>,
}

impl SceneArgs {
    /// Validates and compiles the scene.
    ///
    /// # Errors
    /// As [`robot`], [`env()`], [`terrain`], [`action_space`], and [`CompiledScene::new`].
    pub fn scene(&self) -> Result<CompiledScene> {
        let mut env_spec = env(self.env.as_deref())?;
        if let Some(a) = &self.action_space {
            env_spec.action_space = action_space(a)?;
        }
        Ok(CompiledScene::new(
            Scene {
                robot: robot(self.robot.as_deref())?,
                terrain: terrain(&self.terrain)?,
            },
            env_spec,
        )?)
    }

    /// The engine's id in `registry`.
    ///
    /// # Errors
    /// [`BindingError::Registry`] for an unknown engine.
    pub fn engine(&self, registry: &Registry) -> Result<EngineId> {
        Ok(registry.parse(&self.engine)?)
    }

    /// The scene compiled for the engine of `registry`.
    ///
    /// # Errors
    /// As [`scene`](Self::scene) and [`Registry::compile`].
    pub fn compile(&self, registry: &Registry) -> Result<Arc<dyn rat_core::engine::DynCompiled>> {
        let id = self.engine(registry)?;
        Ok(registry.compile(id, &self.scene()?)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_come_from_names_paths_or_text() {
        assert_eq!(terrain("planks").unwrap().name, "planks");
        let text = TerrainSpec::named("logs").unwrap().to_toml();
        assert_eq!(terrain(&text).unwrap(), TerrainSpec::named("logs").unwrap());
        assert!(matches!(terrain("nowhere"), Err(BindingError::Spec(_))));
        let env_text = EnvSpec::shipped().to_toml();
        assert_eq!(env(Some(&env_text)).unwrap(), EnvSpec::shipped());
        assert_eq!(robot(None).unwrap(), RobotSpec::shipped());
        let e = action_space("polar").unwrap_err().to_string();
        assert!(e.contains("action_space = polar"), "{e}");
    }

    #[test]
    fn the_action_space_override_reaches_the_scene() {
        let args = SceneArgs {
            engine: "rapier".into(),
            terrain: "flat".into(),
            action_space: Some("joint".into()),
            ..SceneArgs::default()
        };
        assert_eq!(args.scene().unwrap().env().action_space, ActionSpace::Joint);
    }
}
