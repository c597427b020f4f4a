//! Which physics backends this build has, and how to construct one by name.

use crate::error::BenchError;
use std::fmt;
use std::str::FromStr;

/// The backends the workspace knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// Rapier (pure Rust), the embedded default.
    Rapier,
    /// MuJoCo 3.17 through FFI.
    Mujoco,
    /// PyBullet 3.2.7 through pyo3.
    Pybullet,
}

impl BackendKind {
    /// Every known backend.
    pub const ALL: [BackendKind; 3] = [
        BackendKind::Mujoco,
        BackendKind::Rapier,
        BackendKind::Pybullet,
    ];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Rapier => "rapier",
            BackendKind::Mujoco => "mujoco",
            BackendKind::Pybullet => "pybullet",
        }
    }

    /// Whether this build includes the backend.
    pub fn is_compiled(self) -> bool {
        match self {
            BackendKind::Rapier => cfg!(feature = "rapier"),
            BackendKind::Mujoco => cfg!(feature = "mujoco"),
            BackendKind::Pybullet => cfg!(feature = "pybullet"),
        }
    }

    /// The backends compiled into this build.
    pub fn compiled() -> Vec<BackendKind> {
        Self::ALL.into_iter().filter(|k| k.is_compiled()).collect()
    }

    fn compiled_names() -> Vec<String> {
        Self::compiled()
            .iter()
            .map(|k| k.name().to_string())
            .collect()
    }

    /// Parses a name and checks the backend is compiled in.
    ///
    /// # Errors
    /// [`BenchError::UnknownBackend`] or [`BenchError::NotCompiled`], listing what is compiled.
    pub fn parse_compiled(name: &str) -> Result<BackendKind, BenchError> {
        let kind: BackendKind = name.parse()?;
        if kind.is_compiled() {
            Ok(kind)
        } else {
            Err(BenchError::NotCompiled {
                name: kind.name().into(),
                compiled: Self::compiled_names(),
            })
        }
    }

    /// Parses a comma-separated list (`all` for every compiled backend).
    ///
    /// # Errors
    /// As [`parse_compiled`](Self::parse_compiled).
    pub fn parse_list(list: &str) -> Result<Vec<BackendKind>, BenchError> {
        if list == "all" {
            return Ok(Self::compiled());
        }
        list.split(',')
            .map(|s| Self::parse_compiled(s.trim()))
            .collect()
    }
}

impl FromStr for BackendKind {
    type Err = BenchError;
    fn from_str(s: &str) -> Result<Self, BenchError> {
        match s.to_ascii_lowercase().as_str() {
            "rapier" => Ok(BackendKind::Rapier),
            "mujoco" => Ok(BackendKind::Mujoco),
            "pybullet" => Ok(BackendKind::Pybullet),
            _ => Err(BenchError::UnknownBackend {
                name: s.to_string(),
                compiled: Self::compiled_names(),
            }),
        }
    }
}

impl fmt::Display for BackendKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Builds the backend `$kind` for `$scene` (a `&CompiledScene`) as `$b` and evaluates `$body` with
/// it; the body is generic code over `PhysicsBackend`. Evaluates to `Result<_, BenchError>`;
/// `$body` must itself be a `Result<_, BenchError>`.
#[macro_export]
macro_rules! with_backend {
    ($kind:expr, $scene:expr, |$b:ident| $body:expr) => {{
        #[allow(unreachable_code, unused_variables)]
        let out: Result<_, $crate::BenchError> = match $kind {
            #[cfg(feature = "rapier")]
            $crate::BackendKind::Rapier => {
                let $b = rat_rapier::RapierBackend::new($scene)?;
                $body
            }
            #[cfg(feature = "mujoco")]
            $crate::BackendKind::Mujoco => {
                let $b = rat_mujoco::MujocoBackend::new($scene)?;
                $body
            }
            #[cfg(feature = "pybullet")]
            $crate::BackendKind::Pybullet => {
                let $b = rat_pybullet::PyBulletBackend::new($scene)?;
                $body
            }
            #[allow(unreachable_patterns)]
            other => Err($crate::BenchError::NotCompiled {
                name: other.name().to_string(),
                compiled: $crate::BackendKind::compiled()
                    .iter()
                    .map(|k| k.name().to_string())
                    .collect(),
            }),
        };
        out
    }};
}

/// Evaluates `$body` with `$factory` bound to the engine of the backend `$kind`
/// (`Arc<RapierEngine>`, `Arc<MujocoEngine>` or `Arc<PyBulletEngine>`, in-process PyBullet), for
/// code that compiles a scene once and makes one backend per worker thread (training). Like
/// [`with_backend!`], the body is generic code and must be a `Result<_, BenchError>`; a backend
/// that is not compiled in gives [`BenchError::NotCompiled`].
///
/// [`BenchError::NotCompiled`]: crate::BenchError::NotCompiled
#[macro_export]
macro_rules! with_backend_factory {
    ($kind:expr, |$factory:ident| $body:expr) => {{
        #[allow(unreachable_code, unused_variables)]
        let out: Result<_, $crate::BenchError> = match $kind {
            #[cfg(feature = "rapier")]
            $crate::BackendKind::Rapier => {
                let $factory = std::sync::Arc::new(rat_rapier::RapierEngine::default());
                $body
            }
            #[cfg(feature = "mujoco")]
            $crate::BackendKind::Mujoco => {
                let $factory = std::sync::Arc::new(rat_mujoco::MujocoEngine);
                $body
            }
            #[cfg(feature = "pybullet")]
            $crate::BackendKind::Pybullet => {
                let $factory = std::sync::Arc::new(rat_pybullet::PyBulletEngine::default());
                $body
            }
            #[allow(unreachable_patterns)]
            other => Err($crate::BenchError::NotCompiled {
                name: other.name().to_string(),
                compiled: $crate::BackendKind::compiled()
                    .iter()
                    .map(|k| k.name().to_string())
                    .collect(),
            }),
        };
        out
    }};
}
