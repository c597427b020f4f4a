//! The worker protocol's encoding: little-endian frames, sensor frames, errors and the compiled
//! model (see the [module docs](super)).

use crate::backend::{ConstraintSolver, ContactCompliance, PyBulletOptions};
use crate::friction::BulletFriction;
use crate::model::{PyBulletModel, RobotLink, TerrainBody, TerrainPrimitive};
use crate::python::BACKEND;
use crate::servo::{JointServo, ServoMode};
use rat_core::backend::SensorFrame;
use rat_core::error::{BackendError, DivergenceReason};
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::io::{Read, Write};

#[derive(Default)]
pub(crate) struct Out(pub(crate) Vec<u8>);

impl Out {
    pub(crate) fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }
    pub(crate) fn str(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
    }
    pub(crate) fn frame(&mut self, f: &SensorFrame) {
        self.f64(f.sim_time_s);
        self.f64s(f.imu_velocity_body.as_slice());
        self.f64s(f.imu_gyro_body.as_slice());
        let q = f.orientation.quaternion();
        self.f64s(&[q.w, q.i, q.j, q.k]);
        self.f64s(f.imu_position_world.as_slice());
        self.f64s(&f.joint_positions);
        self.f64s(&f.joint_velocities);
        self.f64s(&f.joint_torques);
        match f.foot_contacts {
            Some(c) => {
                self.u8(1);
                self.u8(c
                    .iter()
                    .enumerate()
                    .fold(0u8, |m, (i, b)| m | (u8::from(*b) << i)));
            }
            None => {
                self.u8(0);
                self.u8(0);
            }
        }
    }
    pub(crate) fn error(&mut self, e: &BackendError) {
        match e {
            BackendError::Diverged {
                backend,
                sim_time_s,
                reason,
            } => {
                self.u8(0);
                self.str(backend);
                self.f64(*sim_time_s);
                match reason {
                    DivergenceReason::NonFinite { quantity } => {
                        self.u8(0);
                        self.str(quantity);
                    }
                    DivergenceReason::EngineWarning { message } => {
                        self.u8(1);
                        self.str(message);
                    }
                    DivergenceReason::OutOfBounds {
                        quantity,
                        value,
                        limit,
                    } => {
                        self.u8(2);
                        self.str(quantity);
                        self.f64(*value);
                        self.f64(*limit);
                    }
                }
            }
            BackendError::MissingDependency {
                backend,
                what,
                install,
            } => {
                self.u8(1);
                self.str(backend);
                self.str(what);
                self.str(install);
            }
            BackendError::VersionMismatch {
                backend,
                expected,
                found,
                install,
            } => {
                self.u8(2);
                self.str(backend);
                self.str(expected);
                self.str(found);
                self.str(install);
            }
            BackendError::Build { backend, message } => {
                self.u8(3);
                self.str(backend);
                self.str(message);
            }
            BackendError::Engine { backend, message } => {
                self.u8(4);
                self.str(backend);
                self.str(message);
            }
            BackendError::Snapshot { backend, message } => {
                self.u8(5);
                self.str(backend);
                self.str(message);
            }
            BackendError::Invalid {
                backend,
                field,
                value,
                reason,
            } => {
                self.u8(6);
                self.str(backend);
                self.str(field);
                self.str(value);
                self.str(reason);
            }
            BackendError::Unsupported { backend, part } => {
                self.u8(7);
                self.str(backend);
                self.str(part);
            }
        }
    }

    fn friction(&mut self, f: &BulletFriction) {
        self.f64s(&[f.lateral, f.spinning, f.rolling]);
    }

    /// The compiled model of an `INIT` request (see the module docs).
    pub(crate) fn model(&mut self, m: &PyBulletModel) {
        let o = &m.options;
        self.u8(servo_code(o.servo));
        self.u32(o.solver_iterations);
        self.u8(u8::from(o.constraint_solver == ConstraintSolver::Dantzig));
        match o.contact_compliance {
            None => self.u8(0),
            Some(c) => {
                self.u8(1);
                self.f64(c.stiffness_n_per_m);
                self.f64(c.damping_ns_per_m);
                self.f64(c.restitution);
            }
        }
        self.f64(m.timestep_s);
        self.f64(m.gravity_mps2);
        self.str(&m.urdf);
        self.friction(&m.ground);
        self.u32(m.terrain.len() as u32);
        for t in &m.terrain {
            match t.shape {
                TerrainPrimitive::Box { half_extents_m } => {
                    self.u8(0);
                    self.f64s(&half_extents_m);
                }
                TerrainPrimitive::Cylinder { radius_m, height_m } => {
                    self.u8(1);
                    self.f64s(&[radius_m, height_m]);
                }
            }
            self.f64s(&t.position_m);
            self.f64s(&t.orientation_xyzw);
            self.friction(&t.friction);
        }
        self.u32(m.link_frictions.len() as u32);
        for (link, f) in &m.link_frictions {
            let (kind, index) = match *link {
                RobotLink::Base => (0, 0),
                RobotLink::Joint(j) => (1, j),
                RobotLink::Foot(leg) => (2, leg),
                RobotLink::Passive(k) => (3, k),
            };
            self.u8(kind);
            self.u32(index as u32);
            self.friction(f);
        }
        for name in m.joint_names.iter().chain(&m.foot_joints) {
            self.str(name);
        }
        for s in &m.servos {
            self.f64s(&[
                s.kp,
                s.kd,
                s.damping,
                s.torque_limit,
                s.armature,
                s.link_inertia,
            ]);
        }
        self.f64(m.trunk_mass_kg);
        self.f64s(&m.imu_position_m);
        self.faithful(m.faithful.as_ref());
    }
}

