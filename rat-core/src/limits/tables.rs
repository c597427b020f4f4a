//! The bound tables: one [`Bound`] per field of each user file, with its unit and reason.

use super::{Bound, MAX_N_DIV, MAX_RL_STEPS, MAX_SETTLE_STEPS, b};

/// Bounds of the env spec (`models/env.toml`, and the env spec inside policy files and
/// checkpoints).
pub const ENV_BOUNDS: &[Bound] = &[
    b(
        "gait.n_div",
        1.0,
        MAX_N_DIV as f64,
        "",
        "time clusters per cycle; tables and traces grow with it, the method uses 8",
    ),
    b(
        "gait.timing.frequency_hz",
        0.05,
        20.0,
        "Hz",
        "a cycle of at most 20 s keeps the physics steps per RL step bounded",
    ),
    b(
        "episode.max_rl_steps",
        1.0,
        MAX_RL_STEPS as f64,
        "RL steps",
        "episode buffers, traces and the saved episode in progress grow with it; the method uses 200",
    ),
    b(
        "episode.settle_steps",
        0.0,
        MAX_SETTLE_STEPS as f64,
        "physics steps",
        "run at every reset; 100000 steps are 200 s at 2 ms",
    ),
    b(
        "reward.k_vel",
        -1e6,
        1e6,
        "s/m",
        "keeps every return of a bounded episode finite",
    ),
    b(
        "reward.direction[*]",
        -1e6,
        1e6,
        "",
        "normalised when compiled; larger components overflow the norm",
    ),
    b(
        "episode.fall_penalty",
        -1e6,
        1e6,
        "",
        "keeps every return finite",
    ),
    b(
        "episode.divergence_penalty",
        -1e6,
        1e6,
        "",
        "keeps every return finite",
    ),
    b(
        "episode.fall_height_m",
        0.0,
        1.0,
        "m",
        "the robot stands about 0.1 m high",
    ),
    b(
        "curves.*.half_length_m",
        1e-6,
        0.5,
        "m",
        "foot curves are centimetres long; the legs reach about 0.1 m",
    ),
    b(
        "curves.*.swing_height_m",
        1e-6,
        0.5,
        "m",
        "foot curves are centimetres high; the legs reach about 0.1 m",
    ),
    b(
        "curves.*.stance_depth_m",
        1e-6,
        0.5,
        "m",
        "foot curves are centimetres deep; the legs reach about 0.1 m",
    ),
    b(
        "curves.*.centre_m[*]",
        -1.0,
        1.0,
        "m",
        "relative to the hip; the legs reach about 0.1 m",
    ),
    b("curves.*.tilt_deg", -180.0, 180.0, "degrees", "an angle"),
    b(
        "curves.radius_scale",
        1e-6,
        10.0,
        "",
        "a factor on the curve's radius",
    ),
    b(
        "episode.init_noise.position_xy_m",
        0.0,
        1.0,
        "m",
        "start noise; terrains are about 1.5 m long",
    ),
    b(
        "episode.init_noise.yaw_rad",
        0.0,
        std::f64::consts::PI,
        "rad",
        "a half-width of an angle",
    ),
    b(
        "episode.init_noise.joint_rad",
        0.0,
        std::f64::consts::PI,
        "rad",
        "a half-width of an angle",
    ),
    b(
        "episode.imu.velocity_std_mps",
        0.0,
        100.0,
        "m/s",
        "the robot walks at about 0.1 m/s",
    ),
    b(
        "episode.imu.gyro_std_radps",
        0.0,
        100.0,
        "rad/s",
        "noise far above any rotation the robot makes",
    ),
];

