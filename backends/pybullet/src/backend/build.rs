//! A [`PyBulletModel`] built in a fresh pybullet client: the terrain, the robot from its URDF
//! text, frictions, dynamics and the servos' fixed arguments.

use super::{Dynamic, NEXT_UID, PyBulletBackend, PyBulletOptions, quat_from_pb};
use crate::backend::ConstraintSolver;
use crate::client::{Client, engine_err, kwargs};
use crate::faithful::MAX_PASSIVE;
use crate::friction::BulletFriction;
use crate::model::{PyBulletModel, RobotLink, TerrainPrimitive};
use crate::python::BACKEND;
use crate::servo::ServoMode;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use rat_core::backend::SensorFrame;
use rat_core::error::BackendError;
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::Vector3;
use std::sync::Arc;
use std::sync::atomic::Ordering;

fn build_err(message: impl Into<String>) -> BackendError {
    BackendError::Build {
        backend: BACKEND.into(),
        message: message.into(),
    }
}

impl PyBulletBackend {
    /// Builds `model` in a fresh client, in the order of pybullet calls every build of this
    /// crate has made (the engine's state depends on it).
    pub(super) fn build(
        py: Python<'_>,
        model: Arc<PyBulletModel>,
    ) -> Result<PyBulletBackend, BackendError> {
        let m = &*model;
        let options = m.options;
        let client = Client::connect(py)?;
        let dt = m.timestep_s;
        configure_engine(py, &client, dt, &options)?;
        client.call_kw(
            py,
            "setGravity",
            (0.0, 0.0, -m.gravity_mps2),
            &kwargs!(py;)?,
        )?;

        // Terrain: a plane at z = 0 and one static body per obstacle.
        let c = client.c;
        let set_friction = |body: i32, link: i32, f: &BulletFriction| -> Result<(), BackendError> {
            client.call_kw(
                py,
                "changeDynamics",
                (body, link),
                &kwargs!(py; "lateralFriction" => f.lateral, "spinningFriction" => f.spinning, "rollingFriction" => f.rolling, "restitution" => 0.0)?,
            )?;
            Ok(())
        };
        let plane_shape = client.call_kw(
            py,
            "createCollisionShape",
            (c.geom_plane,),
            &kwargs!(py; "planeNormal" => [0.0, 0.0, 1.0])?,
        )?;
        let plane: i32 = client
            .call_kw(
                py,
                "createMultiBody",
                (),
                &kwargs!(py; "baseMass" => 0.0, "baseCollisionShapeIndex" => plane_shape)?,
            )?
            .extract()
            .map_err(engine_err("createMultiBody"))?;
        set_friction(plane, -1, &m.ground)?;
        for o in &m.terrain {
            let shape = match o.shape {
                TerrainPrimitive::Box { half_extents_m } => client.call_kw(
                    py,
                    "createCollisionShape",
                    (c.geom_box,),
                    &kwargs!(py; "halfExtents" => half_extents_m)?,
                )?,
                TerrainPrimitive::Cylinder { radius_m, height_m } => client.call_kw(
                    py,
                    "createCollisionShape",
                    (c.geom_cylinder,),
                    &kwargs!(py; "radius" => radius_m, "height" => height_m)?,
                )?,
            };
            let body: i32 = client
                .call_kw(
                    py,
                    "createMultiBody",
                    (),
                    &kwargs!(py; "baseMass" => 0.0, "baseCollisionShapeIndex" => shape, "basePosition" => o.position_m, "baseOrientation" => o.orientation_xyzw)?,
                )?
                .extract()
                .map_err(engine_err("createMultiBody"))?;
            set_friction(body, -1, &o.friction)?;
        }

        // The robot.
        let robot = client.load_urdf_text(py, &m.urdf, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0])?;
        let n: i32 = client
            .call_kw(py, "getNumJoints", (robot,), &kwargs!(py;)?)?
            .extract()
            .map_err(engine_err("getNumJoints"))?;
        let mut names = std::collections::HashMap::new();
        for i in 0..n {
            let info = client.call_kw(py, "getJointInfo", (robot, i), &kwargs!(py;)?)?;
            let name: Vec<u8> = info
                .get_item(1)
                .and_then(|v| v.extract())
                .map_err(engine_err("getJointInfo"))?;
            names.insert(String::from_utf8_lossy(&name).into_owned(), i);
        }
        let index = |name: &str| {
            names
                .get(name)
                .copied()
                .ok_or_else(|| build_err(format!("the loaded URDF has no joint `{name}`")))
        };
        let mut joint_ids = [0; NUM_JOINTS];
        for (id, name) in joint_ids.iter_mut().zip(&m.joint_names) {
            *id = index(name)?;
        }
        let mut foot_links = [0; 4];
        for (link, name) in foot_links.iter_mut().zip(&m.foot_joints) {
            *link = index(name)?;
        }
        let passive_ids = match &m.faithful {
            Some(f) => f
                .passive
                .iter()
                .map(|p| index(&p.name))
                .collect::<Result<Vec<i32>, _>>()?,
            None => vec![],
        };
        // No base damping (MuJoCo has none), no joint damping (in the servo law), no speed cap.
        client.call_kw(
            py,
            "changeDynamics",
            (robot, -1),
            &kwargs!(py; "linearDamping" => 0.0, "angularDamping" => 0.0)?,
        )?;
        for (link, f) in &m.link_frictions {
            let link = match *link {
                RobotLink::Base => -1,
                RobotLink::Joint(j) => joint_ids[j],
                RobotLink::Foot(leg) => foot_links[leg],
                RobotLink::Passive(k) => *passive_ids
                    .get(k)
                    .ok_or_else(|| build_err(format!("no passive joint {k}")))?,
            };
            set_friction(robot, link, f)?;
        }
        for &j in &joint_ids {
            client.call_kw(
                py,
                "changeDynamics",
                (robot, j),
                &kwargs!(py; "jointDamping" => 0.0, "maxJointVelocity" => 1000.0)?,
            )?;
        }
        let faithful = super::faithful::configure(py, &client, robot, m, &passive_ids, &joint_ids)?;
        let compliance = options
            .contact_compliance
            .or(m.faithful.as_ref().and_then(|f| f.contact));
        if let Some(cc) = compliance {
            for link in -1..n {
                client.call_kw(
                    py,
                    "changeDynamics",
                    (robot, link),
                    &kwargs!(py; "contactStiffness" => cc.stiffness_n_per_m, "contactDamping" => cc.damping_ns_per_m)?,
                )?;
                if cc.restitution > 0.0 {
                    client.call_kw(
                        py,
                        "changeDynamics",
                        (robot, link),
                        &kwargs!(py; "restitution" => cc.restitution)?,
                    )?;
                }
            }
        }
        let servos = &m.servos;
        let joints = PyTuple::new(py, joint_ids).map_err(engine_err("joint tuple"))?;
        if options.servo == ServoMode::ExplicitTorque {
            for (j, &link) in joint_ids.iter().enumerate() {
                let info = client.call_kw(py, "getDynamicsInfo", (robot, link), &kwargs!(py;)?)?;
                let diag: [f64; 3] = info
                    .get_item(2)
                    .and_then(|v| v.extract())
                    .map_err(engine_err("getDynamicsInfo"))?;
                let orn: [f64; 4] = info
                    .get_item(4)
                    .and_then(|v| v.extract())
                    .map_err(engine_err("getDynamicsInfo"))?;
                let axis = quat_from_pb(orn) * Vector3::y();
                if (axis - Vector3::y()).norm() > 1e-9 {
                    return Err(build_err(format!(
                        "joint {}: the link's principal frame does not keep +y",
                        m.joint_names[j]
                    )));
                }
                let boosted = [diag[0], diag[1] + servos[j].armature, diag[2]];
                client.call_kw(
                    py,
                    "changeDynamics",
                    (robot, link),
                    &kwargs!(py; "localInertiaDiagonal" => boosted)?,
                )?;
            }
            let zeros = [0.0; NUM_JOINTS];
            client.call_kw(
                py,
                "setJointMotorControlArray",
                (robot, &joints, c.velocity_control),
                &kwargs!(py; "targetVelocities" => zeros, "forces" => zeros)?,
            )?;
        }
        // pybullet's base frame is the base link's inertial frame: keep it to convert poses.
        let info = client.call_kw(py, "getDynamicsInfo", (robot, -1), &kwargs!(py;)?)?;
        let com_position: [f64; 3] = info
            .get_item(3)
            .and_then(|v| v.extract())
            .map_err(engine_err("getDynamicsInfo"))?;
        let com_orn: [f64; 4] = info
            .get_item(4)
            .and_then(|v| v.extract())
            .map_err(engine_err("getDynamicsInfo"))?;
        let mass: f64 = info
            .get_item(0)
            .and_then(|v| v.extract())
            .map_err(engine_err("getDynamicsInfo"))?;
        if (mass - m.trunk_mass_kg).abs() > 1e-9 {
            return Err(build_err(format!(
                "pybullet loaded a trunk of {mass} kg, the model has {} kg",
                m.trunk_mass_kg
            )));
        }
        let rest_state: i32 = client
            .fns
            .save_state
            .bind(py)
            .call1((client.cid,))
            .and_then(|v| v.extract())
            .map_err(engine_err("saveState"))?;
        let gains: (Vec<f64>, Vec<f64>) = servos.iter().map(|s| s.implicit_gains(dt)).unzip();
        let implicit_gains = PyTuple::new(
            py,
            [PyTuple::new(py, gains.0), PyTuple::new(py, gains.1)]
                .into_iter()
                .collect::<PyResult<Vec<_>>>()
                .map_err(engine_err("gains"))?,
        )
        .map_err(engine_err("gains"))?;
        let forces = PyTuple::new(py, servos.iter().map(|s| s.torque_limit))
            .map_err(engine_err("forces"))?;
        let zeros = PyTuple::new(py, [0.0f64; NUM_JOINTS]).map_err(engine_err("zeros"))?;
        let imu = Vector3::from(m.imu_position_m);
        Ok(PyBulletBackend {
            uid: NEXT_UID.fetch_add(1, Ordering::Relaxed),
            client,
            robot,
            num_links: n,
            joint_ids,
            joints: joints.unbind(),
            foot_links,
            faithful,
            implicit_gains: implicit_gains.unbind(),
            forces: forces.unbind(),
            zeros: zeros.unbind(),
            dt,
            imu,
            com_position: Vector3::from(com_position),
            com_rotation: quat_from_pb(com_orn),
            rest_state,
            graveyard: Arc::default(),
            st: Dynamic {
                steps: 0,
                targets: [0.0; NUM_JOINTS],
                joints: [[0.0; 3]; NUM_JOINTS],
                passive: [[0.0; 3]; MAX_PASSIVE],
                passive_torque: [0.0; MAX_PASSIVE],
                tendon_reel_nm: [0.0; NUM_JOINTS],
                reaction_nm: [0.0; NUM_JOINTS],
                previous_qdot: [0.0; NUM_JOINTS],
                actuator: [0.0; NUM_JOINTS],
                frame: SensorFrame::default(),
                fresh: false,
                holding: false,
            },
            model,
        })
    }
}

/// Sets the timestep and the constraint solver of `options` on a fresh client (shared by the robot
/// backend and the canonical scenes, so both run the same solver).
pub(crate) fn configure_engine(
    py: Python<'_>,
    client: &Client,
    dt: f64,
    options: &PyBulletOptions,
) -> Result<(), BackendError> {
    client.call_kw(
        py,
        "setPhysicsEngineParameter",
        (),
        &kwargs!(py;
            "fixedTimeStep" => dt,
            "numSubSteps" => 0,
            "numSolverIterations" => options.solver_iterations,
            "deterministicOverlappingPairs" => 1,
        )?,
    )?;
    if options.constraint_solver == ConstraintSolver::Dantzig {
        let dantzig: i32 = client
            .module
            .bind(py)
            .getattr("CONSTRAINT_SOLVER_LCP_DANTZIG")
            .and_then(|v| v.extract())
            .map_err(engine_err("constants"))?;
        client.call_kw(
            py,
            "setPhysicsEngineParameter",
            (),
            &kwargs!(py; "constraintSolverType" => dantzig)?,
        )?;
    }
    Ok(())
}