pub(crate) struct In<'a>(pub(crate) &'a [u8]);

pub(crate) type Decode<T> = Result<T, String>;

impl In<'_> {
    pub(crate) fn take(&mut self, n: usize) -> Decode<&[u8]> {
        if self.0.len() < n {
            return Err(format!(
                "truncated message: need {n} more bytes, have {}",
                self.0.len()
            ));
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }
    pub(crate) fn u8(&mut self) -> Decode<u8> {
        Ok(self.take(1)?[0])
    }
    pub(crate) fn u32(&mut self) -> Decode<u32> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    pub(crate) fn f64(&mut self) -> Decode<f64> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }
    pub(crate) fn f64s<const N: usize>(&mut self) -> Decode<[f64; N]> {
        let mut out = [0.0; N];
        for o in &mut out {
            *o = self.f64()?;
        }
        Ok(out)
    }
    pub(crate) fn str(&mut self) -> Decode<String> {
        let n = self.u32()? as usize;
        String::from_utf8(self.take(n)?.to_vec()).map_err(|e| format!("bad string: {e}"))
    }
    pub(crate) fn frame(&mut self) -> Decode<SensorFrame> {
        let sim_time_s = self.f64()?;
        let v = self.f64s::<3>()?;
        let g = self.f64s::<3>()?;
        let q = self.f64s::<4>()?;
        let p = self.f64s::<3>()?;
        let joint_positions = self.f64s::<NUM_JOINTS>()?;
        let joint_velocities = self.f64s::<NUM_JOINTS>()?;
        let joint_torques = self.f64s::<NUM_JOINTS>()?;
        let known = self.u8()?;
        let bits = self.u8()?;
        Ok(SensorFrame {
            sim_time_s,
            imu_velocity_body: Vector3::from(v),
            imu_gyro_body: Vector3::from(g),
            orientation: UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3])),
            imu_position_world: Vector3::from(p),
            joint_positions,
            joint_velocities,
            joint_torques,
            foot_contacts: (known == 1).then(|| std::array::from_fn(|i| bits & (1 << i) != 0)),
        })
    }
    pub(crate) fn error(&mut self) -> Decode<BackendError> {
        Ok(match self.u8()? {
            0 => {
                let backend = self.str()?;
                let sim_time_s = self.f64()?;
                let reason = match self.u8()? {
                    0 => DivergenceReason::NonFinite {
                        quantity: self.str()?,
                    },
                    1 => DivergenceReason::EngineWarning {
                        message: self.str()?,
                    },
                    _ => DivergenceReason::OutOfBounds {
                        quantity: self.str()?,
                        value: self.f64()?,
                        limit: self.f64()?,
                    },
                };
                BackendError::Diverged {
                    backend,
                    sim_time_s,
                    reason,
                }
            }
            1 => BackendError::MissingDependency {
                backend: self.str()?,
                what: self.str()?,
                install: self.str()?,
            },
            2 => BackendError::VersionMismatch {
                backend: self.str()?,
                expected: self.str()?,
                found: self.str()?,
                install: self.str()?,
            },
            3 => BackendError::Build {
                backend: self.str()?,
                message: self.str()?,
            },
            4 => BackendError::Engine {
                backend: self.str()?,
                message: self.str()?,
            },
            5 => BackendError::Snapshot {
                backend: self.str()?,
                message: self.str()?,
            },
            6 => BackendError::Invalid {
                backend: self.str()?,
                field: self.str()?,
                value: self.str()?,
                reason: self.str()?,
            },
            7 => BackendError::Unsupported {
                backend: self.str()?,
                part: self.str()?,
            },
            c => return Err(format!("unknown error code {c}")),
        })
    }

    fn friction(&mut self) -> Decode<BulletFriction> {
        let [lateral, spinning, rolling] = self.f64s::<3>()?;
        Ok(BulletFriction {
            lateral,
            spinning,
            rolling,
        })
    }

    fn count(&mut self, what: &str) -> Decode<usize> {
        let n = self.u32()? as usize;
        // Every entry takes more than one byte: a count beyond the rest is corrupt.
        if n > self.0.len() {
            return Err(format!("{n} {what} in a message of {} bytes", self.0.len()));
        }
        Ok(n)
    }

    /// The compiled model of an `INIT` request.
    pub(crate) fn model(&mut self) -> Decode<PyBulletModel> {
        let servo = servo_from(self.u8()?)?;
        let solver_iterations = self.u32()?;
        let constraint_solver = match self.u8()? {
            0 => ConstraintSolver::SequentialImpulse,
            _ => ConstraintSolver::Dantzig,
        };
        let contact_compliance = match self.u8()? {
            0 => None,
            _ => Some(ContactCompliance {
                stiffness_n_per_m: self.f64()?,
                damping_ns_per_m: self.f64()?,
                restitution: self.f64()?,
            }),
        };
        let options = PyBulletOptions {
            servo,
            contact_compliance,
            constraint_solver,
            solver_iterations,
        };
        let timestep_s = self.f64()?;
        let gravity_mps2 = self.f64()?;
        let urdf = self.str()?;
        let ground = self.friction()?;
        let n = self.count("obstacles")?;
        let mut terrain = Vec::with_capacity(n);
        for _ in 0..n {
            let shape = match self.u8()? {
                0 => TerrainPrimitive::Box {
                    half_extents_m: self.f64s::<3>()?,
                },
                1 => {
                    let [radius_m, height_m] = self.f64s::<2>()?;
                    TerrainPrimitive::Cylinder { radius_m, height_m }
                }
                c => return Err(format!("unknown terrain shape code {c}")),
            };
            terrain.push(TerrainBody {
                shape,
                position_m: self.f64s::<3>()?,
                orientation_xyzw: self.f64s::<4>()?,
                friction: self.friction()?,
            });
        }
        let n = self.count("link frictions")?;
        let mut link_frictions = Vec::with_capacity(n);
        for _ in 0..n {
            let kind = self.u8()?;
            let index = self.u32()? as usize;
            let link = match kind {
                0 => RobotLink::Base,
                1 if index < NUM_JOINTS => RobotLink::Joint(index),
                2 if index < 4 => RobotLink::Foot(index),
                3 if index < crate::faithful::MAX_PASSIVE => RobotLink::Passive(index),
                _ => return Err(format!("bad robot link {kind}/{index}")),
            };
            link_frictions.push((link, self.friction()?));
        }
        let mut joint_names: [String; NUM_JOINTS] = Default::default();
        for name in &mut joint_names {
            *name = self.str()?;
        }
        let mut foot_joints: [String; 4] = Default::default();
        for name in &mut foot_joints {
            *name = self.str()?;
        }
        let mut servos = [JointServo {
            kp: 0.0,
            kd: 0.0,
            damping: 0.0,
            torque_limit: 0.0,
            armature: 0.0,
            link_inertia: 0.0,
        }; NUM_JOINTS];
        for s in &mut servos {
            let [kp, kd, damping, torque_limit, armature, link_inertia] = self.f64s::<6>()?;
            *s = JointServo {
                kp,
                kd,
                damping,
                torque_limit,
                armature,
                link_inertia,
            };
        }
        Ok(PyBulletModel {
            options,
            timestep_s,
            gravity_mps2,
            urdf,
            ground,
            terrain,
            link_frictions,
            joint_names,
            foot_joints,
            servos,
            trunk_mass_kg: self.f64()?,
            imu_position_m: self.f64s::<3>()?,
            faithful: self.faithful()?,
        })
    }
}