/// Bounds of the robot spec (`models/robot/rat.toml`).
pub const ROBOT_BOUNDS: &[Bound] = &[
    b(
        "simulation.timestep_s",
        1e-5,
        0.05,
        "s",
        "the physics steps of an episode grow as 1/timestep; above 50 ms no engine is stable",
    ),
    b(
        "simulation.gravity_mps2",
        0.0,
        100.0,
        "m/s^2",
        "about 10 times the Earth's",
    ),
    b(
        "*.mass_kg",
        1e-5,
        100.0,
        "kg",
        "the robot weighs about 0.4 kg; engines reject bodies much lighter than 10 mg",
    ),
    b(
        "*.length_m",
        1e-6,
        10.0,
        "m",
        "the robot is about 0.2 m long",
    ),
    b(
        "*.position_m[*]",
        -10.0,
        10.0,
        "m",
        "relative to the trunk; the robot is about 0.2 m long",
    ),
    b(
        "legs.*.kp_nm_per_rad",
        1e-6,
        1e5,
        "N m/rad",
        "stiffer servos make every engine diverge",
    ),
    b(
        "servo.torque_limit_nm",
        1e-6,
        1e3,
        "N m",
        "the servos give 0.4 N m",
    ),
    b(
        "servo.*",
        0.0,
        1e3,
        "",
        "damping and armature far above the servos'",
    ),
    b(
        "servo.command_range_rad[*]",
        -2.0 * std::f64::consts::PI,
        2.0 * std::f64::consts::PI,
        "rad",
        "a motor angle",
    ),
    b(
        "contact.*_friction.*",
        0.0,
        100.0,
        "",
        "friction coefficients are about 1",
    ),
];

/// Bounds of the terrain spec (`models/terrains/*.toml`).
pub const TERRAIN_BOUNDS: &[Bound] = &[
    b(
        "friction.sliding",
        1e-6,
        100.0,
        "",
        "friction coefficients are about 1",
    ),
    b(
        "finish_line_x_m",
        -1e4,
        1e4,
        "m",
        "the robot walks about 0.1 m/s",
    ),
    b(
        "obstacles[*].position_m[*]",
        -1e4,
        1e4,
        "m",
        "far outside any place the robot reaches",
    ),
    b(
        "obstacles[*].rpy_deg[*]",
        -360.0,
        360.0,
        "degrees",
        "an angle",
    ),
    b(
        "obstacles[*].shape.*",
        1e-6,
        1e3,
        "m",
        "sizes above 1 km lose the contact precision of every engine",
    ),
    b(
        "obstacles[*].friction.sliding",
        1e-6,
        100.0,
        "",
        "friction coefficients are about 1",
    ),
];

/// Bounds of the domain randomisation ranges (`models/randomization.toml`, a PPO config's
/// `[randomization]`): both ends of every range lie in these; the sampled robot and terrain are
/// moreover checked against [`ROBOT_BOUNDS`] and [`TERRAIN_BOUNDS`] at both ends
/// ([`DomainRandomization::validate_for`](crate::randomization::DomainRandomization::validate_for)).
pub const RANDOMIZATION_BOUNDS: &[Bound] = &[
    b(
        "mass_scale",
        0.1,
        10.0,
        "",
        "an order of magnitude either way; lighter links make engines reject the bodies",
    ),
    b(
        "friction_scale",
        0.01,
        100.0,
        "",
        "friction must stay positive; 100 times is far beyond any surface",
    ),
    b(
        "kp_scale",
        0.1,
        10.0,
        "",
        "an order of magnitude either way",
    ),
    b(
        "torque_limit_scale",
        0.1,
        10.0,
        "",
        "an order of magnitude either way",
    ),
    b(
        "imu_velocity_std_mps",
        0.0,
        100.0,
        "m/s",
        "as episode.imu.velocity_std_mps",
    ),
    b(
        "imu_gyro_std_radps",
        0.0,
        100.0,
        "rad/s",
        "as episode.imu.gyro_std_radps",
    ),
    b(
        "imu_latency_steps",
        0.0,
        crate::spec::MAX_IMU_LATENCY_STEPS as f64,
        "physics steps",
        "the IMU delay line holds at most 64 samples",
    ),
];
