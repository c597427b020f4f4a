//! The canonical conformance scenes ([`rat_core::canonical`]) built natively in Bullet, with the
//! robot backend's solver settings (Dantzig LCP, the default iteration count), every body's default
//! linear and angular damping switched off, and pair friction equal to the scene's coefficient
//! (Bullet multiplies the two objects' values: the slope carries 1).

use crate::backend::{PyBulletBackend, PyBulletOptions, configure_engine};
use crate::client::{Client, engine_err};
use crate::contact::Calibration;
use crate::python::{BACKEND, with_python};
use crate::stdio::with_c_stdout_on_stderr;
use pyo3::prelude::*;
use pyo3::types::PyModule;
use rat_core::canonical::{
    BodySample, CanonicalBackend, CanonicalScene, ContactBody, ContactSceneSpec,
};
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::ffi::CString;

/// Builds one scene in client `cid`, steps it `n` times and returns one row per sample:
/// `t, x, y, z, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz` (COM pose and velocity, world frame).
const SCENE_PY: &str = r#"
def run(p, cid, kind, a, g, dt, n):
    p.setGravity(0, 0, -g, physicsClientId=cid)
    link = -1
    if kind == "free_fall":
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=a["half_extents_m"], physicsClientId=cid)
        body = p.createMultiBody(a["mass_kg"], shape, basePosition=[0, 0, a["height_m"]], physicsClientId=cid)
        p.setCollisionFilterGroupMask(body, -1, 0, 0, physicsClientId=cid)
    elif kind == "pendulum":
        # The link frame (and so the hinge) sits at the pivot; the bob, its collision sphere and
        # its centre of mass hang length_m below it.
        bob = [0, 0, -a["length_m"]]
        sphere = p.createCollisionShape(p.GEOM_SPHERE, radius=a["bob_radius_m"], collisionFramePosition=bob, physicsClientId=cid)
        body = p.createMultiBody(0, -1, basePosition=[0, 0, a["pivot_height_m"]],
            linkMasses=[a["mass_kg"]], linkCollisionShapeIndices=[sphere], linkVisualShapeIndices=[-1],
            linkPositions=[[0, 0, 0]], linkOrientations=[[0, 0, 0, 1]],
            linkInertialFramePositions=[bob], linkInertialFrameOrientations=[[0, 0, 0, 1]],
            linkParentIndices=[0], linkJointTypes=[p.JOINT_REVOLUTE], linkJointAxis=[[0, 1, 0]],
            physicsClientId=cid)
        p.setCollisionFilterGroupMask(body, 0, 0, 0, physicsClientId=cid)
        p.setJointMotorControl2(body, 0, p.VELOCITY_CONTROL, force=0, physicsClientId=cid)
        p.changeDynamics(body, 0, jointDamping=0, physicsClientId=cid)
        p.resetJointState(body, 0, a["initial_angle_rad"], 0, physicsClientId=cid)
        link = 0
    elif kind == "contact":
        import math
        s = math.radians(a["slope_deg"])
        q = p.getQuaternionFromEuler([0, s, 0])
        n_ = [math.sin(s), 0, math.cos(s)]
        thick = 0.05
        slab = p.createCollisionShape(p.GEOM_BOX, halfExtents=[5, 5, thick], physicsClientId=cid)
        ground = p.createMultiBody(0, slab, basePosition=[-thick * n_[0], 0, -thick * n_[2]], baseOrientation=q, physicsClientId=cid)
        p.changeDynamics(ground, -1, lateralFriction=1.0, spinningFriction=0, rollingFriction=0, physicsClientId=cid)
        if a["step_h"] > 0:
            h = a["step_h"] / 2
            box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5, 0.5, h], physicsClientId=cid)
            step = p.createMultiBody(0, box, basePosition=[a["step_x"] + 0.5, 0, h], physicsClientId=cid)
            p.changeDynamics(step, -1, lateralFriction=1.0, spinningFriction=0, rollingFriction=0, physicsClientId=cid)
        d = a["dims"]
        if a["shape"] == "sphere":
            shape = p.createCollisionShape(p.GEOM_SPHERE, radius=d[0], physicsClientId=cid)
        elif a["shape"] == "box":
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=d, physicsClientId=cid)
        else:
            shape = p.createCollisionShape(p.GEOM_CAPSULE, radius=d[0], height=2 * d[1],
                collisionFrameOrientation=p.getQuaternionFromEuler([0, math.pi / 2, 0]), physicsClientId=cid)
        body = p.createMultiBody(a["mass"], shape, basePosition=a["pos"], baseOrientation=q, physicsClientId=cid)
        p.changeDynamics(body, -1, lateralFriction=a["mu"], spinningFriction=0, rollingFriction=0, physicsClientId=cid)
        if a["stiffness"] is not None:
            p.changeDynamics(body, -1, contactStiffness=a["stiffness"], contactDamping=a["damping"], physicsClientId=cid)
        if a["restitution"] > 0:
            p.changeDynamics(body, -1, restitution=a["restitution"], physicsClientId=cid)
            p.changeDynamics(ground, -1, restitution=1.0, physicsClientId=cid)
        p.resetBaseVelocity(body, a["vel"], [0, 0, 0], physicsClientId=cid)
    else:
        import math
        s = math.radians(a["slope_deg"])
        q = p.getQuaternionFromEuler([0, s, 0])
        n_ = [math.sin(s), 0, math.cos(s)]
        thick = 0.05
        slab = p.createCollisionShape(p.GEOM_BOX, halfExtents=[5, 5, thick], physicsClientId=cid)
        slope = p.createMultiBody(0, slab, basePosition=[-thick * n_[0], 0, 1 - thick * n_[2]], baseOrientation=q, physicsClientId=cid)
        p.changeDynamics(slope, -1, lateralFriction=1.0, spinningFriction=0, rollingFriction=0, physicsClientId=cid)
        h = a["half_extents_m"]
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=h, physicsClientId=cid)
        pos = [h[2] * n_[0], 0, 1 + h[2] * n_[2]]
        body = p.createMultiBody(a["mass_kg"], shape, basePosition=pos, baseOrientation=q, physicsClientId=cid)
        p.changeDynamics(body, -1, lateralFriction=a["friction"], spinningFriction=0, rollingFriction=0, physicsClientId=cid)
        v = a["initial_speed_mps"]
        p.resetBaseVelocity(body, [v * math.cos(s), 0, -v * math.sin(s)], [0, 0, 0], physicsClientId=cid)
    p.changeDynamics(body, link, linearDamping=0, angularDamping=0, physicsClientId=cid)
    def sample(t):
        if link < 0:
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            lin, ang = p.getBaseVelocity(body, physicsClientId=cid)
        else:
            st = p.getLinkState(body, link, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=cid)
            pos, orn, lin, ang = st[0], st[1], st[6], st[7]
        return (t, *pos, *lin, *orn, *ang)
    out = [sample(0.0)]
    for k in range(n):
        p.stepSimulation(physicsClientId=cid)
        out.append(sample((k + 1) * dt))
    return out
