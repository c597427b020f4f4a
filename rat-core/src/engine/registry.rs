//! The [`Registry`] of engines by [`EngineId`]: what a CLI or a report can run, with the engines
//! this build left out and the cargo feature that includes them.

use super::{DynCompiled, DynEngine, EngineId};
use crate::error::RegistryError;
use crate::scene::CompiledScene;
use std::fmt;
use std::sync::Arc;

/// One engine of a [`Registry`]: compiled into this build, or known but left out (with the cargo
/// feature that would include it).
#[derive(Clone)]
pub enum RegistryEntry {
    /// An engine this build can run.
    Available(Arc<dyn DynEngine>),
    /// An engine this build was compiled without.
    Missing {
        /// Its id.
        id: EngineId,
        /// The cargo feature that includes it (e.g. `"mujoco"`).
        feature: &'static str,
    },
}

impl RegistryEntry {
    /// The engine's id.
    pub fn id(&self) -> EngineId {
        match self {
            RegistryEntry::Available(e) => e.id(),
            RegistryEntry::Missing { id, .. } => *id,
        }
    }
}

impl fmt::Debug for RegistryEntry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RegistryEntry::Available(e) => write!(f, "Available({})", e.id()),
            RegistryEntry::Missing { id, feature } => {
                write!(f, "Missing({id}, feature {feature})")
            }
        }
    }
}

/// Engines by id: what a CLI or a report can run (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct Registry {
    entries: Vec<RegistryEntry>,
}

impl Registry {
    /// A registry without engines.
    pub fn empty() -> Registry {
        Registry::default()
    }

    /// Adds an engine this build can run; it replaces a [`RegistryEntry::Missing`] of its id.
    ///
    /// # Errors
    /// [`RegistryError::Duplicate`] when an engine of the same id is already registered.
    pub fn register(&mut self, engine: Arc<dyn DynEngine>) -> Result<(), RegistryError> {
        let id = engine.id();
        match self.entries.iter_mut().find(|e| e.id() == id) {
            Some(RegistryEntry::Available(_)) => Err(RegistryError::Duplicate {
                name: id.name().to_string(),
            }),
            Some(slot) => {
                *slot = RegistryEntry::Available(engine);
                Ok(())
            }
            None => {
                self.entries.push(RegistryEntry::Available(engine));
                Ok(())
            }
        }
    }

    /// Records an engine this build does not include, so that asking for it names the feature.
    /// Does nothing if the engine is registered.
    pub fn declare_missing(&mut self, id: EngineId, feature: &'static str) {
        if !self.entries.iter().any(|e| e.id() == id) {
            self.entries.push(RegistryEntry::Missing { id, feature });
        }
    }

    /// Every entry, in registration order.
    pub fn entries(&self) -> &[RegistryEntry] {
        &self.entries
    }

    /// The ids of the engines this build can run, in registration order.
    pub fn available(&self) -> Vec<EngineId> {
        self.entries
            .iter()
            .filter_map(|e| match e {
                RegistryEntry::Available(e) => Some(e.id()),
                RegistryEntry::Missing { .. } => None,
            })
            .collect()
    }

    fn available_names(&self) -> Vec<String> {
        self.available()
            .iter()
            .map(|id| id.name().to_string())
            .collect()
    }

    /// The engine of `id`.
    ///
    /// # Errors
    /// [`RegistryError::NotCompiled`] for a known engine this build left out,
    /// [`RegistryError::Unknown`] otherwise.
    pub fn get(&self, id: EngineId) -> Result<&Arc<dyn DynEngine>, RegistryError> {
        match self.entries.iter().find(|e| e.id() == id) {
            Some(RegistryEntry::Available(e)) => Ok(e),
            Some(RegistryEntry::Missing { feature, .. }) => Err(RegistryError::NotCompiled {
                name: id.name().to_string(),
                feature,
                available: self.available_names(),
            }),
            None => Err(RegistryError::Unknown {
                name: id.name().to_string(),
                available: self.available_names(),
            }),
        }
    }

    /// The id of an available engine named `name` (case-insensitive).
    ///
    /// # Errors
    /// As [`get`](Self::get).
    pub fn parse(&self, name: &str) -> Result<EngineId, RegistryError> {
        let name = name.trim();
        let id = self
            .entries
            .iter()
            .map(RegistryEntry::id)
            .find(|id| id.name().eq_ignore_ascii_case(name))
            .unwrap_or_else(|| EngineId::from_name(name));
        self.get(id).map(|_| id)
    }

    /// A comma-separated list of engine names (`all` for every available engine).
    ///
    /// # Errors
    /// As [`parse`](Self::parse) for each name; [`RegistryError::Repeated`] when a name appears
    /// twice; [`RegistryError::Empty`] for an empty list.
    pub fn parse_list(&self, list: &str) -> Result<Vec<EngineId>, RegistryError> {
        if list.trim() == "all" {
            return Ok(self.available());
        }
        let mut out: Vec<EngineId> = Vec::new();
        for name in list.split(',').filter(|s| !s.trim().is_empty()) {
            let id = self.parse(name)?;
            if out.contains(&id) {
                return Err(RegistryError::Repeated {
                    name: id.name().to_string(),
                });
            }
            out.push(id);
        }
        if out.is_empty() {
            return Err(RegistryError::Empty);
        }
        Ok(out)
    }

    /// Compiles `scene` with the engine `id`.
    ///
    /// # Errors
    /// [`RegistryError`] as [`get`](Self::get), or the engine's [`BackendError`](crate::error::BackendError).
    pub fn compile(
        &self,
        id: EngineId,
        scene: &CompiledScene,
    ) -> Result<Arc<dyn DynCompiled>, RegistryError> {
        self.get(id)?
            .compile(scene)
            .map_err(|source| RegistryError::Backend(Box::new(source)))
    }
}
