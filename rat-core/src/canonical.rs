//! Canonical physics scenes with analytic answers, for comparing engines' accuracy (in the spirit of
//! Erez, Tassa and Todorov 2015 and leggedrobotics/SimBenchmark).
//!
//! A scene is plain data ([`CanonicalScene`]); each backend crate builds it natively with its engine
//! ([`CanonicalBackend::simulate`]) and returns the body's trajectory, which the functions here
//! compare with the closed-form answer. The rat twin's own servo step response and standing height
//! are measured through the regular [`PhysicsBackend`] (see [`servo_step_response`] and
//! [`standing_settle`]).
//!
//! ```
//! use rat_core::canonical::PendulumSpec;
//! let p = PendulumSpec::default();
//! // Small-angle period of the compound pendulum: 2 pi sqrt(I / (m g L)).
//! let i = p.mass_kg * (p.length_m.powi(2) + 0.4 * p.bob_radius_m.powi(2));
//! let t0 = 2.0 * std::f64::consts::PI * (i / (p.mass_kg * 9.81 * p.length_m)).sqrt();
//! assert!(p.period_s(9.81) > t0); // large amplitude lengthens the period
//! ```

use crate::backend::{PhysicsBackend, SensorFrame};
use crate::env::Env;
use crate::error::BackendError;
use crate::leg::{JointKind, Leg, joint_index};
use crate::scene::CompiledScene;
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

mod contact;
pub use contact::{
    CONTACT_BODY_MASS_KG, CONTACT_TIMESTEP_S, ContactBody, ContactSceneKind, ContactSceneSpec,
    compare_contact, default_normal,
};

/// A body dropped from rest in vacuum (no contact during the run).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FreeFallSpec {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Box half-extents (m).
    pub half_extents_m: [f64; 3],
    /// Initial height of the centre (m).
    pub height_m: f64,
}

impl Default for FreeFallSpec {
    fn default() -> Self {
        FreeFallSpec {
            mass_kg: 0.338,
            half_extents_m: [0.048, 0.0115, 0.025],
            height_m: 10.0,
        }
    }
}

/// A compound pendulum: a solid sphere of `bob_radius_m` whose centre is `length_m` from a
/// frictionless hinge about world `y` at `(0, 0, pivot_height_m)`, released from rest at
/// `initial_angle_rad` (rotation about `+y` from hanging straight down). No contacts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PendulumSpec {
    /// Bob mass (kg).
    pub mass_kg: f64,
    /// Bob radius (m).
    pub bob_radius_m: f64,
    /// Hinge to bob centre (m).
    pub length_m: f64,
    /// Release angle (rad).
    pub initial_angle_rad: f64,
    /// Hinge height (m).
    pub pivot_height_m: f64,
}

impl Default for PendulumSpec {
    fn default() -> Self {
        PendulumSpec {
            mass_kg: 0.1,
            bob_radius_m: 0.02,
            length_m: 0.5,
            initial_angle_rad: 1.0,
            pivot_height_m: 2.0,
        }
    }
}

/// A box launched down a slope with friction. The slope's surface is the plane through
/// `(0, 0, 1)` descending towards `+x` at `slope_deg`; the box starts on it at that point, moving
/// downhill at `initial_speed_mps`. Pair friction `friction` (box and slope both carry it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlidingBoxSpec {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Half-extents in the box frame (m); keep `z` small so it slides rather than tips.
    pub half_extents_m: [f64; 3],
    /// Slope angle (degrees).
    pub slope_deg: f64,
    /// Coulomb friction coefficient of the pair.
    pub friction: f64,
    /// Initial speed down the slope (m/s).
    pub initial_speed_mps: f64,
}

impl Default for SlidingBoxSpec {
    fn default() -> Self {
        SlidingBoxSpec {
            mass_kg: 1.0,
            half_extents_m: [0.05, 0.05, 0.01],
            slope_deg: 10.0,
            friction: 0.5,
            initial_speed_mps: 1.0,
        }
    }
}