"#;

fn build_err(message: String) -> BackendError {
    BackendError::Build {
        backend: BACKEND.into(),
        message,
    }
}

/// The arguments of a contact scene for the Python builder: the scene's normal contact as the
/// body's `contactStiffness`/`contactDamping` with the body's mass as the effective mass
/// ([`crate::contact::compliance`]; `None`: Bullet's rigid contact), the pair friction on the body
/// (the ground and the step carry 1: Bullet multiplies).
///
/// # Errors
/// [`BackendError::Unsupported`] for a rigid contact with another error reduction than Bullet's.
fn contact_args(c: &ContactSceneSpec, h: f64, cal: &Calibration) -> Result<String, BackendError> {
    let compliance = crate::contact::compliance_with(&c.normal, c.mass_kg, h, cal)?;
    let (shape, dims) = match c.body {
        ContactBody::Sphere { radius_m } => ("sphere", vec![radius_m]),
        ContactBody::Box { half_extents_m } => ("box", half_extents_m.to_vec()),
        ContactBody::CapsuleX {
            radius_m,
            half_length_m,
        } => ("capsule", vec![radius_m, half_length_m]),
    };
    Ok(serde_json::json!({
        "shape": shape,
        "dims": dims,
        "mass": c.mass_kg,
        "mu": c.friction,
        "slope_deg": c.slope_deg,
        "step_h": c.step_height_m,
        "step_x": c.step_x_m,
        "pos": c.position_m,
        "vel": c.velocity_mps,
        "stiffness": compliance.map(|k| k.stiffness_n_per_m),
        "damping": compliance.map(|k| k.damping_ns_per_m),
        "restitution": compliance.map_or(0.0, |k| k.restitution),
    })
    .to_string())
}

