//! Bounds of every number a user file can set: the physical range of a field and the upper bounds
//! that keep a run's memory and time bounded.
//!
//! The specs' `validate` methods check the physical meaning of a field (positive, finite, ...);
//! this module adds the ranges, one [`Bound`] per field, each with its reason, so that no input
//! makes a run allocate without bound, loop for ever or produce NaN from overflowing arithmetic.
//! A violation is a [`SpecError::Invalid`] naming the dotted field, the value and the allowed
//! range (the CLI adds the file). The bounds are far outside anything the method uses (the
//! shipped specs sit well inside every one) and are listed, with their reasons, in
//! [`ENV_BOUNDS`], [`ROBOT_BOUNDS`], [`TERRAIN_BOUNDS`] and [`RANDOMIZATION_BOUNDS`].
//!
//! ```
//! use rat_core::spec::EnvSpec;
//! let mut env = EnvSpec::shipped();
//! env.gait.n_div = 4_000_000_000;
//! let e = env.validate().unwrap_err().to_string();
//! assert!(e.contains("gait.n_div") && e.contains("4000000000") && e.contains("[1, 64]"), "{e}");
//! ```

use crate::error::SpecError;
use crate::spec::{EnvSpec, RobotSpec, Shape, TerrainShape, TerrainSpec};

/// The allowed closed range `[low, high]` of a numeric field, with its unit and the reason for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Dotted field path (`*` stands for `front`/`hind` or a list index).
    pub field: &'static str,
    /// Smallest allowed value.
    pub low: f64,
    /// Largest allowed value.
    pub high: f64,
    /// Unit of the field (empty for counts and factors).
    pub unit: &'static str,
    /// Why the range is what it is.
    pub reason: &'static str,
}

impl Bound {
    /// `None` if `v` is finite and in range, otherwise the message: the allowed range, its unit
    /// and the reason.
    pub fn violation(&self, v: f64) -> Option<String> {
        if v.is_finite() && v >= self.low && v <= self.high {
            return None;
        }
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        Some(format!(
            "allowed range [{}, {}]{unit} ({})",
            self.low, self.high, self.reason
        ))
    }

    /// Checks `v` of the field `field` (the concrete path of this bound's field) of a `what` spec.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] naming `field`, `v` and the range when `v` is out of range or not
    /// finite.
    pub fn check(&self, what: &'static str, field: &str, v: f64) -> Result<(), SpecError> {
        match self.violation(v) {
            None => Ok(()),
            Some(reason) => Err(SpecError::invalid(what, field, v, reason)),
        }
    }
}

/// The most time clusters per gait cycle.
pub const MAX_N_DIV: u32 = 64;
/// The most RL steps of an episode.
pub const MAX_RL_STEPS: u32 = 100_000;
/// The most settling physics steps before an episode.
pub const MAX_SETTLE_STEPS: u32 = 100_000;
/// The most physics steps of one episode, settling included (`settle_steps + max_rl_steps *
/// n_step`): 2e7 steps are 11 hours of simulated time at 2 ms and about an hour of Rapier time.
pub const MAX_EPISODE_PHYSICS_STEPS: u64 = 20_000_000;
/// The most parts of the trunk.
pub const MAX_TRUNK_PARTS: usize = 64;
/// The most obstacles of a terrain.
pub const MAX_OBSTACLES: usize = 10_000;
/// The largest spec or configuration file (TOML) a loader reads, in bytes (16 MiB).
pub const MAX_SPEC_FILE_BYTES: u64 = 16 << 20;

const fn b(
    field: &'static str,
    low: f64,
    high: f64,
    unit: &'static str,
    reason: &'static str,
) -> Bound {
    Bound {
        field,
        low,
        high,
        unit,
        reason,
    }
}

mod tables;
pub use tables::{ENV_BOUNDS, RANDOMIZATION_BOUNDS, ROBOT_BOUNDS, TERRAIN_BOUNDS};