/// The canonical scenes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "scene", rename_all = "snake_case")]
pub enum CanonicalScene {
    /// Free fall.
    FreeFall(FreeFallSpec),
    /// Pendulum.
    Pendulum(PendulumSpec),
    /// Box sliding to rest on a slope.
    SlidingBox(SlidingBoxSpec),
    /// A contact scene ([`ContactSceneSpec`]).
    Contact(ContactSceneSpec),
}

/// The state of the scene's one dynamic body at a sample time (world frame, SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodySample {
    /// Time (s).
    pub t: f64,
    /// Centre of mass position (m).
    pub position: Vector3<f64>,
    /// Centre of mass velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Orientation, body to world.
    pub orientation: UnitQuaternion<f64>,
    /// Angular velocity, world frame (rad/s).
    pub angular_velocity: Vector3<f64>,
}

/// Checks the arguments of [`CanonicalBackend::simulate`]: a positive, finite timestep and
/// duration (s) and a finite gravity (m/s^2). Every engine calls it before building anything.
///
/// # Errors
/// [`BackendError::Build`] naming `engine` and the offending argument.
///
/// ```
/// use rat_core::canonical::check_simulate_arguments;
/// assert!(check_simulate_arguments("mujoco", 9.81, 0.002, 1.0).is_ok());
/// assert!(check_simulate_arguments("mujoco", 9.81, 0.0, 1.0).is_err());
/// assert!(check_simulate_arguments("mujoco", f64::NAN, 0.002, 1.0).is_err());
/// ```
pub fn check_simulate_arguments(
    engine: &str,
    gravity_mps2: f64,
    timestep_s: f64,
    duration_s: f64,
) -> Result<(), BackendError> {
    let build = |message: String| BackendError::Build {
        backend: engine.to_string(),
        message,
    };
    for (what, v) in [("timestep", timestep_s), ("duration", duration_s)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(build(format!("{what} {v} s must be positive and finite")));
        }
    }
    if !gravity_mps2.is_finite() {
        return Err(build(format!(
            "gravity {gravity_mps2} m/s^2 must be finite"
        )));
    }
    Ok(())
}

/// Engines that can build the canonical scenes.
pub trait CanonicalBackend {
    /// Engine name.
    fn engine_name() -> &'static str;

    /// Builds `scene` with gravity `gravity_mps2` along `-z`, steps it at `timestep_s` for
    /// `duration_s`, and returns the dynamic body's state after every step (the initial state
    /// first, at `t = 0`).
    ///
    /// # Errors
    /// [`BackendError`] if the engine cannot build or step the scene.
    fn simulate(
        scene: &CanonicalScene,
        gravity_mps2: f64,
        timestep_s: f64,
        duration_s: f64,
    ) -> Result<Vec<BodySample>, BackendError>;
}

impl SlidingBoxSpec {
    /// Unit vector pointing down the slope.
    pub fn downhill(&self) -> Vector3<f64> {
        let a = self.slope_deg.to_radians();
        Vector3::new(a.cos(), 0.0, -a.sin())
    }

    /// Unit normal of the slope surface.
    pub fn normal(&self) -> Vector3<f64> {
        let a = self.slope_deg.to_radians();
        Vector3::new(a.sin(), 0.0, a.cos())
    }

    /// Orientation of the box (and slope): a rotation about `+y` by the slope angle.
    pub fn orientation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.slope_deg.to_radians())
    }

    /// Initial centre of the box: on the surface point `(0, 0, 1)` (m).
    pub fn initial_position(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, 1.0) + self.normal() * self.half_extents_m[2]
    }

    /// Deceleration along the slope, `g (mu cos a - sin a)` (m/s^2); `None` if the box would not stop.
    pub(crate) fn deceleration(&self, g: f64) -> Option<f64> {
        let a = self.slope_deg.to_radians();
        let d = g * (self.friction * a.cos() - a.sin());
        (d > 0.0).then_some(d)
    }

    /// Analytic stopping distance `v0^2 / (2 a)` (m).
    pub fn stopping_distance_m(&self, g: f64) -> Option<f64> {
        self.deceleration(g)
            .map(|a| self.initial_speed_mps.powi(2) / (2.0 * a))
    }
}