impl CanonicalBackend for PyBulletBackend {
    fn engine_name() -> &'static str {
        BACKEND
    }

    fn simulate(
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Result<Vec<BodySample>, BackendError> {
        rat_core::canonical::check_simulate_arguments(
            BACKEND,
            gravity_mps2,
            timestep_s,
            duration_s,
        )?;
        run(
            scene,
            gravity_mps2,
            timestep_s,
            duration_s,
            &crate::contact::CALIBRATION,
        )
    }
}

/// A contact scene under the calibration `cal` (the fit's knobs), as
/// [`CanonicalBackend::simulate`] runs it with [`crate::contact::CALIBRATION`].
///
/// # Errors
/// As [`CanonicalBackend::simulate`].
pub fn simulate_contact_with(
    c: &ContactSceneSpec,
    gravity_mps2: f64,
    timestep_s: f64,
    cal: &Calibration,
) -> Result<Vec<BodySample>, BackendError> {
    rat_core::canonical::check_simulate_arguments(BACKEND, gravity_mps2, timestep_s, c.duration_s)?;
    run(
        &CanonicalScene::Contact(*c),
        gravity_mps2,
        timestep_s,
        c.duration_s,
        cal,
    )
}

fn run(
    scene: &CanonicalScene,
    gravity_mps2: f64,
    timestep_s: f64,
    duration_s: f64,
    cal: &Calibration,
) -> Result<Vec<BodySample>, BackendError> {
    {
        let mut gravity_mps2 = gravity_mps2;
        let (kind, args) = match scene {
            CanonicalScene::Contact(c) => {
                gravity_mps2 *= c.gravity_scale;
                ("contact", Ok(contact_args(c, timestep_s, cal)?))
            }
            CanonicalScene::FreeFall(s) => ("free_fall", serde_json::to_string(s)),
            CanonicalScene::Pendulum(s) => ("pendulum", serde_json::to_string(s)),
            CanonicalScene::SlidingBox(s) => ("sliding_box", serde_json::to_string(s)),
        };
        let args = args.map_err(|e| build_err(e.to_string()))?;
        let n = (duration_s / timestep_s).round() as usize;
        let options = PyBulletOptions::default();
        let rows: Vec<Vec<f64>> = with_python(|py| -> Result<Vec<Vec<f64>>, BackendError> {
            let client = Client::connect(py)?;
            configure_engine(py, &client, timestep_s, &options)?;
            let err = engine_err("canonical scene");
            let code = CString::new(SCENE_PY).map_err(|e| build_err(e.to_string()))?;
            let module = PyModule::from_code(py, &code, c"rat_canonical.py", c"rat_canonical")
                .map_err(&err)?;
            let json = py.import("json").map_err(&err)?;
            let a = json.call_method1("loads", (args,)).map_err(&err)?;
            let out = with_c_stdout_on_stderr(|| {
                module.getattr("run").and_then(|f| {
                    f.call1((
                        client.module.bind(py),
                        client.cid,
                        kind,
                        a,
                        gravity_mps2,
                        timestep_s,
                        n,
                    ))
                })
            })
            .map_err(&err)?;
            out.extract::<Vec<Vec<f64>>>().map_err(&err)
        })??;
        rows.iter()
            .map(|r| {
                if r.len() != 14 || !r.iter().all(|v| v.is_finite()) {
                    return Err(BackendError::Diverged {
                        backend: BACKEND.into(),
                        sim_time_s: r.first().copied().unwrap_or(f64::NAN),
                        reason: DivergenceReason::NonFinite {
                            quantity: "canonical body state".into(),
                        },
                    });
                }
                Ok(BodySample {
                    t: r[0],
                    position: Vector3::new(r[1], r[2], r[3]),
                    velocity: Vector3::new(r[4], r[5], r[6]),
                    orientation: UnitQuaternion::from_quaternion(Quaternion::new(
                        r[10], r[7], r[8], r[9],
                    )),
                    angular_velocity: Vector3::new(r[11], r[12], r[13]),
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::testing::CanonicalTolerances;

    rat_core::canonical_tests!(PyBulletBackend, CanonicalTolerances::default());
}
