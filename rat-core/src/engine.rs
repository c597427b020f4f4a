//! Engines as factories, and a registry of them.
//!
//! An [`Engine`] compiles a [`CompiledScene`] into its own model once ([`Engine::compile`]; MuJoCo's
//! `mjModel`, a Rapier world template, a URDF for Bullet) and then makes simulations of that model
//! cheaply ([`Engine::instantiate`]); a simulation returns to any initial state with
//! [`PhysicsBackend::reset`], so an evaluation keeps one backend per worker instead of building one
//! per episode. [`Compiled`] holds an engine, a scene and the engine's model together.
//!
//! For code that picks engines at run time (the CLI, evaluation and transfer reports), the
//! object-safe layer [`DynEngine`] / [`DynCompiled`] gives every engine's backend the one type
//! [`DynBackend`] (a boxed backend with an erased [`DynSnapshot`]); a [`Registry`] maps
//! [`EngineId`]s to engines. A crate of its own registers its backend there and gets evaluation,
//! transfer and the reports for it:
//!
//! ```
//! use rat_core::engine::{EngineId, Registry};
//! # use rat_core::engine::Engine;
//! # use rat_core::backend::*; use rat_core::error::BackendError; use rat_core::leg::NUM_JOINTS;
//! # use rat_core::scene::CompiledScene; use std::sync::Arc;
//! # struct Glide { t: f64 }
//! # impl PhysicsBackend for Glide {
//! #   type Snapshot = f64;
//! #   fn name(&self) -> &'static str { "glide" }
//! #   fn reset(&mut self, _: &InitialState) -> Result<(), BackendError> { self.t = 0.0; Ok(()) }
//! #   fn set_joint_targets(&mut self, _: &[f64; NUM_JOINTS]) {}
//! #   fn step(&mut self) -> Result<(), BackendError> { self.t += 0.002; Ok(()) }
//! #   fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
//! #     let mut f = SensorFrame::default();
//! #     f.sim_time_s = self.t;
//! #     f.imu_position_world.z = 0.064;
//! #     Ok(f)
//! #   }
//! #   fn snapshot(&mut self) -> Result<f64, BackendError> { Ok(self.t) }
//! #   fn restore(&mut self, s: &f64) -> Result<(), BackendError> { self.t = *s; Ok(()) }
//! # }
//! /// An engine of my own: a body gliding on ice.
//! #[derive(Clone)]
//! struct Ice;
//! impl Engine for Ice {
//!     type Backend = Glide;
//!     type Model = ();
//!     fn id(&self) -> EngineId { EngineId::Custom("ice") }
//!     fn compile(&self, _: &CompiledScene) -> Result<(), BackendError> { Ok(()) }
//!     fn instantiate(&self, _: &CompiledScene, _: &Arc<()>) -> Result<Glide, BackendError> {
//!         Ok(Glide { t: 0.0 })
//!     }
//! }
//!
//! let mut registry = Registry::empty();
//! registry.register(Arc::new(Ice)).unwrap();
//! let ice = registry.parse("ice").unwrap();
//! let scene = CompiledScene::shipped("flat").unwrap();
//! let compiled = registry.get(ice).unwrap().compile(&scene).unwrap();
//! let mut env = compiled.env().unwrap();
//! env.reset(0).unwrap();
//! assert_eq!(env.backend().name(), "glide");
//! ```

use crate::backend::{InitialState, PhysicsBackend, SensorFrame};
use crate::canonical::{BodySample, CanonicalScene};
use crate::env::Env;
use crate::error::BackendError;
use crate::leg::NUM_JOINTS;
use crate::model::RobotModel;
use crate::scene::CompiledScene;
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::any::Any;
use std::fmt;
use std::str::FromStr;
use std::sync::{Arc, Mutex};

mod registry;

pub use registry::{Registry, RegistryEntry};

/// Which engine: the three this workspace binds, or one of a downstream crate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum EngineId {
    /// MuJoCo 3.17 through FFI (`rat-mujoco`).
    Mujoco,
    /// Rapier, pure Rust, the embedded default (`rat-rapier`).
    Rapier,
    /// PyBullet 3.2.7 through pyo3 (`rat-pybullet`).
    Pybullet,
    /// An engine of another crate, by its lower-case name.
    Custom(&'static str),
}

