//! The engines of this build, as a [`Registry`].
//!
//! [`builtin`] registers every engine compiled into this build (cargo features `rapier`, `mujoco`,
//! `pybullet`) and declares the others missing with the feature that includes them, so asking for
//! one names the feature. A crate with an engine of its own adds it to the registry
//! ([`Registry::register`]) and passes the registry to [`evaluate`](crate::evaluate::evaluate),
//! [`transfer::evaluate`](crate::transfer::evaluate) or [`report::main_job`](crate::report::main_job).
//!
//! ```
//! use rat_core::engine::EngineId;
//! let registry = rat_eval::registry::builtin();
//! assert!(registry.available().contains(&EngineId::Rapier));
//! # #[cfg(not(feature = "mujoco"))]
//! assert!(registry.parse("mujoco").unwrap_err().to_string().contains("--features mujoco"));
//! ```

use rat_core::engine::{EngineId, Registry};

/// Every engine compiled into this build, in report order (MuJoCo, Rapier, PyBullet), with default
/// settings; PyBullet runs in this process. The engines left out are declared missing with their
/// cargo feature.
pub fn builtin() -> Registry {
    builtin_for_threads(1)
}

/// [`builtin`] for work spread over `threads` worker threads: with more than one, PyBullet
/// simulations run in worker processes (one per simulation,
/// `rat_pybullet::Placement::Worker`), since PyBullet in this process holds the GIL and would let
/// one thread step at a time. The worker executable is found as `rat_pybullet::worker` describes
/// (the `rat-bench` CLI hosts its own workers). Results are the same either way.
pub fn builtin_for_threads(threads: usize) -> Registry {
    builtin_with_mujoco(threads, linked_mujoco())
}

/// [`builtin_for_threads`] with the MuJoCo entry given by the caller: `Some(engine)` registers
/// `engine` as MuJoCo's (its [`id`](rat_core::engine::DynEngine::id) should be
/// [`EngineId::Mujoco`]), `None` declares MuJoCo missing with its feature. This function does not
/// refer to the MuJoCo crate, so an executable that calls it rather than [`builtin_for_threads`]
/// does not link the MuJoCo library: the `rat-bench` CLI passes an engine that hands MuJoCo's
/// commands to its sibling executable `rat-bench-mujoco`.
pub fn builtin_with_mujoco(
    threads: usize,
    mujoco: Option<std::sync::Arc<dyn rat_core::engine::DynEngine>>,
) -> Registry {
    let mut r = Registry::empty();
    let mut mujoco = mujoco;
    for id in EngineId::BUILTIN {
        if id == EngineId::Mujoco {
            // Registering into an empty slot of a distinct id cannot fail.
            let registered = match mujoco.take() {
                Some(engine) => r.register(engine),
                None => {
                    r.declare_missing(id, feature_of(id));
                    Ok(())
                }
            };
            debug_assert!(registered.is_ok(), "{registered:?}");
        } else {
            register_builtin(&mut r, id, threads);
        }
    }
    r
}

/// The MuJoCo engine of this build, if it has one.
fn linked_mujoco() -> Option<std::sync::Arc<dyn rat_core::engine::DynEngine>> {
    #[cfg(feature = "mujoco")]
    return Some(std::sync::Arc::new(rat_mujoco::MujocoEngine));
    #[cfg(not(feature = "mujoco"))]
    None
}

/// Registers the built-in engine `id` (Rapier or PyBullet; MuJoCo is
/// [`builtin_with_mujoco`]'s) if this build has it, else declares it missing with its feature.
fn register_builtin(r: &mut Registry, id: EngineId, threads: usize) {
    let _ = threads;
    // Registering into a registry that cannot hold the id twice: the ids are distinct.
    let registered: Result<(), rat_core::error::RegistryError> = match id {
        #[cfg(feature = "rapier")]
        EngineId::Rapier => r.register(std::sync::Arc::new(rat_rapier::RapierEngine::default())),
        #[cfg(feature = "pybullet")]
        EngineId::Pybullet => r.register(std::sync::Arc::new(rat_pybullet::PyBulletEngine {
            options: rat_pybullet::PyBulletOptions::default(),
            placement: if threads > 1 {
                rat_pybullet::Placement::Worker
            } else {
                rat_pybullet::Placement::InProcess
            },
        })),
        other => {
            r.declare_missing(other, feature_of(other));
            Ok(())
        }
    };
    debug_assert!(registered.is_ok(), "{registered:?}");
}

/// The cargo feature of a built-in engine (its lower-case name).
fn feature_of(id: EngineId) -> &'static str {
    id.name()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_engine_is_available_or_names_its_feature() {
        let r = builtin();
        assert_eq!(r.entries().len(), 3);
        for id in EngineId::BUILTIN {
            let compiled = match id {
                EngineId::Mujoco => cfg!(feature = "mujoco"),
                EngineId::Rapier => cfg!(feature = "rapier"),
                _ => cfg!(feature = "pybullet"),
            };
            match r.parse(id.name()) {
                Ok(got) => assert!(compiled && got == id),
                Err(e) => {
                    assert!(!compiled);
                    assert!(e.to_string().contains(&format!("--features {}", id.name())));
                }
            }
        }
        assert_eq!(
            builtin_for_threads(2).available(),
            r.available(),
            "the same engines, placement aside"
        );
        let without = builtin_with_mujoco(1, None);
        let ids: Vec<EngineId> = without.entries().iter().map(|e| e.id()).collect();
        assert_eq!(
            ids,
            EngineId::BUILTIN,
            "report order, MuJoCo declared missing"
        );
        let e = without.parse("mujoco").unwrap_err().to_string();
        assert!(e.contains("--features mujoco"), "{e}");
    }
}
