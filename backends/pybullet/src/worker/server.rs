//! The worker process's side of the protocol.

use super::codec::{In, Out, protocol_error, read_frame, write_frame};
use super::{
    OP_BODY_POSES, OP_CONTACT_POINTS, OP_INIT, OP_QUIT, OP_RAW_STEP, OP_RESET, OP_RESTORE,
    OP_SENSORS, OP_SNAPSHOT, OP_STEP,
};
use crate::backend::{BodyLink, PyBulletBackend, PyBulletSnapshot};
use crate::python::BACKEND;
use rat_core::backend::{InitialState, PhysicsBackend};
use rat_core::error::BackendError;
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::collections::HashMap;
use std::io::{BufReader, BufWriter};
use std::sync::Arc;

/// Upper bound on the bodies a pose request may list (the faithful twin has 17).
const MAX_BODIES: usize = 1024;

/// The worker's main loop on stdin/stdout; returns the process exit code (0 after `QUIT` or when
/// the parent goes away, 2 when stdout cannot be claimed).
pub fn serve() -> i32 {
    let out = match crate::stdio::claim_stdout() {
        Ok(Some(f)) => f,
        Ok(None) | Err(_) => {
            eprintln!("rat-pybullet worker: cannot claim stdout for the protocol");
            return 2;
        }
    };
    let mut w = BufWriter::new(out);
    let mut r = BufReader::new(std::io::stdin().lock());
    let mut backend: Option<PyBulletBackend> = None;
    let mut snapshots: HashMap<u32, PyBulletSnapshot> = HashMap::new();
    let mut next_handle = 1u32;
    let mut buf = Vec::new();
    let mut poses = Vec::new();
    let mut points = Vec::new();
    loop {
        let op = match read_frame(&mut r, &mut buf) {
            Ok(op) => op,
            Err(_) => return 0,
        };
        let mut reply = Out::default();
        let mut input = In(&buf);
        let result = (|| -> Result<(), BackendError> {
            let dropped = input.u32().map_err(protocol_error)?;
            for _ in 0..dropped {
                snapshots.remove(&input.u32().map_err(protocol_error)?);
            }
            if op == OP_INIT {
                let model = input.model().map_err(protocol_error)?;
                backend = Some(PyBulletBackend::from_model(Arc::new(model))?);
                return Ok(());
            }
            if op == OP_QUIT {
                return Ok(());
            }
            let b = backend
                .as_mut()
                .ok_or_else(|| protocol_error("request before INIT".into()))?;
            match op {
                OP_RESET => {
                    let v = input.f64s::<23>().map_err(protocol_error)?;
                    let initial = InitialState {
                        body_position_m: Vector3::new(v[0], v[1], v[2]),
                        body_orientation: UnitQuaternion::new_unchecked(Quaternion::new(
                            v[3], v[4], v[5], v[6],
                        )),
                        joint_angles: std::array::from_fn(|j| v[7 + j]),
                        joint_targets: std::array::from_fn(|j| v[15 + j]),
                    };
                    b.reset(&initial)?;
                    reply.frame(&b.sensors()?);
                }
                OP_STEP => {
                    let t = input.f64s::<NUM_JOINTS>().map_err(protocol_error)?;
                    b.set_joint_targets(&t);
                    b.step()?;
                    reply.frame(&b.sensors()?);
                }
                OP_RAW_STEP => b.raw_step()?,
                OP_SENSORS => reply.frame(&b.sensors()?),
                OP_SNAPSHOT => {
                    let s = b.snapshot()?;
                    snapshots.insert(next_handle, s);
                    reply.u32(next_handle);
                    next_handle = next_handle.wrapping_add(1).max(1);
                }
                OP_RESTORE => {
                    let h = input.u32().map_err(protocol_error)?;
                    let s = snapshots.get(&h).ok_or_else(|| BackendError::Snapshot {
                        backend: BACKEND.into(),
                        message: format!("unknown worker snapshot {h}"),
                    })?;
                    b.restore(s)?;
                    reply.frame(&b.sensors()?);
                }
                OP_BODY_POSES => {
                    let n = input.u32().map_err(protocol_error)? as usize;
                    if n > MAX_BODIES {
                        return Err(protocol_error(format!(
                            "{n} bodies asked for, at most {MAX_BODIES}"
                        )));
                    }
                    let mut links = Vec::with_capacity(n);
                    for _ in 0..n {
                        let kind = input.u8().map_err(protocol_error)?;
                        let i = input.u32().map_err(protocol_error)? as usize;
                        links.push(match kind {
                            0 => BodyLink::Servo(i),
                            1 => BodyLink::Passive(i),
                            k => return Err(protocol_error(format!("unknown body link {k}"))),
                        });
                    }
                    b.read_link_poses(&links, &mut poses)?;
                    reply.u32(poses.len() as u32);
                    for p in &poses {
                        let (t, q) = (p.translation.vector, p.rotation.quaternion());
                        reply.f64s(&[t.x, t.y, t.z, q.w, q.i, q.j, q.k]);
                    }
                }
                OP_CONTACT_POINTS => {
                    b.read_contact_points(&mut points)?;
                    reply.u32(points.len() as u32);
                    for p in &points {
                        reply.f64s(&[p.x, p.y, p.z]);
                    }
                }
                other => return Err(protocol_error(format!("unknown op {other}"))),
            }
            Ok(())
        })();
        let written = match result {
            Ok(()) => write_frame(&mut w, 0, &reply.0),
            Err(e) => {
                let mut err = Out::default();
                err.error(&e);
                write_frame(&mut w, 1, &err.0)
            }
        };
        if written.is_err() || op == OP_QUIT {
            return 0;
        }
    }
}
