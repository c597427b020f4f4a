//! [`PyBulletModel`]: what compiling a scene for Bullet produces, before any pybullet call.

use crate::backend::PyBulletOptions;
use crate::faithful::FaithfulParts;
use crate::friction::{self, BulletFriction};
use crate::python::BACKEND;
use crate::servo::{JointServo, ServoMode};
use crate::urdf;
use rat_core::error::BackendError;
use rat_core::leg::{Leg, NUM_JOINTS};
use rat_core::model::BodyModel;
use rat_core::nalgebra::UnitQuaternion;
use rat_core::scene::CompiledScene;
use rat_core::spec::{Friction, TerrainShape};

/// A static terrain body besides the ground plane.
#[derive(Debug, Clone, PartialEq)]
pub struct TerrainBody {
    /// Its collision shape.
    pub shape: TerrainPrimitive,
    /// Position of its centre in the world (m).
    pub position_m: [f64; 3],
    /// Orientation, pybullet's order `x y z w`.
    pub orientation_xyzw: [f64; 4],
    /// Friction as Bullet takes it ([`friction::plan`]).
    pub friction: BulletFriction,
}

/// A terrain collision shape as `createCollisionShape` takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TerrainPrimitive {
    /// `GEOM_BOX` with `halfExtents` (m).
    Box {
        /// Half-extents (m).
        half_extents_m: [f64; 3],
    },
    /// `GEOM_CYLINDER` along local `z` with `radius` and `height` (m).
    Cylinder {
        /// Radius (m).
        radius_m: f64,
        /// Full length (m).
        height_m: f64,
    },
}

/// A robot link whose friction the backend sets after loading the URDF.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotLink {
    /// The base (the trunk), link `-1`.
    Base,
    /// The child link of servo joint `j` (crate-wide order).
    Joint(usize),
    /// The fixed foot link of a leg (index `Leg::index`).
    Foot(usize),
    /// The child link of passive joint `k` (index into `RobotModel::passive_joints`).
    Passive(usize),
}

/// A scene compiled for Bullet: the URDF text of the robot, the terrain as primitives, the
/// per-object friction values that reproduce the spec's pair rule, the joint order and the servo
/// table, with the options every simulation runs with. Plain data: the in-process backend builds
/// its pybullet client from it, and a worker process receives it over its pipe (nothing in the
/// worker parses a spec or compiles a robot).
#[derive(Debug, Clone, PartialEq)]
pub struct PyBulletModel {
    /// Solver, servo and contact options.
    pub options: PyBulletOptions,
    /// Physics timestep (s): the scene's.
    pub timestep_s: f64,
    /// Gravity along `-z` (m/s^2).
    pub gravity_mps2: f64,
    /// The robot's URDF ([`urdf::robot_urdf`]).
    pub urdf: String,
    /// Friction of the ground plane at `z = 0`.
    pub ground: BulletFriction,
    /// The obstacles, in the terrain spec's order.
    pub terrain: Vec<TerrainBody>,
    /// Robot link frictions, in the order they are set.
    pub link_frictions: Vec<(RobotLink, BulletFriction)>,
    /// URDF names of the servo joints, crate-wide order.
    pub joint_names: [String; NUM_JOINTS],
    /// URDF names of the fixed joints of the feet, LF, RF, LH, RH.
    pub foot_joints: [String; 4],
    /// The servo of each joint.
    pub servos: [JointServo; NUM_JOINTS],
    /// Trunk mass (kg), checked against what pybullet loads.
    pub trunk_mass_kg: f64,
    /// IMU site in the trunk frame (m).
    pub imu_position_m: [f64; 3],
    /// The faithful twin's passive joints, tendons and contact softness ([`crate::faithful`]);
    /// `None` for the rigid twin.
    pub faithful: Option<FaithfulParts>,
}

fn build_err(message: String) -> BackendError {
    BackendError::Build {
        backend: BACKEND.into(),
        message,
    }
}