impl EngineId {
    /// The workspace's own engines, in report order.
    pub const BUILTIN: [EngineId; 3] = [EngineId::Mujoco, EngineId::Rapier, EngineId::Pybullet];

    /// Lower-case name (`"mujoco"`, `"rapier"`, `"pybullet"`, or the custom name).
    pub fn name(self) -> &'static str {
        match self {
            EngineId::Mujoco => "mujoco",
            EngineId::Rapier => "rapier",
            EngineId::Pybullet => "pybullet",
            EngineId::Custom(name) => name,
        }
    }

    /// The built-in engine of that name, if any (case-insensitive).
    pub fn builtin(name: &str) -> Option<EngineId> {
        EngineId::BUILTIN
            .into_iter()
            .find(|id| id.name().eq_ignore_ascii_case(name))
    }

    /// The id of `name`: a built-in engine, or a custom one (the name interned once per process).
    pub fn from_name(name: &str) -> EngineId {
        EngineId::builtin(name).unwrap_or_else(|| EngineId::Custom(intern(name)))
    }
}

/// Interns custom engine names so that [`EngineId`] stays `Copy`: each distinct name is leaked once
/// per process (a handful of names in practice).
fn intern(name: &str) -> &'static str {
    static NAMES: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut names = NAMES.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(n) = names.iter().find(|n| **n == name) {
        return n;
    }
    let leaked: &'static str = Box::leak(name.to_string().into_boxed_str());
    names.push(leaked);
    leaked
}

impl fmt::Display for EngineId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EngineId {
    type Err = std::convert::Infallible;
    /// Any name parses: built-in names to their variant, others to [`EngineId::Custom`]. Whether
    /// the engine exists is the [`Registry`]'s question ([`Registry::parse`]).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(EngineId::from_name(s))
    }
}

impl Serialize for EngineId {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for EngineId {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        if name.is_empty() || name.len() > 64 {
            return Err(serde::de::Error::custom(format!(
                "engine name of {} bytes: must be 1 to 64 bytes",
                name.len()
            )));
        }
        Ok(EngineId::from_name(&name))
    }
}

/// A physics engine as a factory of simulations (see the module docs).
///
/// `compile` does the expensive work once per scene; `instantiate` should be cheap (an `mjData`,
/// a clone of a world template, a Bullet client). Both get the same [`CompiledScene`]: the
/// timestep, robot and terrain come from it and nowhere else.
pub trait Engine: Send + Sync + 'static {
    /// The simulations this engine makes.
    type Backend: PhysicsBackend + 'static;
    /// The engine's compiled model of one scene, shared by every simulation of it.
    type Model: Send + Sync + 'static;

    /// Which engine this is.
    fn id(&self) -> EngineId;

    /// Compiles a scene into the engine's model.
    ///
    /// # Errors
    /// [`BackendError::Build`] when the engine rejects the model, [`BackendError::Invalid`] for
    /// an engine setting out of its range, [`BackendError::MissingDependency`] /
    /// [`BackendError::VersionMismatch`] when the engine's library is absent or the wrong version.
    fn compile(&self, scene: &CompiledScene) -> Result<Self::Model, BackendError>;

    /// Makes one simulation of a compiled model (`scene` is the one `model` was compiled from).
    ///
    /// # Errors
    /// [`BackendError::Engine`] when the engine cannot allocate the simulation.
    fn instantiate(
        &self,
        scene: &CompiledScene,
        model: &Arc<Self::Model>,
    ) -> Result<Self::Backend, BackendError>;

    /// The model of `scene`, a variant of `base`'s scene that differs only in what a
    /// domain-randomisation sample changes (masses, friction, servo gains and limits). Engines
    /// that can patch a compiled model override this; the default compiles `scene` from scratch.
    ///
    /// # Errors
    /// As [`compile`](Self::compile).
    fn recompile(
        &self,
        base: &Arc<Self::Model>,
        scene: &CompiledScene,
    ) -> Result<Self::Model, BackendError> {
        let _ = base;
        self.compile(scene)
    }

    /// Builds a canonical scene (free fall, pendulum, sliding box; see
    /// [`CanonicalBackend::simulate`](crate::canonical::CanonicalBackend::simulate)) with gravity
    /// `gravity_mps2` (m/s^2) along `-z`, steps it at `timestep_s` (s) for `duration_s` (s) and
    /// returns the dynamic body's state after every step, for the conformance report. `None` when
    /// the engine does not build canonical scenes (the default): the report then has only the
    /// twin's figures for it.
    ///
    /// # Errors
    /// Inside the `Some`: [`BackendError`] if the engine cannot build or step the scene.
    fn simulate_canonical(
        &self,
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Option<Result<Vec<BodySample>, BackendError>> {
        let _ = (scene, gravity_mps2, timestep_s, duration_s);
        None
    }
}