impl PendulumSpec {
    /// Moment of inertia about the hinge (kg m^2).
    pub(crate) fn inertia(&self) -> f64 {
        self.mass_kg * (self.length_m.powi(2) + 0.4 * self.bob_radius_m.powi(2))
    }

    /// Exact period for the release amplitude: `4 sqrt(I / (m g L)) K(sin(theta0 / 2))` (s).
    pub fn period_s(&self, g: f64) -> f64 {
        let w = (self.mass_kg * g * self.length_m / self.inertia()).sqrt();
        4.0 / w * elliptic_k((self.initial_angle_rad / 2.0).sin())
    }

    /// Angle from hanging down, about `+y`, of a bob at `position` (rad).
    pub(crate) fn angle_of(&self, position: &Vector3<f64>) -> f64 {
        let r = position - Vector3::new(0.0, 0.0, self.pivot_height_m);
        // Rotation about +y maps (0, 0, -L) to (-L sin t, 0, -L cos t).
        (-r.x).atan2(-r.z)
    }

    /// Total mechanical energy of a sample with the hinge as height reference (J).
    pub(crate) fn energy(&self, s: &BodySample, g: f64) -> f64 {
        let omega = s.angular_velocity.y;
        0.5 * self.inertia() * omega * omega
            + self.mass_kg * g * (s.position.z - self.pivot_height_m)
    }

    /// Initial bob centre (m).
    pub fn initial_position(&self) -> Vector3<f64> {
        let t = self.initial_angle_rad;
        Vector3::new(
            -self.length_m * t.sin(),
            0.0,
            self.pivot_height_m - self.length_m * t.cos(),
        )
    }
}

/// Complete elliptic integral of the first kind `K(k)` by the arithmetic-geometric mean.
fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).max(0.0).sqrt());
    for _ in 0..40 {
        let (na, nb) = ((a + b) / 2.0, (a * b).sqrt());
        a = na;
        b = nb;
        if (a - b).abs() < 1e-16 * a {
            break;
        }
    }
    PI / (2.0 * a)
}

/// Measured against analytic, for one scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneComparison {
    /// Scene name.
    pub scene: &'static str,
    /// What was compared (`"drop after 1 s (m)"`, ...).
    pub quantity: String,
    /// The analytic value.
    pub analytic: f64,
    /// The engine's value.
    pub measured: f64,
    /// `(measured - analytic) / analytic`.
    pub relative_error: f64,
}

fn comparison(
    scene: &'static str,
    quantity: &str,
    analytic: f64,
    measured: f64,
) -> SceneComparison {
    SceneComparison {
        scene,
        quantity: quantity.to_string(),
        analytic,
        measured,
        relative_error: (measured - analytic) / analytic,
    }
}

/// Free fall: the drop after the trajectory's duration against `g t^2 / 2`.
pub fn compare_free_fall(
    spec: &FreeFallSpec,
    g: f64,
    traj: &[BodySample],
) -> Option<SceneComparison> {
    let last = traj.last()?;
    Some(comparison(
        "free_fall",
        &format!("drop after {:.3} s (m)", last.t),
        0.5 * g * last.t * last.t,
        spec.height_m - last.position.z,
    ))
}

/// Pendulum: the mean period over the whole trajectory, from successive downward zero crossings
/// of the angle (interpolated), against the exact period.
pub fn compare_pendulum_period(
    spec: &PendulumSpec,
    g: f64,
    traj: &[BodySample],
) -> Option<SceneComparison> {
    let mut crossings = vec![];
    for w in traj.windows(2) {
        let (a0, a1) = (spec.angle_of(&w[0].position), spec.angle_of(&w[1].position));
        if a0 > 0.0 && a1 <= 0.0 {
            let f = a0 / (a0 - a1);
            crossings.push(w[0].t + f * (w[1].t - w[0].t));
        }
    }
    if crossings.len() < 2 {
        return None;
    }
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    Some(comparison(
        "pendulum",
        "period (s)",
        spec.period_s(g),
        period,
    ))
}