impl PyBulletModel {
    /// Compiles `scene` for Bullet with `options` (no pybullet call).
    ///
    /// # Errors
    /// [`BackendError::Invalid`] for an option out of its range; [`BackendError::Unsupported`] for
    /// the faithful twin with [`ServoMode::ImplicitPd`] (Bullet's motor cannot carry the tendon's
    /// torque on the reel) or a passive joint about another axis than `+y`;
    /// [`BackendError::Build`] when the
    /// terrain's frictions cannot be combined by Bullet as the spec's rule says, or the robot is
    /// not a tree the URDF can express.
    pub fn compile(
        scene: &CompiledScene,
        options: PyBulletOptions,
    ) -> Result<PyBulletModel, BackendError> {
        options.validate()?;
        let model = scene.model();
        let mut faithful = crate::faithful::compile(model)?;
        let mut options = options;
        if let Some(c) = crate::contact::model_compliance(
            scene.robot().contact.model,
            model.total_mass_kg() / 4.0,
            scene.timestep_s(),
        )? {
            // The spec's contact model replaces the faithful twin's mapped softness; options that
            // set their own compliance (measurements) still win.
            if let Some(f) = faithful.as_mut() {
                f.contact = None;
            }
            options.contact_compliance = options.contact_compliance.or(c);
        }
        if faithful.is_some() && options.servo == ServoMode::ImplicitPd {
            return Err(BackendError::Unsupported {
                backend: BACKEND.into(),
                part: "servo mode implicit_pd with the faithful twin (Bullet's position motor cannot carry the tendon's torque on the reel servo; use emulated or explicit_torque)".into(),
            });
        }
        // Friction classes: robot links (body, foot), terrain bodies (ground, obstacles).
        let mut robot_classes: Vec<Friction> = vec![];
        let class_of = |f: Friction, v: &mut Vec<Friction>| -> usize {
            v.iter().position(|x| *x == f).unwrap_or_else(|| {
                v.push(f);
                v.len() - 1
            })
        };
        let link_friction = |b: &BodyModel| {
            b.geoms
                .iter()
                .find(|g| g.collide && g.foot.is_none())
                .map(|g| g.friction)
        };
        let body_class: Vec<Option<usize>> = model
            .bodies
            .iter()
            .map(|b| link_friction(b).map(|f| class_of(f, &mut robot_classes)))
            .collect();
        let foot_class: Vec<usize> = model
            .feet
            .iter()
            .map(|f| {
                class_of(
                    model.bodies[f.body].geoms[f.geom].friction,
                    &mut robot_classes,
                )
            })
            .collect();
        let terrain = scene.terrain();
        let mut terrain_frictions = vec![terrain.friction];
        terrain_frictions.extend(
            terrain
                .obstacles
                .iter()
                .map(|o| o.friction_or(terrain.friction)),
        );
        let plan = friction::plan_with(
            &robot_classes,
            &terrain_frictions,
            scene.robot().friction_combine(),
        )
        .map_err(|e| build_err(format!("terrain `{}`: {e}", terrain.name)))?;
        let obstacles = terrain
            .obstacles
            .iter()
            .enumerate()
            .map(|(k, o)| {
                let q = UnitQuaternion::from_rotation_matrix(&o.rotation());
                TerrainBody {
                    shape: match o.shape {
                        TerrainShape::Box { half_extents_m } => {
                            TerrainPrimitive::Box { half_extents_m }
                        }
                        TerrainShape::Cylinder {
                            radius_m,
                            half_length_m,
                        } => TerrainPrimitive::Cylinder {
                            radius_m,
                            height_m: 2.0 * half_length_m,
                        },
                    },
                    position_m: o.position_m,
                    orientation_xyzw: [q.i, q.j, q.k, q.w],
                    friction: plan.terrain[k + 1],
                }
            })
            .collect();
        let mut link_frictions = vec![];
        for (b, class) in body_class.iter().enumerate() {
            let body = &model.bodies[b];
            let link = match (b, body.joint, body.passive_joint) {
                (0, _, _) => RobotLink::Base,
                (_, Some(j), _) => RobotLink::Joint(j),
                (_, None, Some(p)) => RobotLink::Passive(p),
                (_, None, None) => {
                    return Err(build_err(format!("body {} has no joint", body.name)));
                }
            };
            if let Some(k) = class {
                link_frictions.push((link, plan.robot[*k]));
            }
        }
        for (leg, k) in foot_class.iter().enumerate() {
            link_frictions.push((RobotLink::Foot(leg), plan.robot[*k]));
        }
        let servos = (0..NUM_JOINTS)
            .map(|j| {
                JointServo::of(model, j)
                    .ok_or_else(|| build_err(format!("the model has no servo joint {j}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        if model.joints.len() != NUM_JOINTS {
            return Err(build_err(format!(
                "the model has {} joints, the robot {NUM_JOINTS}",
                model.joints.len()
            )));
        }
        let mut foot_joints: [String; 4] = Default::default();
        for leg in Leg::ALL {
            foot_joints[leg.index()] = format!("{}_fixed", urdf::foot_link_name(model, leg));
        }
        Ok(PyBulletModel {
            options,
            timestep_s: scene.timestep_s(),
            gravity_mps2: model.gravity_mps2,
            urdf: urdf::robot_urdf(model)?,
            ground: plan.terrain[0],
            terrain: obstacles,
            link_frictions,
            joint_names: std::array::from_fn(|j| model.joints[j].name.clone()),
            foot_joints,
            servos: std::array::from_fn(|j| servos[j]),
            trunk_mass_kg: model.bodies[0].mass_kg,
            imu_position_m: model.imu_position.into(),
            faithful,
        })
    }
}