/// An engine, a scene and the engine's compiled model of it: the factory of that scene's
/// simulations.
pub struct Compiled<E: Engine> {
    engine: Arc<E>,
    scene: CompiledScene,
    model: Arc<E::Model>,
}

impl<E: Engine> Clone for Compiled<E> {
    fn clone(&self) -> Self {
        Compiled {
            engine: self.engine.clone(),
            scene: self.scene.clone(),
            model: self.model.clone(),
        }
    }
}

impl<E: Engine> fmt::Debug for Compiled<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Compiled")
            .field("engine", &self.engine.id())
            .field("robot", &self.scene.robot().name)
            .field("terrain", &self.scene.terrain().name)
            .finish()
    }
}

impl<E: Engine> Compiled<E> {
    /// Compiles `scene` with `engine`.
    ///
    /// # Errors
    /// As [`Engine::compile`].
    pub fn new(engine: Arc<E>, scene: &CompiledScene) -> Result<Compiled<E>, BackendError> {
        let model = Arc::new(engine.compile(scene)?);
        Ok(Compiled {
            engine,
            scene: scene.clone(),
            model,
        })
    }

    /// The engine.
    pub fn engine(&self) -> &Arc<E> {
        &self.engine
    }

    /// The scene.
    pub fn scene(&self) -> &CompiledScene {
        &self.scene
    }

    /// The engine's model.
    pub fn model(&self) -> &Arc<E::Model> {
        &self.model
    }

    /// A new simulation of the model.
    ///
    /// # Errors
    /// As [`Engine::instantiate`].
    pub fn backend(&self) -> Result<E::Backend, BackendError> {
        self.engine.instantiate(&self.scene, &self.model)
    }

    /// A new simulation wrapped in an [`Env`] of the scene.
    ///
    /// # Errors
    /// As [`Engine::instantiate`].
    pub fn env(&self) -> Result<Env<E::Backend>, BackendError> {
        Ok(Env::new(self.backend()?, &self.scene))
    }

    /// The compiled variant of `scene` (a randomisation sample of this scene), through
    /// [`Engine::recompile`].
    ///
    /// # Errors
    /// As [`Engine::recompile`].
    pub fn randomized(&self, scene: &CompiledScene) -> Result<Compiled<E>, BackendError> {
        Ok(Compiled {
            engine: self.engine.clone(),
            scene: scene.clone(),
            model: Arc::new(self.engine.recompile(&self.model, scene)?),
        })
    }
}

// ------------------------------------------------------------------------------------ erasure

/// A snapshot of any engine, for [`DynBackend`].
pub struct DynSnapshot(Box<dyn CloneSnapshot>);

trait CloneSnapshot: Send {
    fn clone_box(&self) -> Box<dyn CloneSnapshot>;
    fn as_any(&self) -> &dyn Any;
}

impl<T: Clone + Send + 'static> CloneSnapshot for T {
    fn clone_box(&self) -> Box<dyn CloneSnapshot> {
        Box::new(self.clone())
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

impl Clone for DynSnapshot {
    fn clone(&self) -> Self {
        DynSnapshot(self.0.clone_box())
    }
}

impl fmt::Debug for DynSnapshot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("DynSnapshot")
    }
}

impl DynSnapshot {
    /// The engine's own snapshot, if it is of type `T`.
    pub fn downcast_ref<T: 'static>(&self) -> Option<&T> {
        self.0.as_any().downcast_ref()
    }
}

/// A backend of any engine, chosen at run time.
pub type DynBackend = Box<dyn PhysicsBackend<Snapshot = DynSnapshot>>;

/// Wraps a backend as a [`DynBackend`].
pub fn erase<B: PhysicsBackend + 'static>(backend: B) -> DynBackend {
    Box::new(Erased(backend))
}

struct Erased<B>(B);