/// Pendulum energy drift: largest `|E(t) - E(0)|` over the trajectory, relative to `m g L` (the
/// swing's energy scale).
pub fn pendulum_energy_drift(spec: &PendulumSpec, g: f64, traj: &[BodySample]) -> Option<f64> {
    let e0 = spec.energy(traj.first()?, g);
    let scale = spec.mass_kg * g * spec.length_m;
    Some(
        traj.iter()
            .map(|s| (spec.energy(s, g) - e0).abs())
            .fold(0.0, f64::max)
            / scale,
    )
}

/// Sliding box: distance travelled along the slope until it stops (speed under 1 mm/s) against
/// `v0^2 / (2 a)`. `None` if it never stops in the trajectory or would not stop analytically.
pub fn compare_sliding_box(
    spec: &SlidingBoxSpec,
    g: f64,
    traj: &[BodySample],
) -> Option<SceneComparison> {
    let analytic = spec.stopping_distance_m(g)?;
    let start = traj.first()?.position;
    let down = spec.downhill();
    let stop = traj.iter().skip(1).find(|s| s.velocity.norm() < 1e-3)?;
    Some(comparison(
        "sliding_box",
        "stopping distance (m)",
        analytic,
        (stop.position - start).dot(&down),
    ))
}

/// Step response of one servo of the twin.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResponse {
    /// Joint name.
    pub joint: String,
    /// Step size (rad).
    pub step_rad: f64,
    /// Time from 10 % to 90 % of the step (s).
    pub rise_time_s: Option<f64>,
    /// Peak overshoot beyond the target, as a fraction of the step.
    pub overshoot: f64,
    /// Mean |error| over the last 50 ms of the window (rad).
    pub steady_error_rad: f64,
    /// Time after which the error stays within 2 % of the step (s).
    pub settling_time_s: Option<f64>,
}

/// Standing on flat ground from the spawn pose.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StandingSettle {
    /// IMU height after 2 s (m).
    pub height_m: f64,
    /// Time after which the height stays within 0.5 mm of its final value (s).
    pub settling_time_s: f64,
    /// IMU speed at the end (m/s).
    pub final_speed_mps: f64,
}

/// Measures the step response of the LF knee servo (the faithful twin's LF reel; a `step_rad` step
/// from the standing target, turned round where it would leave the allowed range: the response's
/// `step_rad` says which) with the robot in free flight, over `window_s`.
///
/// # Errors
/// [`BackendError`] from the backend.
pub fn servo_step_response<B: PhysicsBackend>(
    backend: B,
    scene: &CompiledScene,
    step_rad: f64,
    window_s: f64,
) -> Result<StepResponse, BackendError> {
    let env = Env::new(backend, scene);
    let mut init = env.initial_state(0);
    init.body_position_m.z = 2.0;
    let j = joint_index(Leg::LF, JointKind::Knee);
    let joint = env.model().joints[j].name.clone();
    let dt = scene.timestep_s();
    let mut b = env.into_backend();
    b.reset(&init)?;
    let mut targets = init.joint_targets;
    let start = targets[j];
    // Turned round where the step would leave the joint's range or the servo's command range (the
    // faithful twin's reel stands near the top of its command range), as the conformance kit does.
    let (lo, hi) = {
        let m = &scene.model().joints[j];
        (
            m.range_rad.0.max(m.command_range_rad.0),
            m.range_rad.1.min(m.command_range_rad.1),
        )
    };
    let step_rad = if (lo..=hi).contains(&(start + step_rad)) {
        step_rad
    } else {
        -step_rad
    };
    targets[j] += step_rad;
    b.set_joint_targets(&targets);
    let n = (window_s / dt).round() as usize;
    let mut q = Vec::with_capacity(n);
    for _ in 0..n {
        b.step()?;
        let f: SensorFrame = b.sensors()?;
        q.push((f.sim_time_s, f.joint_positions[j]));
    }
    let frac = |v: f64| (v - start) / step_rad;
    let t10 = q.iter().find(|(_, v)| frac(*v) >= 0.1).map(|p| p.0);
    let t90 = q.iter().find(|(_, v)| frac(*v) >= 0.9).map(|p| p.0);
    let overshoot = q.iter().map(|(_, v)| frac(*v) - 1.0).fold(0.0, f64::max);
    let tail = (0.05 / dt).round() as usize;
    let steady = q
        .iter()
        .rev()
        .take(tail.max(1))
        .map(|(_, v)| (v - targets[j]).abs())
        .sum::<f64>()
        / tail.max(1) as f64;
    let settling = q
        .iter()
        .rposition(|(_, v)| (frac(*v) - 1.0).abs() > 0.02)
        .and_then(|i| q.get(i + 1))
        .map(|p| p.0);
    Ok(StepResponse {
        joint,
        step_rad,
        rise_time_s: t10.zip(t90).map(|(a, b)| b - a),
        overshoot,
        steady_error_rad: steady,
        settling_time_s: settling,
    })
}