/// The bound named `field` in `table`.
///
/// # Panics
/// Never for the names used in this crate (a test checks every one); a wrong name is a bug.
pub(crate) fn bound(table: &'static [Bound], field: &str) -> &'static Bound {
    table.iter().find(|b| b.field == field).unwrap_or(&table[0])
}

fn env(field: &str, v: f64, generic: &str) -> Result<(), SpecError> {
    bound(ENV_BOUNDS, generic).check("env", field, v)
}

/// Checks the env spec against [`ENV_BOUNDS`].
///
/// # Errors
/// [`SpecError::Invalid`] naming the first field out of range.
pub(crate) fn check_env(e: &EnvSpec) -> Result<(), SpecError> {
    env("gait.n_div", f64::from(e.gait.n_div), "gait.n_div")?;
    let f = match e.gait.timing {
        crate::spec::CycleTiming::AuthorsCode { frequency_hz }
        | crate::spec::CycleTiming::Eq9 { frequency_hz } => frequency_hz,
    };
    env("gait.timing.frequency_hz", f, "gait.timing.frequency_hz")?;
    env("reward.k_vel", e.reward.k_vel, "reward.k_vel")?;
    for (i, d) in e.reward.direction.iter().enumerate() {
        env(&format!("reward.direction[{i}]"), *d, "reward.direction[*]")?;
    }
    for (name, c) in [("front", &e.curves.front), ("hind", &e.curves.hind)] {
        for (k, v) in [
            ("half_length_m", c.half_length_m),
            ("swing_height_m", c.swing_height_m),
            ("stance_depth_m", c.stance_depth_m),
            ("tilt_deg", c.tilt_deg),
        ] {
            env(&format!("curves.{name}.{k}"), v, &format!("curves.*.{k}"))?;
        }
        for (i, v) in c.centre_m.iter().enumerate() {
            env(
                &format!("curves.{name}.centre_m[{i}]"),
                *v,
                "curves.*.centre_m[*]",
            )?;
        }
    }
    env(
        "curves.radius_scale",
        e.curves.radius_scale,
        "curves.radius_scale",
    )?;
    let ep = &e.episode;
    env(
        "episode.max_rl_steps",
        f64::from(ep.max_rl_steps),
        "episode.max_rl_steps",
    )?;
    env(
        "episode.settle_steps",
        f64::from(ep.settle_steps),
        "episode.settle_steps",
    )?;
    for (k, v) in [
        ("episode.fall_height_m", ep.fall_height_m),
        ("episode.fall_penalty", ep.fall_penalty),
        ("episode.divergence_penalty", ep.divergence_penalty),
        (
            "episode.init_noise.position_xy_m",
            ep.init_noise.position_xy_m,
        ),
        ("episode.init_noise.yaw_rad", ep.init_noise.yaw_rad),
        ("episode.init_noise.joint_rad", ep.init_noise.joint_rad),
        ("episode.imu.velocity_std_mps", ep.imu.velocity_std_mps),
        ("episode.imu.gyro_std_radps", ep.imu.gyro_std_radps),
    ] {
        env(k, v, k)?;
    }
    Ok(())
}

/// Checks that an episode of `env` with the robot's timestep takes at most
/// [`MAX_EPISODE_PHYSICS_STEPS`] physics steps (a timing eq. 9 rejects is left to the time
/// cluster's own error).
///
/// # Errors
/// [`SpecError::Invalid`] on `episode.max_rl_steps` with the total.
pub(crate) fn check_episode_cost(robot: &RobotSpec, e: &EnvSpec) -> Result<(), SpecError> {
    let Ok(cluster) = e.gait.time_cluster(robot.simulation.timestep_s) else {
        return Ok(());
    };
    // In the joint action space an RL step is one physics step, but the episode lasts the same
    // simulated time: max_rl_steps * n_step physics steps in both spaces.
    let per_rl_step = u64::from(cluster.n_step());
    let total = u64::from(e.episode.settle_steps)
        + u64::from(e.episode.max_rl_steps).saturating_mul(per_rl_step);
    if total > MAX_EPISODE_PHYSICS_STEPS {
        return Err(SpecError::invalid(
            "env",
            "episode.max_rl_steps",
            e.episode.max_rl_steps,
            format!(
                "settle_steps + max_rl_steps * n_step = {} + {} * {per_rl_step} = {total} physics steps per episode; at most {MAX_EPISODE_PHYSICS_STEPS} (keeps an episode's time bounded)",
                e.episode.settle_steps, e.episode.max_rl_steps
            ),
        ));
    }
    Ok(())
}

fn robot(field: &str, v: f64, generic: &str) -> Result<(), SpecError> {
    bound(ROBOT_BOUNDS, generic).check("robot", field, v)
}

fn robot3(field: &str, v: [f64; 3], generic: &str) -> Result<(), SpecError> {
    for (i, x) in v.iter().enumerate() {
        robot(&format!("{field}[{i}]"), *x, generic)?;
    }
    Ok(())
}

/// Checks the robot spec against [`ROBOT_BOUNDS`] and [`MAX_TRUNK_PARTS`].
///
/// # Errors
/// [`SpecError::Invalid`] naming the first field out of range.
pub(crate) fn check_robot(r: &RobotSpec) -> Result<(), SpecError> {
    robot(
        "simulation.timestep_s",
        r.simulation.timestep_s,
        "simulation.timestep_s",
    )?;
    robot(
        "simulation.gravity_mps2",
        r.simulation.gravity_mps2,
        "simulation.gravity_mps2",
    )?;
    if r.trunk.parts.len() > MAX_TRUNK_PARTS {
        return Err(SpecError::invalid(
            "robot",
            "trunk.parts",
            format!("{} parts", r.trunk.parts.len()),
            format!("at most {MAX_TRUNK_PARTS} parts (each is a collider of every engine)"),
        ));
    }
    robot3(
        "trunk.imu_position_m",
        r.trunk.imu_position_m,
        "*.position_m[*]",
    )?;
    for (i, p) in r.trunk.parts.iter().enumerate() {
        let f = format!("trunk.parts[{i}]");
        robot(&format!("{f}.mass_kg"), p.mass_kg, "*.mass_kg")?;
        robot3(&format!("{f}.position_m"), p.position_m, "*.position_m[*]")?;
        let sizes: Vec<(&str, f64)> = match p.shape {
            Shape::Box { half_extents_m } => vec![
                ("half_extents_m[0]", half_extents_m[0]),
                ("half_extents_m[1]", half_extents_m[1]),
                ("half_extents_m[2]", half_extents_m[2]),
            ],
            Shape::Sphere { radius_m } => vec![("radius_m", radius_m)],
            Shape::CapsuleX {
                radius_m,
                half_length_m,
            } => vec![
                ("radius_m", radius_m),
                ("half_length_m", half_length_m.max(1e-6)),
            ],
        };
        for (k, v) in sizes {
            robot(&format!("{f}.shape.{k}"), v, "*.length_m")?;
        }
    }
    for (name, d) in [("front", &r.legs.front), ("hind", &r.legs.hind)] {
        let f = format!("legs.{name}");
        robot3(
            &format!("{f}.hip_position_m"),
            d.hip_position_m,
            "*.position_m[*]",
        )?;
        // The faithful twin's links are in its `[faithful]` section (bounded there); its
        // `legs.*` masses and link radius must be absent (0), which the spec's validate checks.
        if r.faithful.is_none() {
            for (k, v) in [
                ("thigh_mass_kg", d.thigh_mass_kg),
                ("shank_mass_kg", d.shank_mass_kg),
                ("foot_mass_kg", d.foot_mass_kg),
                ("servo_mass_kg", d.servo_mass_kg),
            ] {
                robot(&format!("{f}.{k}"), v, "*.mass_kg")?;
            }
            robot(&format!("{f}.link_radius_m"), d.link_radius_m, "*.length_m")?;
        }
        robot(
            &format!("{f}.kp_nm_per_rad"),
            d.kp_nm_per_rad,
            "legs.*.kp_nm_per_rad",
        )?;
    }
    let s = &r.servo;
    robot(
        "servo.torque_limit_nm",
        s.torque_limit_nm,
        "servo.torque_limit_nm",
    )?;
    for (k, v) in [
        ("servo.kd_nms_per_rad", s.kd_nms_per_rad),
        (
            "servo.joint_damping_nms_per_rad",
            s.joint_damping_nms_per_rad,
        ),
        ("servo.armature_kgm2", s.armature_kgm2),
    ] {
        robot(k, v, "servo.*")?;
    }
    for (i, v) in s.command_range_rad.iter().enumerate() {
        robot(
            &format!("servo.command_range_rad[{i}]"),
            *v,
            "servo.command_range_rad[*]",
        )?;
    }
    robot(
        "contact.foot_radius_m",
        r.contact.foot_radius_m,
        "*.length_m",
    )?;
    for (name, fr) in [
        ("foot_friction", &r.contact.foot_friction),
        ("body_friction", &r.contact.body_friction),
    ] {
        for (k, v) in [
            ("sliding", fr.sliding),
            ("torsional", fr.torsional),
            ("rolling", fr.rolling),
        ] {
            robot(&format!("contact.{name}.{k}"), v, "contact.*_friction.*")?;
        }
    }
    Ok(())
}

fn terrain(field: &str, v: f64, generic: &str) -> Result<(), SpecError> {
    bound(TERRAIN_BOUNDS, generic).check("terrain", field, v)
}

/// Checks the terrain spec against [`TERRAIN_BOUNDS`] and [`MAX_OBSTACLES`].
///
/// # Errors
/// [`SpecError::Invalid`] naming the first field out of range.
pub(crate) fn check_terrain(t: &TerrainSpec) -> Result<(), SpecError> {
    terrain("friction.sliding", t.friction.sliding, "friction.sliding")?;
    terrain("finish_line_x_m", t.finish_line_x_m, "finish_line_x_m")?;
    if t.obstacles.len() > MAX_OBSTACLES {
        return Err(SpecError::invalid(
            "terrain",
            "obstacles",
            format!("{} obstacles", t.obstacles.len()),
            format!(
                "at most {MAX_OBSTACLES} obstacles (each is a collider; build time grows with them)"
            ),
        ));
    }
    for (i, o) in t.obstacles.iter().enumerate() {
        let f = format!("obstacles[{i}]");
        for (k, v) in o.position_m.iter().enumerate() {
            terrain(
                &format!("{f}.position_m[{k}]"),
                *v,
                "obstacles[*].position_m[*]",
            )?;
        }
        for (k, v) in o.rpy_deg.iter().enumerate() {
            terrain(&format!("{f}.rpy_deg[{k}]"), *v, "obstacles[*].rpy_deg[*]")?;
        }
        let sizes: Vec<(&str, f64)> = match o.shape {
            TerrainShape::Box { half_extents_m } => vec![
                ("half_extents_m[0]", half_extents_m[0]),
                ("half_extents_m[1]", half_extents_m[1]),
                ("half_extents_m[2]", half_extents_m[2]),
            ],
            TerrainShape::Cylinder {
                radius_m,
                half_length_m,
            } => vec![("radius_m", radius_m), ("half_length_m", half_length_m)],
        };
        for (k, v) in sizes {
            terrain(&format!("{f}.shape.{k}"), v, "obstacles[*].shape.*")?;
        }
        if let Some(fr) = o.friction {
            terrain(
                &format!("{f}.friction.sliding"),
                fr.sliding,
                "obstacles[*].friction.sliding",
            )?;
        }
    }
    Ok(())
}

/// The size in bytes of the file at `path` when it is larger than `limit` (checked before a file
/// is read whole); `None` when it is within the limit, or cannot be inspected (an unreadable file
/// is left to the reader's own error).
pub fn file_size_over(path: &std::path::Path, limit: u64) -> Option<u64> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() && m.len() > limit => Some(m.len()),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(table: &[Bound]) -> Vec<&'static str> {
        table.iter().map(|b| b.field).collect()
    }

    #[test]
    fn every_bound_named_in_a_check_exists_and_the_shipped_specs_lie_inside() {
        // `bound` falls back to the first entry for an unknown name: make sure none is unknown.
        for generic in [
            "gait.n_div",
            "gait.timing.frequency_hz",
            "reward.k_vel",
            "reward.direction[*]",
            "curves.*.half_length_m",
            "curves.*.swing_height_m",
            "curves.*.stance_depth_m",
            "curves.*.tilt_deg",
            "curves.*.centre_m[*]",
            "curves.radius_scale",
            "episode.max_rl_steps",
            "episode.settle_steps",
            "episode.fall_height_m",
            "episode.fall_penalty",
            "episode.divergence_penalty",
            "episode.init_noise.position_xy_m",
            "episode.init_noise.yaw_rad",
            "episode.init_noise.joint_rad",
            "episode.imu.velocity_std_mps",
            "episode.imu.gyro_std_radps",
        ] {
            assert!(names(ENV_BOUNDS).contains(&generic), "{generic}");
        }
        for generic in [
            "simulation.timestep_s",
            "simulation.gravity_mps2",
            "*.mass_kg",
            "*.length_m",
            "*.position_m[*]",
            "legs.*.kp_nm_per_rad",
            "servo.torque_limit_nm",
            "servo.*",
            "servo.command_range_rad[*]",
            "contact.*_friction.*",
        ] {
            assert!(names(ROBOT_BOUNDS).contains(&generic), "{generic}");
        }
        for generic in [
            "friction.sliding",
            "finish_line_x_m",
            "obstacles[*].position_m[*]",
            "obstacles[*].rpy_deg[*]",
            "obstacles[*].shape.*",
            "obstacles[*].friction.sliding",
        ] {
            assert!(names(TERRAIN_BOUNDS).contains(&generic), "{generic}");
        }
        check_env(&EnvSpec::shipped()).unwrap();
        check_robot(&RobotSpec::shipped()).unwrap();
        for t in TerrainSpec::NAMES {
            check_terrain(&TerrainSpec::named(t).unwrap()).unwrap();
        }
        check_episode_cost(&RobotSpec::shipped(), &EnvSpec::shipped()).unwrap();
    }

    #[test]
    fn violations_name_the_field_the_value_and_the_range() {
        let mut e = EnvSpec::shipped();
        e.episode.settle_steps = 4_000_000_000;
        let m = check_env(&e).unwrap_err().to_string();
        assert!(
            m.contains("episode.settle_steps")
                && m.contains("4000000000")
                && m.contains("[0, 100000] physics steps"),
            "{m}"
        );
        let mut e = EnvSpec::shipped();
        e.reward.k_vel = 1e308;
        assert!(
            check_env(&e)
                .unwrap_err()
                .to_string()
                .contains("reward.k_vel")
        );
        let mut e = EnvSpec::shipped();
        e.episode.max_rl_steps = MAX_RL_STEPS;
        e.episode.settle_steps = MAX_SETTLE_STEPS;
        check_env(&e).unwrap();
        // 100000 RL steps of 47 physics steps: 4.7e6, within the episode bound.
        check_episode_cost(&RobotSpec::shipped(), &e).unwrap();
        let mut r = RobotSpec::shipped();
        r.simulation.timestep_s = 1e-5;
        let m = check_episode_cost(&r, &e).unwrap_err().to_string();
        assert!(m.contains("physics steps per episode"), "{m}");
        let mut r = RobotSpec::shipped();
        r.legs.hind.thigh_mass_kg = 1e-7;
        let m = check_robot(&r).unwrap_err().to_string();
        assert!(
            m.contains("legs.hind.thigh_mass_kg") && m.contains("kg"),
            "{m}"
        );
        let bound = bound(ENV_BOUNDS, "reward.k_vel");
        assert!(bound.violation(f64::NAN).is_some());
        assert!(bound.violation(1e6).is_none());
    }
}
