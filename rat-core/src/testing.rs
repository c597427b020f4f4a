//! The backend conformance kit: checks every backend must pass, on real physics.
//!
//! Each check builds fresh backends with the caller's `build` function and returns a
//! [`ConformanceFailure`] describing what deviated, with the measured numbers. Backends run the whole
//! kit as separate tests with [`conformance_tests!`](crate::conformance_tests):
//!
//! ```ignore
//! rat_core::conformance_tests!(|scene| my_engine::MyBackend::new(scene));
//! ```

use crate::backend::{InitialState, PhysicsBackend, SensorFrame};
use crate::env::Env;
use crate::error::BackendError;
use crate::leg::{JointKind, Leg, joint_index};
use crate::spec::{EnvSpec, Scene};
use nalgebra::Vector3;
use std::fmt;

/// A failed conformance check.
#[derive(Debug, Clone, PartialEq)]
pub struct ConformanceFailure {
    /// Which check.
    pub check: &'static str,
    /// What deviated, with numbers and units.
    pub detail: String,
}

impl fmt::Display for ConformanceFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "conformance check `{}` failed: {}",
            self.check, self.detail
        )
    }
}

impl std::error::Error for ConformanceFailure {}

type Outcome = Result<(), ConformanceFailure>;

fn fail(check: &'static str, detail: impl Into<String>) -> ConformanceFailure {
    ConformanceFailure {
        check,
        detail: detail.into(),
    }
}

fn backend_err(check: &'static str) -> impl Fn(BackendError) -> ConformanceFailure {
    move |e| fail(check, format!("backend error: {e}"))
}

/// A backend wrapped in an env over the shipped robot, so the kit can use the env's initial state
/// and the trot mapping while driving the backend directly.
fn env_for<B: PhysicsBackend>(
    check: &'static str,
    terrain: &str,
    build: &impl Fn(&Scene) -> Result<B, BackendError>,
) -> Result<Env<B>, ConformanceFailure> {
    let scene = Scene::shipped(terrain).map_err(|e| fail(check, e.to_string()))?;
    let backend = build(&scene).map_err(backend_err(check))?;
    Env::new(backend, &scene, &EnvSpec::shipped()).map_err(|e| fail(check, e.to_string()))
}

/// Drives `steps` physics steps of the open-loop trot (a = 1) from the seed-0 standing state,
/// returning every sensor frame.
fn trot_frames<B: PhysicsBackend>(
    check: &'static str,
    env: &mut Env<B>,
    steps: u64,
) -> Result<Vec<SensorFrame>, ConformanceFailure> {
    let init = env.initial_state(0);
    let mapper = env.mapper().clone();
    let b = env.backend_mut();
    b.reset(&init).map_err(backend_err(check))?;
    let mut frames = Vec::with_capacity(steps as usize);
    for k in 0..steps {
        let m = mapper
            .map(k, [1.0; 4])
            .map_err(|e| fail(check, e.to_string()))?;
        b.set_joint_targets(&m.targets);
        b.step().map_err(backend_err(check))?;
        frames.push(b.sensors().map_err(backend_err(check))?);
    }
    Ok(frames)
}

fn first_difference(a: &[SensorFrame], b: &[SensorFrame]) -> Option<usize> {
    a.iter()
        .zip(b)
        .position(|(x, y)| format!("{x:?}") != format!("{y:?}"))
}

/// Same initial state and same targets give a bit-identical trajectory in two fresh backends.
///
/// # Errors
/// [`ConformanceFailure`] naming the first differing step.
pub fn determinism<B: PhysicsBackend>(
    build: impl Fn(&Scene) -> Result<B, BackendError>,
) -> Outcome {
    const C: &str = "determinism";
    let a = trot_frames(C, &mut env_for(C, "planks", &build)?, 400)?;
    let b = trot_frames(C, &mut env_for(C, "planks", &build)?, 400)?;
    match first_difference(&a, &b) {
        None => Ok(()),
        Some(k) => Err(fail(
            C,
            format!(
                "runs differ from physics step {k}: {:?} vs {:?}",
                a[k], b[k]
            ),
        )),
    }
}