/// Measures the twin standing on flat ground for 2 s from the spawn pose.
///
/// # Errors
/// [`BackendError`] from the backend.
pub fn standing_settle<B: PhysicsBackend>(
    backend: B,
    scene: &CompiledScene,
) -> Result<StandingSettle, BackendError> {
    let env = Env::new(backend, scene);
    let init = env.initial_state(0);
    let dt = scene.timestep_s();
    let mut b = env.into_backend();
    b.reset(&init)?;
    b.set_joint_targets(&init.joint_targets);
    let n = (2.0 / dt).round() as usize;
    let mut h = Vec::with_capacity(n);
    let mut last = SensorFrame::default();
    for _ in 0..n {
        b.step()?;
        last = b.sensors()?;
        h.push((last.sim_time_s, last.imu_position_world.z));
    }
    let fin = h.last().map(|p| p.1).unwrap_or(f64::NAN);
    let settle = h
        .iter()
        .rposition(|(_, z)| (z - fin).abs() > 5e-4)
        .map(|i| h[(i + 1).min(h.len() - 1)].0)
        .unwrap_or(0.0);
    Ok(StandingSettle {
        height_m: fin,
        settling_time_s: settle,
        final_speed_mps: last.imu_velocity_world().norm(),
    })
}

/// Exact or finely integrated motions of the canonical scenes, standing in for an engine in tests
/// of the comparisons and of the kit.
#[cfg(test)]
pub(crate) mod reference {
    use super::*;

    fn sample(t: f64, position: Vector3<f64>, velocity: Vector3<f64>, w: f64) -> BodySample {
        BodySample {
            t,
            position,
            velocity,
            orientation: UnitQuaternion::identity(),
            angular_velocity: Vector3::new(0.0, w, 0.0),
        }
    }

    /// The exact free fall under `g` (m/s^2), sampled every `dt` (s) for `n` steps.
    pub(crate) fn free_fall(spec: &FreeFallSpec, g: f64, dt: f64, n: usize) -> Vec<BodySample> {
        (0..=n)
            .map(|k| {
                let t = k as f64 * dt;
                sample(
                    t,
                    Vector3::new(0.0, 0.0, spec.height_m - 0.5 * g * t * t),
                    Vector3::new(0.0, 0.0, -g * t),
                    0.0,
                )
            })
            .collect()
    }