pub(crate) fn write_frame(w: &mut impl Write, tag: u8, body: &[u8]) -> std::io::Result<()> {
    let mut head = [0u8; 5];
    head[..4].copy_from_slice(&(body.len() as u32).to_le_bytes());
    head[4] = tag;
    w.write_all(&head)?;
    w.write_all(body)?;
    w.flush()
}

pub(crate) fn read_frame(r: &mut impl Read, buf: &mut Vec<u8>) -> std::io::Result<u8> {
    let mut head = [0u8; 5];
    r.read_exact(&mut head)?;
    let len = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
    if len > super::MAX_FRAME_BYTES {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "a frame announces {len} bytes, more than the {} any request or reply has",
                super::MAX_FRAME_BYTES
            ),
        ));
    }
    buf.resize(len, 0);
    r.read_exact(buf)?;
    Ok(head[4])
}

pub(crate) fn servo_code(m: ServoMode) -> u8 {
    match m {
        ServoMode::Emulated => 0,
        ServoMode::ImplicitPd => 1,
        ServoMode::ExplicitTorque => 2,
    }
}

pub(crate) fn servo_from(code: u8) -> Decode<ServoMode> {
    match code {
        0 => Ok(ServoMode::Emulated),
        1 => Ok(ServoMode::ImplicitPd),
        2 => Ok(ServoMode::ExplicitTorque),
        c => Err(format!("unknown servo mode code {c}")),
    }
}