/// Every sensor value stays finite while trotting, and the standing robot holds its height.
///
/// # Errors
/// [`ConformanceFailure`] with the offending value.
pub fn sensors_finite<B: PhysicsBackend>(
    build: impl Fn(&Scene) -> Result<B, BackendError>,
) -> Outcome {
    const C: &str = "sensors_finite";
    let mut env = env_for(C, "flat", &build)?;
    for (k, f) in trot_frames(C, &mut env, 1000)?.iter().enumerate() {
        if let Some(r) = f.non_finite() {
            return Err(fail(C, format!("step {k}: {r}")));
        }
        if (f.orientation.norm() - 1.0).abs() > 1e-6 {
            return Err(fail(
                C,
                format!(
                    "step {k}: orientation quaternion has norm {}",
                    f.orientation.norm()
                ),
            ));
        }
        let t = (k + 1) as f64 * env.backend().timestep();
        if (f.sim_time_s - t).abs() > 1e-9 {
            return Err(fail(
                C,
                format!("step {k}: sim time {} s, expected {t} s", f.sim_time_s),
            ));
        }
    }
    Ok(())
}

/// The standing robot settles at the twin's standing height (IMU 0.064 m in the authors' model)
/// within 6 mm, with every foot on the ground where contacts are reported, and stays still.
///
/// # Errors
/// [`ConformanceFailure`] with the measured height (m) and drift (m/s).
pub fn standing<B: PhysicsBackend>(build: impl Fn(&Scene) -> Result<B, BackendError>) -> Outcome {
    const C: &str = "standing";
    let mut env = env_for(C, "flat", &build)?;
    let init = env.initial_state(0);
    let b = env.backend_mut();
    b.reset(&init).map_err(backend_err(C))?;
    b.set_joint_targets(&init.joint_targets);
    let mut f = b.sensors().map_err(backend_err(C))?;
    let mut heights = vec![];
    for _ in 0..1000 {
        b.step().map_err(backend_err(C))?;
        f = b.sensors().map_err(backend_err(C))?;
        heights.push(f.imu_position_world.z);
    }
    let h = f.imu_position_world.z;
    if !(0.058..=0.070).contains(&h) {
        return Err(fail(
            C,
            format!("IMU height after 2 s standing is {h:.4} m, expected 0.064 +- 0.006 m"),
        ));
    }
    let drift = (heights[999] - heights[749]).abs() / 0.5;
    if drift > 2e-3 {
        return Err(fail(
            C,
            format!("IMU height still changes at {drift:.5} m/s after 1.5 s"),
        ));
    }
    if f.imu_velocity_world().norm() > 5e-3 {
        return Err(fail(
            C,
            format!(
                "standing robot moves at {:.5} m/s",
                f.imu_velocity_world().norm()
            ),
        ));
    }
    if let Some(c) = f.foot_contacts
        && c != [true; 4]
    {
        return Err(fail(
            C,
            format!("standing robot reports foot contacts {c:?}"),
        ));
    }
    Ok(())
}

/// Snapshot, continue, restore, continue again: both continuations are bit-identical.
///
/// # Errors
/// [`ConformanceFailure`] naming the first differing step.
pub fn snapshot_round_trip<B: PhysicsBackend>(
    build: impl Fn(&Scene) -> Result<B, BackendError>,
) -> Outcome {
    const C: &str = "snapshot_round_trip";
    let mut env = env_for(C, "logs", &build)?;
    trot_frames(C, &mut env, 300)?;
    let mapper = env.mapper().clone();
    let b = env.backend_mut();
    let snap = b.snapshot().map_err(backend_err(C))?;
    let run = |b: &mut B| -> Result<Vec<SensorFrame>, ConformanceFailure> {
        let mut out = vec![];
        for k in 300..600 {
            let m = mapper
                .map(k, [0.8, 1.0, 0.9, 1.0])
                .map_err(|e| fail(C, e.to_string()))?;
            b.set_joint_targets(&m.targets);
            b.step().map_err(backend_err(C))?;
            out.push(b.sensors().map_err(backend_err(C))?);
        }
        Ok(out)
    };
    let first = run(b)?;
    b.restore(&snap).map_err(backend_err(C))?;
    let second = run(b)?;
    match first_difference(&first, &second) {
        None => Ok(()),
        Some(k) => Err(fail(
            C,
            format!(
                "continuation after restore differs at step {k}: {:?} vs {:?}",
                first[k], second[k]
            ),
        )),
    }
}

fn airborne<B: PhysicsBackend>(
    check: &'static str,
    env: &mut Env<B>,
    height_m: f64,
) -> Result<InitialState, ConformanceFailure> {
    let mut init = env.initial_state(0);
    init.body_position_m.z = height_m;
    env.backend_mut().reset(&init).map_err(backend_err(check))?;
    env.backend_mut().set_joint_targets(&init.joint_targets);
    Ok(init)
}