impl<B: PhysicsBackend + 'static> PhysicsBackend for Erased<B> {
    type Snapshot = DynSnapshot;
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError> {
        self.0.reset(initial)
    }
    #[inline]
    fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]) {
        self.0.set_joint_targets(targets)
    }
    #[inline]
    fn step(&mut self) -> Result<(), BackendError> {
        self.0.step()
    }
    fn raw_step(&mut self) -> Result<(), BackendError> {
        self.0.raw_step()
    }
    #[inline]
    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        self.0.sensors()
    }
    fn snapshot(&mut self) -> Result<DynSnapshot, BackendError> {
        Ok(DynSnapshot(Box::new(self.0.snapshot()?)))
    }
    fn restore(&mut self, snapshot: &DynSnapshot) -> Result<(), BackendError> {
        match snapshot.downcast_ref::<B::Snapshot>() {
            Some(s) => self.0.restore(s),
            None => Err(BackendError::Snapshot {
                backend: self.0.name().to_string(),
                message: "the snapshot was taken from another engine".into(),
            }),
        }
    }
    fn body_poses(
        &mut self,
        model: &RobotModel,
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), BackendError> {
        self.0.body_poses(model, out)
    }
    fn contact_points(&mut self, out: &mut Vec<Vector3<f64>>) -> Result<bool, BackendError> {
        self.0.contact_points(out)
    }
}

/// The object-safe face of an [`Engine`], for registries (implemented for every `Engine`).
pub trait DynEngine: Send + Sync {
    /// Which engine this is.
    fn id(&self) -> EngineId;

    /// Compiles a scene.
    ///
    /// # Errors
    /// As [`Engine::compile`].
    fn compile(&self, scene: &CompiledScene) -> Result<Arc<dyn DynCompiled>, BackendError>;

    /// A canonical scene on this engine.
    ///
    /// # Errors
    /// As [`Engine::simulate_canonical`].
    fn simulate_canonical(
        &self,
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Option<Result<Vec<BodySample>, BackendError>>;
}

/// The object-safe face of [`Compiled`].
pub trait DynCompiled: Send + Sync {
    /// Which engine compiled it.
    fn id(&self) -> EngineId;

    /// The scene.
    fn scene(&self) -> &CompiledScene;

    /// A new simulation.
    ///
    /// # Errors
    /// As [`Engine::instantiate`].
    fn backend(&self) -> Result<DynBackend, BackendError>;

    /// The compiled variant of a randomisation sample of this scene.
    ///
    /// # Errors
    /// As [`Engine::recompile`].
    fn randomized(&self, scene: &CompiledScene) -> Result<Arc<dyn DynCompiled>, BackendError>;

    /// A new simulation wrapped in an [`Env`].
    ///
    /// # Errors
    /// As [`Engine::instantiate`].
    fn env(&self) -> Result<Env<DynBackend>, BackendError> {
        Ok(Env::new(self.backend()?, self.scene()))
    }
}

impl<E: Engine + Clone> DynEngine for E {
    fn id(&self) -> EngineId {
        Engine::id(self)
    }
    fn compile(&self, scene: &CompiledScene) -> Result<Arc<dyn DynCompiled>, BackendError> {
        Ok(Arc::new(Compiled::new(Arc::new(self.clone()), scene)?))
    }
    fn simulate_canonical(
        &self,
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Option<Result<Vec<BodySample>, BackendError>> {
        Engine::simulate_canonical(self, scene, gravity_mps2, timestep_s, duration_s)
    }
}

impl<E: Engine> DynCompiled for Compiled<E> {
    fn id(&self) -> EngineId {
        self.engine.id()
    }
    fn scene(&self) -> &CompiledScene {
        &self.scene
    }
    fn backend(&self) -> Result<DynBackend, BackendError> {
        Ok(erase(Compiled::backend(self)?))
    }
    fn randomized(&self, scene: &CompiledScene) -> Result<Arc<dyn DynCompiled>, BackendError> {
        Ok(Arc::new(Compiled::randomized(self, scene)?))
    }
}

/// A run-time engine (a [`Registry`]'s [`DynEngine`]) as an [`Engine`] whose backends are
/// [`DynBackend`]s, for code generic over `E: Engine` (the trainer, for one): its model is the
/// engine's [`DynCompiled`], `recompile` is [`DynCompiled::randomized`].
#[derive(Clone)]
pub struct AnyEngine(pub Arc<dyn DynEngine>);

impl Engine for AnyEngine {
    type Backend = DynBackend;
    type Model = Arc<dyn DynCompiled>;