    /// The pendulum by RK4 with `substeps` steps per sample, sampled every `dt` (s) for `n` steps.
    pub(crate) fn pendulum(
        p: &PendulumSpec,
        g: f64,
        dt: f64,
        n: usize,
        substeps: usize,
    ) -> Vec<BodySample> {
        let w2 = p.mass_kg * g * p.length_m / p.inertia();
        let f = |th: f64| -w2 * th.sin();
        let h = dt / substeps as f64;
        let (mut th, mut om) = (p.initial_angle_rad, 0.0f64);
        let mut out = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let pos = Vector3::new(
                -p.length_m * th.sin(),
                0.0,
                p.pivot_height_m - p.length_m * th.cos(),
            );
            out.push(sample(k as f64 * dt, pos, Vector3::zeros(), om));
            for _ in 0..substeps {
                let (k1t, k1o) = (om, f(th));
                let (k2t, k2o) = (om + 0.5 * h * k1o, f(th + 0.5 * h * k1t));
                let (k3t, k3o) = (om + 0.5 * h * k2o, f(th + 0.5 * h * k2t));
                let (k4t, k4o) = (om + h * k3o, f(th + h * k3t));
                th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
                om += h / 6.0 * (k1o + 2.0 * k2o + 2.0 * k3o + k4o);
            }
        }
        out
    }

    /// The box sliding to rest at the analytic deceleration, sampled every `dt` (s) for `n` steps.
    pub(crate) fn sliding_box(b: &SlidingBoxSpec, g: f64, dt: f64, n: usize) -> Vec<BodySample> {
        let a = b.deceleration(g).unwrap_or(0.0);
        let stop = if a > 0.0 {
            b.initial_speed_mps / a
        } else {
            f64::INFINITY
        };
        (0..=n)
            .map(|k| {
                let t = (k as f64 * dt).min(stop);
                sample(
                    k as f64 * dt,
                    b.initial_position()
                        + b.downhill() * (b.initial_speed_mps * t - 0.5 * a * t * t),
                    b.downhill() * (b.initial_speed_mps - a * t),
                    0.0,
                )
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elliptic_k_matches_known_values() {
        assert!((elliptic_k(0.0) - PI / 2.0).abs() < 1e-15);
        // K(sin 45 deg) = 1.8540746773013719
        assert!(
            (elliptic_k(std::f64::consts::FRAC_1_SQRT_2) - 1.854_074_677_301_372).abs() < 1e-13
        );
    }

    #[test]
    fn free_fall_comparison_is_exact_on_the_analytic_motion() {
        let s = FreeFallSpec::default();
        let c = compare_free_fall(&s, 9.81, &reference::free_fall(&s, 9.81, 0.002, 500)).unwrap();
        assert!(c.relative_error.abs() < 1e-12);
        assert!((c.analytic - 0.5 * 9.81).abs() < 1e-12);
    }

    #[test]
    fn pendulum_period_from_a_fine_rk4_integration() {
        let p = PendulumSpec::default();
        let g = 9.81;
        let w2 = p.mass_kg * g * p.length_m / p.inertia();
        let traj = reference::pendulum(&p, g, 1e-4, 100_000, 1);
        let c = compare_pendulum_period(&p, g, &traj).unwrap();
        assert!(c.relative_error.abs() < 1e-5, "{c:?}");
        // The amplitude matters: 1 rad lengthens the period by ~6.6 % over the small-angle one.
        let t0 = 2.0 * PI / w2.sqrt();
        assert!(
            (p.period_s(g) / t0 - 1.0663).abs() < 1e-3,
            "{}",
            p.period_s(g) / t0
        );
        assert!(pendulum_energy_drift(&p, g, &traj).unwrap() < 1e-8);
        assert!((p.angle_of(&p.initial_position()) - p.initial_angle_rad).abs() < 1e-12);
    }

    #[test]
    fn sliding_box_stopping_distance() {
        let s = SlidingBoxSpec::default();
        let a = s.deceleration(9.81).unwrap();
        assert!(
            (a - 9.81 * (0.5 * 10f64.to_radians().cos() - 10f64.to_radians().sin())).abs() < 1e-12
        );
        let d = s.stopping_distance_m(9.81).unwrap();
        let dt = 1e-3;
        let traj: Vec<BodySample> = (0..2000)
            .map(|k| {
                let t = k as f64 * dt;
                let v = (s.initial_speed_mps - a * t).max(0.0);
                let tt = t.min(s.initial_speed_mps / a);
                let x = s.initial_speed_mps * tt - 0.5 * a * tt * tt;
                BodySample {
                    t,
                    position: s.initial_position() + s.downhill() * x,
                    velocity: s.downhill() * v,
                    orientation: s.orientation(),
                    angular_velocity: Vector3::zeros(),
                }
            })
            .collect();
        let c = compare_sliding_box(&s, 9.81, &traj).unwrap();
        assert!(c.relative_error.abs() < 1e-3, "{c:?} vs {d}");
        let steep = SlidingBoxSpec {
            slope_deg: 40.0,
            ..s
        };
        assert_eq!(steep.stopping_distance_m(9.81), None);
        assert!((s.orientation() * Vector3::x() - s.downhill()).norm() < 1e-12);
    }
}