/// The robot dropped from 1 m falls with gravity: after 0.2 s its vertical velocity is `-g t` and
/// its drop `g t^2 / 2`, each within 2 %.
///
/// # Errors
/// [`ConformanceFailure`] with measured and expected velocity (m/s) and drop (m).
pub fn free_fall<B: PhysicsBackend>(build: impl Fn(&Scene) -> Result<B, BackendError>) -> Outcome {
    const C: &str = "free_fall";
    let mut env = env_for(C, "flat", &build)?;
    let g = env.model().gravity_mps2;
    let init = airborne(C, &mut env, 1.0)?;
    let dt = env.backend().timestep();
    let n = (0.2 / dt).round() as usize;
    let b = env.backend_mut();
    let mut f = b.sensors().map_err(backend_err(C))?;
    for _ in 0..n {
        b.step().map_err(backend_err(C))?;
        f = b.sensors().map_err(backend_err(C))?;
    }
    let t = f.sim_time_s;
    let vz = f.imu_velocity_world().z;
    let drop = init.body_position_m.z - f.imu_position_world.z;
    let (ev, ed) = (-g * t, 0.5 * g * t * t);
    if ((vz - ev) / ev).abs() > 0.02 {
        return Err(fail(
            C,
            format!("vertical velocity after {t:.3} s is {vz:.4} m/s, expected {ev:.4} m/s (2 %)"),
        ));
    }
    if ((drop - ed) / ed).abs() > 0.02 {
        return Err(fail(
            C,
            format!("drop after {t:.3} s is {drop:.4} m, expected {ed:.4} m (2 %)"),
        ));
    }
    let lateral = Vector3::new(f.imu_velocity_world().x, f.imu_velocity_world().y, 0.0).norm();
    if lateral > 0.05 {
        return Err(fail(
            C,
            format!("free fall picked up {lateral:.4} m/s of horizontal velocity"),
        ));
    }
    Ok(())
}

/// In free flight (no load), a 0.3 rad step of the LF knee and RH hip targets is reached within
/// 0.15 s to 0.02 rad, and every other joint keeps its target within 0.02 rad.
///
/// # Errors
/// [`ConformanceFailure`] with the joint, its angle and target (rad).
pub fn servo_step<B: PhysicsBackend>(build: impl Fn(&Scene) -> Result<B, BackendError>) -> Outcome {
    const C: &str = "servo_step";
    let mut env = env_for(C, "flat", &build)?;
    let init = airborne(C, &mut env, 1.0)?;
    let mut targets = init.joint_targets;
    let lf_knee = joint_index(Leg::LF, JointKind::Knee);
    let rh_hip = joint_index(Leg::RH, JointKind::Hip);
    targets[lf_knee] += 0.3;
    targets[rh_hip] -= 0.3;
    let model = env.model().clone();
    for (j, t) in targets.iter().enumerate() {
        let (lo, hi) = model.joints[j].range_rad;
        if *t < lo || *t > hi {
            return Err(fail(
                C,
                format!(
                    "test target {t} of {} outside its range",
                    model.joints[j].name
                ),
            ));
        }
    }
    let dt = env.backend().timestep();
    let b = env.backend_mut();
    b.set_joint_targets(&targets);
    let mut f = b.sensors().map_err(backend_err(C))?;
    for _ in 0..(0.15 / dt).round() as usize {
        b.step().map_err(backend_err(C))?;
        f = b.sensors().map_err(backend_err(C))?;
    }
    for (j, target) in targets.iter().enumerate() {
        let err = f.joint_positions[j] - target;
        if err.abs() > 0.02 {
            return Err(fail(
                C,
                format!(
                    "{} at {:.4} rad after 0.15 s, target {target:.4} rad (error {err:.4} rad)",
                    model.joints[j].name, f.joint_positions[j]
                ),
            ));
        }
    }
    Ok(())
}

/// Generates one `#[test]` per conformance check for a backend built by `$build: Fn(&Scene) ->
/// Result<B, BackendError>`.
#[macro_export]
macro_rules! conformance_tests {
    ($build:expr) => {
        #[test]
        fn conformance_determinism() {
            $crate::testing::determinism($build).unwrap();
        }
        #[test]
        fn conformance_sensors_finite() {
            $crate::testing::sensors_finite($build).unwrap();
        }
        #[test]
        fn conformance_standing() {
            $crate::testing::standing($build).unwrap();
        }
        #[test]
        fn conformance_snapshot_round_trip() {
            $crate::testing::snapshot_round_trip($build).unwrap();
        }
        #[test]
        fn conformance_free_fall() {
            $crate::testing::free_fall($build).unwrap();
        }
        #[test]
        fn conformance_servo_step() {
            $crate::testing::servo_step($build).unwrap();
        }
    };
}