    fn id(&self) -> EngineId {
        self.0.id()
    }

    fn compile(&self, scene: &CompiledScene) -> Result<Arc<dyn DynCompiled>, BackendError> {
        self.0.compile(scene)
    }

    fn instantiate(
        &self,
        _scene: &CompiledScene,
        model: &Arc<Arc<dyn DynCompiled>>,
    ) -> Result<DynBackend, BackendError> {
        model.backend()
    }

    fn recompile(
        &self,
        base: &Arc<Arc<dyn DynCompiled>>,
        scene: &CompiledScene,
    ) -> Result<Arc<dyn DynCompiled>, BackendError> {
        base.randomized(scene)
    }
}

/// An [`Engine`] made of a closure `Fn(&CompiledScene) -> Result<B, BackendError>`, for tests,
/// mocks and backends without a compile step: [`compile`](Engine::compile) does nothing and every
/// [`instantiate`](Engine::instantiate) calls the closure with the scene (a randomisation sample's
/// scene included), so the closure sees every backend that is made.
///
/// ```
/// use rat_core::engine::{Compiled, EngineId, FromFn};
/// use rat_core::scene::CompiledScene;
/// # use rat_core::backend::*; use rat_core::error::BackendError; use rat_core::leg::NUM_JOINTS;
/// # struct Still;
/// # impl PhysicsBackend for Still {
/// #   type Snapshot = ();
/// #   fn name(&self) -> &'static str { "still" }
/// #   fn reset(&mut self, _: &InitialState) -> Result<(), BackendError> { Ok(()) }
/// #   fn set_joint_targets(&mut self, _: &[f64; NUM_JOINTS]) {}
/// #   fn step(&mut self) -> Result<(), BackendError> { Ok(()) }
/// #   fn sensors(&mut self) -> Result<SensorFrame, BackendError> { Ok(SensorFrame::default()) }
/// #   fn snapshot(&mut self) -> Result<(), BackendError> { Ok(()) }
/// #   fn restore(&mut self, _: &()) -> Result<(), BackendError> { Ok(()) }
/// # }
/// use std::sync::Arc;
/// let engine = FromFn::new(EngineId::Custom("still"), |_: &CompiledScene| Ok(Still));
/// let scene = CompiledScene::shipped("flat").unwrap();
/// let compiled = Compiled::new(Arc::new(engine), &scene).unwrap();
/// assert_eq!(compiled.backend().unwrap().name(), "still");
/// ```
#[derive(Clone)]
pub struct FromFn<F> {
    id: EngineId,
    build: F,
}

impl<F> FromFn<F> {
    /// The engine `id` whose simulations `build` makes.
    pub fn new(id: EngineId, build: F) -> FromFn<F> {
        FromFn { id, build }
    }
}

impl<F> fmt::Debug for FromFn<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "FromFn({})", self.id)
    }
}

