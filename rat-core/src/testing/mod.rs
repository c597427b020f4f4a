//! The backend conformance kit: checks every backend must pass, on real physics.
//!
//! Each check compiles the shipped scenes with the caller's [`Engine`], makes fresh backends of
//! them and returns a [`ConformanceFailure`] describing what deviated, with the measured numbers.
//! Backends run the whole kit as separate tests with [`conformance_tests!`](crate::conformance_tests):
//!
//! ```ignore
//! rat_core::conformance_tests!(my_engine::MyEngine::default());
//! ```
//!
//! Engines that also build the canonical scenes ([`CanonicalBackend`](crate::canonical::CanonicalBackend)) run the canonical-scene
//! checks (free fall, pendulum period and energy, sliding box, rejected arguments) against their
//! analytic answers with [`canonical_tests!`](crate::canonical_tests) and the tolerances of
//! [`CanonicalTolerances`]:
//!
//! ```ignore
//! rat_core::canonical_tests!(my_engine::MyBackend, rat_core::testing::CanonicalTolerances::default());
//! ```

use crate::backend::{InitialState, PhysicsBackend, SensorFrame};
use crate::engine::Engine;
use crate::env::Env;
use crate::error::BackendError;
use crate::leg::{JointKind, Leg, joint_index};
use nalgebra::Vector3;
use std::fmt;
use std::sync::Arc;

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

mod robot;

use robot::ROBOT;
pub use robot::{Robot, with_robot};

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

