//! One compiled MuJoCo model with every address the backend needs resolved once.

use crate::{NAME, guard, mjcf, names};
use mujoco_rs::prelude::{MjModel, MjtObjBase};
use rat_core::error::BackendError;
use rat_core::leg::{Leg, NUM_JOINTS};
use rat_core::model::RobotModel;
use rat_core::nalgebra::Vector3;
use rat_core::scene::CompiledScene;
use std::hash::{Hash, Hasher};
use std::sync::Arc;

/// Indices into `mjData` arrays, resolved by name once per model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Layout {
    /// `qpos` address of the free joint (3 position, 4 quaternion `w x y z`).
    pub free_qpos: usize,
    /// `qvel` address of the free joint (3 linear in world, 3 angular in body axes).
    pub free_dof: usize,
    /// `qpos` address of each joint, crate-wide order.
    pub joint_qpos: [usize; NUM_JOINTS],
    /// `qvel` address of each joint.
    pub joint_dof: [usize; NUM_JOINTS],
    /// Actuator (and `ctrl`) index of each joint's servo.
    pub actuator: [usize; NUM_JOINTS],
    /// Foot geom ids, LF, RF, LH, RH.
    pub foot_geom: [i32; 4],
    /// Terrain geoms are the ids `0..terrain_geoms` (the world body's geoms come first).
    pub terrain_geoms: i32,
    /// IMU site in the trunk frame (m).
    pub imu_offset: Vector3<f64>,
    /// `sensordata` addresses: framepos, framequat, velocimeter, gyro.
    pub sensor_pos: usize,
    /// See `sensor_pos`.
    pub sensor_quat: usize,
    /// See `sensor_pos`.
    pub sensor_vel: usize,
    /// See `sensor_pos`.
    pub sensor_gyro: usize,
    /// `sensordata` address of each foot's touch sensor.
    pub sensor_touch: [usize; 4],
    /// `qpos` address and start angle (rad) of each passive joint (the faithful twin's knees and
    /// ankles); the first `n_passive` entries are used.
    pub passive: [(usize, f64); MAX_PASSIVE],
    /// How many passive joints the robot has.
    pub n_passive: usize,
}

/// Upper bound on a robot's passive joints (the faithful twin has 8).
pub(crate) const MAX_PASSIVE: usize = 8;

/// A compiled, read-only MuJoCo model of one scene.
///
/// Build it once and share it: `MujocoBackend::from_model(Arc<MujocoModel>)` gives each
/// environment its own `mjData` over the same `mjModel`, which MuJoCo only reads while stepping.
///
/// ```
/// use std::sync::Arc;
/// let scene = rat_core::scene::CompiledScene::shipped("logs").unwrap();
/// let model = Arc::new(rat_mujoco::MujocoModel::new(&scene).unwrap());
/// let envs: Vec<_> = (0..4).map(|_| rat_mujoco::MujocoBackend::from_model(model.clone()).unwrap()).collect();
/// assert_eq!(envs.len(), 4);
/// assert_eq!(model.mj().ffi().nu, 8);
/// ```
pub struct MujocoModel {
    mj: Arc<MjModel>,
    layout: Layout,
    scene: CompiledScene,
    xml: String,
    fingerprint: u64,
    /// Physics timestep (s): the scene's (the MJCF's `<option timestep>` is written from it).
    dt: f64,
}

impl std::fmt::Debug for MujocoModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = self.mj.ffi();
        f.debug_struct("MujocoModel")
            .field("robot", &self.scene.model().name)
            .field("nbody", &m.nbody)
            .field("ngeom", &m.ngeom)
            .field("nu", &m.nu)
            .field("timestep", &self.dt)
            .field("fingerprint", &format_args!("{:016x}", self.fingerprint))
            .finish_non_exhaustive()
    }
}

fn build_err(message: impl Into<String>) -> BackendError {
    BackendError::Build {
        backend: NAME.to_string(),
        message: message.into(),
    }
}

fn id(mj: &MjModel, kind: MjtObjBase, name: &str) -> Result<usize, BackendError> {
    if name.contains('\0') {
        return Err(build_err(format!("name {name:?} contains a NUL character")));
    }
    mj.name_to_id(kind, name)
        .ok_or_else(|| build_err(format!("the compiled model has no {kind:?} named `{name}`")))
}

fn addr(v: i32, what: &str) -> Result<usize, BackendError> {
    usize::try_from(v).map_err(|_| build_err(format!("{what} has no address ({v})")))
}