pub(crate) fn protocol_error(message: String) -> BackendError {
    BackendError::Engine {
        backend: BACKEND.into(),
        message: format!("worker protocol: {message}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_model_fits_a_frame_and_a_longer_frame_is_refused() {
        use rat_core::scene::CompiledScene;
        let mut largest = 0;
        for name in rat_core::spec::TerrainSpec::NAMES {
            let scene = CompiledScene::shipped(name).unwrap();
            let model = PyBulletModel::compile(&scene, Default::default()).unwrap();
            let mut o = Out::default();
            o.model(&model);
            largest = largest.max(o.0.len());
        }
        assert!(
            largest > 0 && largest * 16 < crate::worker::MAX_FRAME_BYTES,
            "{largest} bytes"
        );
        let mut garbled: &[u8] = &[0xff, 0xff, 0xff, 0xff, 0];
        let mut buf = Vec::new();
        let e = read_frame(&mut garbled, &mut buf).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert!(buf.capacity() < 1024, "nothing allocated for the garbage");
    }

    #[test]
    fn frames_and_errors_round_trip() {
        let f = SensorFrame {
            sim_time_s: 1.25,
            imu_velocity_body: Vector3::new(0.1, -0.2, 0.3),
            imu_gyro_body: Vector3::new(1.0, 2.0, -3.0),
            orientation: UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
            imu_position_world: Vector3::new(0.5, 0.0, 0.064),
            joint_positions: std::array::from_fn(|j| j as f64 * 0.1),
            joint_velocities: std::array::from_fn(|j| -(j as f64)),
            joint_torques: std::array::from_fn(|j| j as f64 * 1e-3),
            foot_contacts: Some([true, false, false, true]),
        };
        let mut o = Out::default();
        o.frame(&f);
        assert_eq!(o.0.len(), 306);
        assert_eq!(In(&o.0).frame().unwrap(), f);
        let errors = [
            BackendError::Diverged {
                backend: "pybullet".into(),
                sim_time_s: 2.0,
                reason: DivergenceReason::OutOfBounds {
                    quantity: "x".into(),
                    value: 3.0,
                    limit: 1.0,
                },
            },
            BackendError::Diverged {
                backend: "pybullet".into(),
                sim_time_s: 2.0,
                reason: DivergenceReason::NonFinite {
                    quantity: "q".into(),
                },
            },
            BackendError::MissingDependency {
                backend: "pybullet".into(),
                what: "numpy".into(),
                install: "pip".into(),
            },
            BackendError::VersionMismatch {
                backend: "pybullet".into(),
                expected: "3.2.7".into(),
                found: "3.2.5".into(),
                install: "pip".into(),
            },
            BackendError::Build {
                backend: "pybullet".into(),
                message: "m".into(),
            },
            BackendError::Engine {
                backend: "pybullet".into(),
                message: "e".into(),
            },
            BackendError::Snapshot {
                backend: "pybullet".into(),
                message: "s".into(),
            },
            BackendError::invalid("pybullet", "solver_iterations", 0, "must be at least 1"),
        ];
        for e in errors {
            let mut o = Out::default();
            o.error(&e);
            assert_eq!(In(&o.0).error().unwrap(), e);
        }
        assert!(In(&[1, 2]).frame().is_err());
    }

    #[test]
    fn compiled_models_round_trip_bit_for_bit() {
        use crate::backend::ContactCompliance;
        use rat_core::scene::CompiledScene;
        let scenes = ["flat", "logs", "stairs"]
            .map(|t| CompiledScene::shipped(t).unwrap())
            .into_iter()
            .chain(["flat", "planks"].map(|t| CompiledScene::faithful(t).unwrap()));
        for scene in scenes {
            let options = PyBulletOptions {
                contact_compliance: Some(ContactCompliance {
                    stiffness_n_per_m: 300.0,
                    damping_ns_per_m: 8.0,
                    restitution: 0.25,
                }),
                ..PyBulletOptions::default()
            };
            for options in [PyBulletOptions::default(), options] {
                let m = PyBulletModel::compile(&scene, options).unwrap();
                let mut o = Out::default();
                o.model(&m);
                let mut input = In(&o.0);
                assert_eq!(input.model().unwrap(), m);
                assert!(input.0.is_empty());
                assert!(In(&o.0[..o.0.len() - 1]).model().is_err());
            }
        }
    }
}