/// A backend wrapped in an env over the kit's robot (the rigid twin unless run under
/// [`with_robot`]), so the kit can use the env's initial state and the trot mapping while driving
/// the backend directly.
fn env_for<E: Engine>(
    check: &'static str,
    terrain: &str,
    engine: &E,
) -> Result<Env<E::Backend>, ConformanceFailure> {
    let robot = ROBOT.with(|r| r.get());
    let scene = robot
        .scene(terrain)
        .map_err(|e| fail(check, e.to_string()))?;
    let model = Arc::new(engine.compile(&scene).map_err(backend_err(check))?);
    let backend = engine
        .instantiate(&scene, &model)
        .map_err(backend_err(check))?;
    Ok(Env::new(backend, &scene))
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
pub fn determinism<E: Engine>(engine: &E) -> Outcome {
    const C: &str = "determinism";
    let a = trot_frames(C, &mut env_for(C, "planks", engine)?, 400)?;
    let b = trot_frames(C, &mut env_for(C, "planks", engine)?, 400)?;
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
pub fn sensors_finite<E: Engine>(engine: &E) -> Outcome {
    const C: &str = "sensors_finite";
    let mut env = env_for(C, "flat", engine)?;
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
        let t = (k + 1) as f64 * env.scene().timestep_s();
        if (f.sim_time_s - t).abs() > 1e-9 {
            return Err(fail(
                C,
                format!("step {k}: sim time {} s, expected {t} s", f.sim_time_s),
            ));
        }
    }
    Ok(())
}

/// The standing robot settles at the twin's standing height ([`Robot::standing_height_m`]), with every foot on the ground where contacts are reported, and stays still.
///
/// # Errors
/// [`ConformanceFailure`] with the measured height (m) and drift (m/s).
pub fn standing<E: Engine>(engine: &E) -> Outcome {
    const C: &str = "standing";
    let mut env = env_for(C, "flat", engine)?;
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
    let (expect, tol) = ROBOT.with(|r| r.get()).standing_height_m();
    if (h - expect).abs() > tol {
        return Err(fail(
            C,
            format!("IMU height after 2 s standing is {h:.4} m, expected {expect} +- {tol} m"),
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
pub fn snapshot_round_trip<E: Engine>(engine: &E) -> Outcome {
    const C: &str = "snapshot_round_trip";
    let mut env = env_for(C, "logs", engine)?;
    trot_frames(C, &mut env, 300)?;
    let mapper = env.mapper().clone();
    let b = env.backend_mut();
    let snap = b.snapshot().map_err(backend_err(C))?;
    let run = |b: &mut E::Backend| -> Result<Vec<SensorFrame>, ConformanceFailure> {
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
pub fn free_fall<E: Engine>(engine: &E) -> Outcome {
    const C: &str = "free_fall";
    let mut env = env_for(C, "flat", engine)?;
    let g = env.model().gravity_mps2;
    let init = airborne(C, &mut env, 1.0)?;
    let dt = env.scene().timestep_s();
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

/// In free flight (no load), a 0.3 rad step of the LF knee (faithful twin: LF reel) and RH hip
/// targets (downwards where upwards would leave the command range) is reached within
/// [`Robot::servo_settle_s`] (0.15 s for the rigid twin) to 0.02 rad, and every other joint keeps
/// its target within 0.02 rad.
///
/// # Errors
/// [`ConformanceFailure`] with the joint, its angle and target (rad).
pub fn servo_step<E: Engine>(engine: &E) -> Outcome {
    const C: &str = "servo_step";
    let mut env = env_for(C, "flat", engine)?;
    let init = airborne(C, &mut env, 1.0)?;
    let mut targets = init.joint_targets;
    let lf_knee = joint_index(Leg::LF, JointKind::Knee);
    let rh_hip = joint_index(Leg::RH, JointKind::Hip);
    let model = env.model().clone();
    // The allowed targets: the joint's range and the servo's command range.
    let allowed = |j: usize| {
        let (a, b) = model.joints[j].range_rad;
        let (c, d) = model.joints[j].command_range_rad;
        (a.max(c), b.min(d))
    };
    // A 0.3 rad step, turned round where it would leave the allowed range.
    for (j, step) in [(lf_knee, 0.3), (rh_hip, -0.3)] {
        let (lo, hi) = allowed(j);
        let t = targets[j] + step;
        targets[j] = if t < lo || t > hi {
            targets[j] - step
        } else {
            t
        };
    }
    for (j, t) in targets.iter().enumerate() {
        let (lo, hi) = allowed(j);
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
    let dt = env.scene().timestep_s();
    let b = env.backend_mut();
    b.set_joint_targets(&targets);
    let mut f = b.sensors().map_err(backend_err(C))?;
    let settle = ROBOT.with(|r| r.get()).servo_settle_s();
    for _ in 0..(settle / dt).round() as usize {
        b.step().map_err(backend_err(C))?;
        f = b.sensors().map_err(backend_err(C))?;
    }
    for (j, target) in targets.iter().enumerate() {
        let err = f.joint_positions[j] - target;
        if err.abs() > 0.02 {
            return Err(fail(
                C,
                format!(
                    "{} at {:.4} rad after {settle} s, target {target:.4} rad (error {err:.4} rad)",
                    model.joints[j].name, f.joint_positions[j]
                ),
            ));
        }
    }
    Ok(())
}

mod body_poses;
mod canonical_checks;
mod contact_checks;
mod contact_model;
pub use body_poses::body_poses;
pub use canonical_checks::{
    CanonicalTolerances, canonical_bad_arguments, canonical_free_fall, canonical_pendulum,
    canonical_sliding_box,
};
pub use contact_checks::{
    CONTACT_TIMESTEP_S, ContactTolerances, canonical_contact, contact_comparison,
};

/// Generates one `#[test]` per canonical-scene check for the engine `$backend:
/// CanonicalBackend`, with `$tol: CanonicalTolerances`.
#[macro_export]
macro_rules! canonical_tests {
    ($backend:ty, $tol:expr) => {
        #[test]
        fn canonical_free_fall() {
            $crate::testing::canonical_free_fall::<$backend>(&$tol).unwrap();
        }
        #[test]
        fn canonical_pendulum() {
            $crate::testing::canonical_pendulum::<$backend>(&$tol).unwrap();
        }
        #[test]
        fn canonical_sliding_box() {
            $crate::testing::canonical_sliding_box::<$backend>(&$tol).unwrap();
        }
        #[test]
        fn canonical_bad_arguments() {
            $crate::testing::canonical_bad_arguments::<$backend>().unwrap();
        }
    };
}

/// Generates one `#[test]` per contact scene for the engine `$backend: CanonicalBackend`, with
/// `$tol: ContactTolerances`.
#[macro_export]
macro_rules! contact_tests {
    ($backend:ty, $tol:expr) => {
        #[test]
        fn contact_static_load() {
            $crate::testing::canonical_contact::<$backend>(
                $crate::canonical::ContactSceneKind::StaticLoad,
                &$tol,
            )
            .unwrap();
        }
        #[test]
        fn contact_bounce() {
            $crate::testing::canonical_contact::<$backend>(
                $crate::canonical::ContactSceneKind::Bounce,
                &$tol,
            )
            .unwrap();
        }
        #[test]
        fn contact_incline_slide() {
            $crate::testing::canonical_contact::<$backend>(
                $crate::canonical::ContactSceneKind::InclineSlide,
                &$tol,
            )
            .unwrap();
        }
        #[test]
        fn contact_incline_stick() {
            $crate::testing::canonical_contact::<$backend>(
                $crate::canonical::ContactSceneKind::InclineStick,
                &$tol,
            )
            .unwrap();
        }
        #[test]
        fn contact_drag() {
            $crate::testing::canonical_contact::<$backend>(
                $crate::canonical::ContactSceneKind::Drag,
                &$tol,
            )
            .unwrap();
        }
        #[test]
        fn contact_step_edge() {
            $crate::testing::canonical_contact::<$backend>(
                $crate::canonical::ContactSceneKind::StepEdge,
                &$tol,
            )
            .unwrap();
        }
    };
}

/// Generates one `#[test]` per conformance check for the engine `$engine` (an expression of a type
/// implementing [`Engine`]) on the rigid twin; `conformance_tests!(engine, faithful)` generates
/// them on the faithful twin (in a module `faithful`).
#[macro_export]
macro_rules! conformance_tests {
    ($engine:expr, faithful) => {
        /// The conformance kit on the faithful twin.
        mod faithful {
            use super::*;
            fn on<T>(f: impl FnOnce() -> T) -> T {
                $crate::testing::with_robot($crate::testing::Robot::Faithful, f)
            }
            #[test]
            fn conformance_determinism() {
                on(|| $crate::testing::determinism(&$engine)).unwrap();
            }
            #[test]
            fn conformance_sensors_finite() {
                on(|| $crate::testing::sensors_finite(&$engine)).unwrap();
            }
            #[test]
            fn conformance_standing() {
                on(|| $crate::testing::standing(&$engine)).unwrap();
            }
            #[test]
            fn conformance_snapshot_round_trip() {
                on(|| $crate::testing::snapshot_round_trip(&$engine)).unwrap();
            }
            #[test]
            fn conformance_free_fall() {
                on(|| $crate::testing::free_fall(&$engine)).unwrap();
            }
            #[test]
            fn conformance_servo_step() {
                on(|| $crate::testing::servo_step(&$engine)).unwrap();
            }
        }
    };
    ($engine:expr) => {
        #[test]
        fn conformance_determinism() {
            $crate::testing::determinism(&$engine).unwrap();
        }
        #[test]
        fn conformance_sensors_finite() {
            $crate::testing::sensors_finite(&$engine).unwrap();
        }
        #[test]
        fn conformance_standing() {
            $crate::testing::standing(&$engine).unwrap();
        }
        #[test]
        fn conformance_snapshot_round_trip() {
            $crate::testing::snapshot_round_trip(&$engine).unwrap();
        }
        #[test]
        fn conformance_free_fall() {
            $crate::testing::free_fall(&$engine).unwrap();
        }
        #[test]
        fn conformance_servo_step() {
            $crate::testing::servo_step(&$engine).unwrap();
        }
    };
}

#[cfg(test)]
mod tests {
    use super::canonical_checks::simulate;
    use super::*;
    use crate::canonical::{
        self, BodySample, CanonicalBackend, CanonicalScene, FreeFallSpec, reference,
    };

    /// An "engine" that integrates the canonical scenes' own equations
    /// ([`reference`]: exact free fall and sliding box, RK4 pendulum with 10 substeps per step);
    /// `GRAVITY_PERCENT` adds that many percent to its gravity and `CHECKS` says whether it
    /// validates its arguments.
    struct Reference<const CHECKS: bool, const GRAVITY_PERCENT: i32>;

    impl<const CHECKS: bool, const GRAVITY_PERCENT: i32> CanonicalBackend
        for Reference<CHECKS, GRAVITY_PERCENT>
    {
        fn engine_name() -> &'static str {
            "reference"
        }

        fn simulate(
            scene: &CanonicalScene,
            gravity_mps2: f64,
            timestep_s: f64,
            duration_s: f64,
        ) -> Result<Vec<BodySample>, BackendError> {
            if CHECKS {
                canonical::check_simulate_arguments(
                    "reference",
                    gravity_mps2,
                    timestep_s,
                    duration_s,
                )?;
            } else if !(timestep_s > 0.0 && duration_s.is_finite() && duration_s > 0.0) {
                // Accepts nonsense and answers with garbage.
                return Ok(vec![]);
            }
            let g = gravity_mps2 * (1.0 + f64::from(GRAVITY_PERCENT) / 100.0);
            let n = (duration_s / timestep_s).round() as usize;
            Ok(match *scene {
                CanonicalScene::FreeFall(s) => reference::free_fall(&s, g, timestep_s, n),
                CanonicalScene::Pendulum(p) => reference::pendulum(&p, g, timestep_s, n, 10),
                CanonicalScene::SlidingBox(b) => reference::sliding_box(&b, g, timestep_s, n),
                CanonicalScene::Contact(_) => {
                    return Err(BackendError::Unsupported {
                        backend: "reference".into(),
                        part: "contact scenes".into(),
                    });
                }
            })
        }
    }

    type Exact = Reference<true, 0>;

    #[test]
    fn the_reference_engine_passes_the_canonical_kit() {
        let tol = CanonicalTolerances {
            free_fall: 1e-12,
            pendulum_period: 1e-4,
            pendulum_energy_drift: 1e-6,
            sliding_box: 1e-2,
        };
        canonical_free_fall::<Exact>(&tol).unwrap();
        canonical_pendulum::<Exact>(&tol).unwrap();
        canonical_sliding_box::<Exact>(&tol).unwrap();
        canonical_bad_arguments::<Exact>().unwrap();
    }

    #[test]
    fn three_percent_too_much_gravity_fails_free_fall_and_pendulum() {
        type Heavy = Reference<true, 3>;
        let tol = CanonicalTolerances::default();
        let e = canonical_free_fall::<Heavy>(&tol).unwrap_err();
        assert_eq!(e.check, "canonical_free_fall");
        assert!(e.detail.contains("+0.03"), "{e}");
        // The period scales with g^-1/2: 1.5 % short.
        let e = canonical_pendulum::<Heavy>(&tol).unwrap_err();
        assert!(e.detail.contains("-0.01"), "{e}");
        // The stopping distance scales with 1/g: 3 % short, inside 15 %.
        canonical_sliding_box::<Heavy>(&tol).unwrap();
    }

    #[test]
    fn an_engine_that_accepts_bad_arguments_fails() {
        let e = canonical_bad_arguments::<Reference<false, 0>>().unwrap_err();
        assert!(e.detail.contains("timestep 0 s was accepted"), "{e}");
    }

    #[test]
    fn a_trajectory_of_the_wrong_length_fails() {
        // 1 s at 3 ms rounds to 333 steps: the initial state and one sample per step.
        let t = simulate::<Exact>(
            "len",
            &CanonicalScene::FreeFall(FreeFallSpec::default()),
            0.003,
            1.0,
        )
        .unwrap();
        assert_eq!(t.len(), 334);
        let e = simulate::<Reference<false, 0>>(
            "len",
            &CanonicalScene::FreeFall(FreeFallSpec::default()),
            0.0,
            1.0,
        )
        .unwrap_err();
        assert!(e.detail.contains("0 samples"), "{e}");
    }
}