impl MujocoModel {
    /// Compiles `scene` with [`mjcf`](crate::mjcf()) and loads it into MuJoCo from memory.
    ///
    /// # Errors
    /// [`BackendError::VersionMismatch`] when the loaded library is not MuJoCo 3.17.0;
    /// [`BackendError::Build`] when the specs do not compile or MuJoCo rejects the model (with
    /// MuJoCo's message).
    pub fn new(scene: &CompiledScene) -> Result<MujocoModel, BackendError> {
        let xml = mjcf(scene)?;
        crate::check_runtime()?;
        guard::install();
        let mj = MjModel::from_xml_string(&xml)
            .map_err(|e| build_err(format!("MuJoCo rejected the model: {e}")))?;
        guard::clear_warnings();
        let layout = Self::resolve(&mj, scene.model())?;
        let mut h = std::collections::hash_map::DefaultHasher::new();
        xml.hash(&mut h);
        Ok(MujocoModel {
            mj: Arc::new(mj),
            layout,
            scene: scene.clone(),
            xml,
            fingerprint: h.finish(),
            dt: scene.timestep_s(),
        })
    }

    fn resolve(mj: &MjModel, robot: &RobotModel) -> Result<Layout, BackendError> {
        let root = id(mj, MjtObjBase::mjOBJ_JOINT, names::ROOT)?;
        let free_qpos = addr(mj.jnt_qposadr()[root], "the free joint")?;
        let free_dof = addr(mj.jnt_dofadr()[root], "the free joint")?;
        let mut joint_qpos = [0; NUM_JOINTS];
        let mut joint_dof = [0; NUM_JOINTS];
        let mut actuator = [0; NUM_JOINTS];
        for (j, jm) in robot.joints.iter().enumerate() {
            let jid = id(mj, MjtObjBase::mjOBJ_JOINT, &jm.name)?;
            joint_qpos[j] = addr(mj.jnt_qposadr()[jid], &jm.name)?;
            joint_dof[j] = addr(mj.jnt_dofadr()[jid], &jm.name)?;
            actuator[j] = id(mj, MjtObjBase::mjOBJ_ACTUATOR, &jm.name)?;
        }
        let mut foot_geom = [0; 4];
        for f in &robot.feet {
            let name = &robot.bodies[f.body].geoms[f.geom].name;
            foot_geom[f.leg.index()] = id(mj, MjtObjBase::mjOBJ_GEOM, name)? as i32;
        }
        if robot.passive_joints.len() > MAX_PASSIVE {
            return Err(build_err(format!(
                "the robot has {} passive joints; this backend supports at most {MAX_PASSIVE}",
                robot.passive_joints.len()
            )));
        }
        let mut passive = [(0, 0.0); MAX_PASSIVE];
        for (k, p) in robot.passive_joints.iter().enumerate() {
            let jid = id(mj, MjtObjBase::mjOBJ_JOINT, &p.name)?;
            passive[k] = (addr(mj.jnt_qposadr()[jid], &p.name)?, p.start_rad);
        }
        let terrain_geoms = mj.geom_bodyid().iter().take_while(|b| **b == 0).count() as i32;
        let sensor = |name: &str| -> Result<usize, BackendError> {
            let s = id(mj, MjtObjBase::mjOBJ_SENSOR, name)?;
            addr(mj.sensor_adr()[s], name)
        };
        let mut sensor_touch = [0; 4];
        for leg in Leg::ALL {
            sensor_touch[leg.index()] = sensor(&names::touch(leg))?;
        }
        Ok(Layout {
            free_qpos,
            free_dof,
            joint_qpos,
            joint_dof,
            actuator,
            foot_geom,
            terrain_geoms,
            imu_offset: robot.imu_position,
            sensor_pos: sensor(names::SENSOR_POS)?,
            sensor_quat: sensor(names::SENSOR_QUAT)?,
            sensor_vel: sensor(names::SENSOR_VEL)?,
            sensor_gyro: sensor(names::SENSOR_GYRO)?,
            sensor_touch,
            passive,
            n_passive: robot.passive_joints.len(),
        })
    }

    /// The MuJoCo model (read-only; shared by every backend built from this model).
    pub fn mj(&self) -> &Arc<MjModel> {
        &self.mj
    }

    /// The robot as rat-core compiled it: what the MJCF was generated from.
    pub fn robot(&self) -> &RobotModel {
        self.scene.model()
    }

    /// The scene this model was compiled from.
    pub fn scene(&self) -> &CompiledScene {
        &self.scene
    }

    /// The MJCF text MuJoCo loaded.
    pub fn xml(&self) -> &str {
        &self.xml
    }

    /// A hash of the MJCF text: snapshots only restore into backends of the same model text.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    pub(crate) fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Physics timestep (s), the scene's.
    pub(crate) fn dt(&self) -> f64 {
        self.dt
    }
}