impl<B, F> Engine for FromFn<F>
where
    B: PhysicsBackend + 'static,
    F: Fn(&CompiledScene) -> Result<B, BackendError> + Send + Sync + 'static,
{
    type Backend = B;
    type Model = ();

    fn id(&self) -> EngineId {
        self.id
    }

    fn compile(&self, _scene: &CompiledScene) -> Result<(), BackendError> {
        Ok(())
    }

    fn instantiate(&self, scene: &CompiledScene, _model: &Arc<()>) -> Result<B, BackendError> {
        (self.build)(scene)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::testing_glide::Glide;
    use crate::error::RegistryError;

    #[derive(Clone)]
    struct Ice;
    impl Engine for Ice {
        type Backend = Glide;
        type Model = f64;
        fn id(&self) -> EngineId {
            EngineId::Custom("ice")
        }
        fn compile(&self, scene: &CompiledScene) -> Result<f64, BackendError> {
            Ok(scene.timestep_s())
        }
        fn instantiate(&self, _: &CompiledScene, dt: &Arc<f64>) -> Result<Glide, BackendError> {
            Ok(Glide::new(**dt, 0.1))
        }
    }

    #[test]
    fn engine_ids_round_trip_through_names_and_serde() {
        for id in EngineId::BUILTIN {
            assert_eq!(EngineId::from_name(id.name()), id);
            let j = serde_json::to_string(&id).unwrap();
            assert_eq!(serde_json::from_str::<EngineId>(&j).unwrap(), id);
        }
        assert_eq!(EngineId::builtin("MuJoCo"), Some(EngineId::Mujoco));
        let a = EngineId::from_name("my-engine");
        let b: EngineId = serde_json::from_str("\"my-engine\"").unwrap();
        assert_eq!(a, b);
        assert_eq!(a, EngineId::Custom("my-engine"));
        assert!(serde_json::from_str::<EngineId>("\"\"").is_err());
    }

    #[test]
    fn registry_names_missing_features_and_rejects_repeats() {
        let mut r = Registry::empty();
        r.declare_missing(EngineId::Mujoco, "mujoco");
        r.register(Arc::new(Ice)).unwrap();
        assert!(matches!(
            r.register(Arc::new(Ice)),
            Err(RegistryError::Duplicate { .. })
        ));
        assert_eq!(r.available(), vec![EngineId::Custom("ice")]);
        let e = r.parse("mujoco").unwrap_err();
        assert!(
            matches!(
                &e,
                RegistryError::NotCompiled {
                    feature: "mujoco",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("--features mujoco"), "{e}");
        assert!(matches!(
            r.parse("bullet"),
            Err(RegistryError::Unknown { .. })
        ));
        assert_eq!(r.parse_list("all").unwrap(), vec![EngineId::Custom("ice")]);
        assert!(matches!(
            r.parse_list("ice,ICE"),
            Err(RegistryError::Repeated { .. })
        ));
        assert!(matches!(r.parse_list(" , "), Err(RegistryError::Empty)));
    }

    #[test]
    fn closures_and_run_time_engines_are_engines() {
        let scene = CompiledScene::shipped("flat").unwrap();
        let seen = Arc::new(Mutex::new(vec![]));
        let log = seen.clone();
        let engine = FromFn::new(EngineId::Custom("glide"), move |s: &CompiledScene| {
            log.lock().unwrap().push(s.robot().servo.torque_limit_nm);
            Ok(Glide::new(s.timestep_s(), 0.1))
        });
        let compiled = Compiled::new(Arc::new(engine), &scene).unwrap();
        assert!(seen.lock().unwrap().is_empty(), "compiling builds nothing");
        compiled.backend().unwrap();
        let mut robot = scene.robot().clone();
        robot.servo.torque_limit_nm *= 0.5;
        let sample = scene.with_robot(robot).unwrap();
        compiled.randomized(&sample).unwrap().backend().unwrap();
        let limit = scene.robot().servo.torque_limit_nm;
        assert_eq!(*seen.lock().unwrap(), vec![limit, 0.5 * limit]);

        let any = Compiled::new(Arc::new(AnyEngine(Arc::new(Ice))), &scene).unwrap();
        assert_eq!(DynCompiled::id(&any), EngineId::Custom("ice"));
        let mut a = any.env().unwrap();
        let mut b = Compiled::new(Arc::new(Ice), &scene).unwrap().env().unwrap();
        a.reset(1).unwrap();
        b.reset(1).unwrap();
        let (x, y) = (a.step(&[1.0; 4]).unwrap(), b.step(&[1.0; 4]).unwrap());
        assert_eq!(x.observation, y.observation);
        assert_eq!(any.randomized(&sample).unwrap().scene(), &sample);
    }

    #[test]
    fn dyn_backends_step_like_the_typed_ones_and_keep_snapshots_apart() {
        let scene = CompiledScene::shipped("flat").unwrap();
        let compiled = Compiled::new(Arc::new(Ice), &scene).unwrap();
        let mut typed = compiled.env().unwrap();
        let dynamic = DynEngine::compile(&Ice, &scene).unwrap();
        let mut erased = dynamic.env().unwrap();
        typed.reset(3).unwrap();
        erased.reset(3).unwrap();
        for _ in 0..5 {
            let a = typed.step(&[1.0; 4]).unwrap();
            let b = erased.step(&[1.0; 4]).unwrap();
            assert_eq!(a.observation, b.observation);
            assert_eq!(a.reward.to_bits(), b.reward.to_bits());
        }
        let mut backend = dynamic.backend().unwrap();
        let snap = backend.snapshot().unwrap();
        backend.restore(&snap).unwrap();
        let mut other = erase(crate::backend::testing_glide::Other);
        assert!(matches!(
            other.restore(&snap),
            Err(BackendError::Snapshot { .. })
        ));
    }
}
