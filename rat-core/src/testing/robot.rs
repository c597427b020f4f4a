//! Which robot the conformance kit runs on.

use crate::scene::CompiledScene;

/// Which shipped robot the kit runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Robot {
    /// The rigid twin (`models/robot/rat.toml`, `models/env.toml`).
    Rigid,
    /// The faithful twin (`models/robot/rat-faithful.toml`, `models/env-faithful.toml`).
    Faithful,
}

impl Robot {
    /// The robot's scene on a shipped terrain.
    ///
    /// # Errors
    /// As [`CompiledScene::shipped`].
    pub fn scene(self, terrain: &str) -> Result<CompiledScene, crate::error::SpecError> {
        match self {
            Robot::Rigid => CompiledScene::shipped(terrain),
            Robot::Faithful => CompiledScene::faithful(terrain),
        }
    }

    /// How long a servo step may take to settle within 0.02 rad (s): 0.15 s for the rigid twin
    /// (its servos have kd 0.3 N m s/rad); 1.0 s for the faithful twin, whose servos are the
    /// authors' (no kd: only the joint damping 0.01 N m s/rad on the armature 6.5e-4 kg m^2 damps
    /// them, damping ratio 0.011, an amplitude decay time `2 I / b` of 0.13 s after a
    /// torque-limited approach; measured in MuJoCo: the unstepped LF hip servo still rings by
    /// 0.028 rad after 0.5 s in free flight, and is within 0.02 rad after 1.0 s).
    pub fn servo_settle_s(self) -> f64 {
        match self {
            Robot::Rigid => 0.15,
            Robot::Faithful => 1.0,
        }
    }

    /// The standing IMU height the robot must settle at and its tolerance (m): the rigid twin's
    /// 0.064 +- 0.006 m (the authors' trotting height), the faithful twin's 0.0656 +- 0.003 m (the
    /// authors' model at the end of its stand, `models/reference/authors-open-loop.json`).
    pub fn standing_height_m(self) -> (f64, f64) {
        match self {
            Robot::Rigid => (0.064, 0.006),
            Robot::Faithful => (0.0656, 0.003),
        }
    }
}

thread_local! {
    pub(super) static ROBOT: std::cell::Cell<Robot> = const { std::cell::Cell::new(Robot::Rigid) };
}

/// Runs `f` with the kit's checks on `robot` (the checks' own signatures name only the engine).
pub fn with_robot<T>(robot: Robot, f: impl FnOnce() -> T) -> T {
    let before = ROBOT.with(|r| r.replace(robot));
    let out = f();
    ROBOT.with(|r| r.set(before));
    out
}
