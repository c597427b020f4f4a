//! Contact conformance scenes: one body on a ground slab (optionally tilted, optionally with a
//! step), under a normal contact of the spec's contact model ([`NormalContact`]), each with an
//! analytic answer.
//!
//! | scene | quantity | analytic answer |
//! |---|---|---|
//! | [`ContactSceneKind::StaticLoad`] | sink of a sphere at rest (m) | `g / (2 pi f)^2` |
//! | [`ContactSceneKind::Bounce`] | rebound / impact speed of a sphere dropped 3 cm | [`NormalContact::restitution`] |
//! | [`ContactSceneKind::InclineSlide`] | acceleration of a box 3 deg above the sticking angle (m/s^2) | `g (sin a - mu cos a)` |
//! | [`ContactSceneKind::InclineStick`] | slip of a box 3 deg below it over 1 s, per frictionless slide | `0` |
//! | [`ContactSceneKind::Drag`] | friction force per weight of a sliding capsule foot | `mu` |
//! | [`ContactSceneKind::StepEdge`] | lift angle of a frictionless sphere after it strikes a 1 cm step edge without gravity (deg) | `acos((z0 - h) / r)` for an inelastic impact |
//!
//! The body's mass is a quarter of the rat twin's (one foot's load); the friction is the pair's
//! sliding coefficient (both geoms carry it, so every combine rule gives it).

use super::{BodySample, SceneComparison, comparison};
use crate::spec::NormalContact;
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Which contact scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactSceneKind {
    /// A sphere at rest on flat ground.
    StaticLoad,
    /// A sphere dropped onto flat ground.
    Bounce,
    /// A box on a slope steeper than its sticking angle.
    InclineSlide,
    /// A box on a slope shallower than its sticking angle.
    InclineStick,
    /// A capsule foot sliding along its axis on flat ground.
    Drag,
    /// A sphere rolling into a step edge, without gravity and friction.
    StepEdge,
}

impl ContactSceneKind {
    /// Every contact scene.
    pub const ALL: [ContactSceneKind; 6] = [
        ContactSceneKind::StaticLoad,
        ContactSceneKind::Bounce,
        ContactSceneKind::InclineSlide,
        ContactSceneKind::InclineStick,
        ContactSceneKind::Drag,
        ContactSceneKind::StepEdge,
    ];

    /// Snake-case name.
    pub fn name(self) -> &'static str {
        match self {
            ContactSceneKind::StaticLoad => "static_load",
            ContactSceneKind::Bounce => "bounce",
            ContactSceneKind::InclineSlide => "incline_slide",
            ContactSceneKind::InclineStick => "incline_stick",
            ContactSceneKind::Drag => "drag",
            ContactSceneKind::StepEdge => "step_edge",
        }
    }
}

/// The dynamic body of a contact scene (body frame at its centre of mass).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum ContactBody {
    /// A solid sphere.
    Sphere {
        /// Radius (m).
        radius_m: f64,
    },
    /// A solid box.
    Box {
        /// Half-extents (m).
        half_extents_m: [f64; 3],
    },
    /// A capsule along the body's `x`.
    CapsuleX {
        /// Radius (m).
        radius_m: f64,
        /// Half-length of the cylinder part (m).
        half_length_m: f64,
    },
}

/// One contact scene. The ground is a slab whose top face passes through the origin, tilted
/// about `+y` by `slope_deg` (descending towards `+x`); a step, when `step_height_m > 0`, is a box
/// on flat ground from `x = step_x_m` on, `step_height_m` tall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactSceneSpec {
    /// Which scene (decides the measurement).
    pub kind: ContactSceneKind,
    /// The normal contact under test.
    pub normal: NormalContact,
    /// Pair sliding friction.
    pub friction: f64,
    /// Body mass (kg).
    pub mass_kg: f64,
    /// Body shape.
    pub body: ContactBody,
    /// Ground tilt (deg).
    pub slope_deg: f64,
    /// Step height (m), 0 for none.
    pub step_height_m: f64,
    /// Where the step begins (m).
    pub step_x_m: f64,
    /// Initial centre of mass (m).
    pub position_m: [f64; 3],
    /// Initial velocity (m/s).
    pub velocity_mps: [f64; 3],
    /// Gravity factor: 1 for the report's gravity, 0 for none (the step edge).
    pub gravity_scale: f64,
    /// Simulated time (s).
    pub duration_s: f64,
}

/// Timestep of the contact scenes (s): the rat twin's.
pub const CONTACT_TIMESTEP_S: f64 = 0.002;

/// Mass of a contact scene's body: a quarter of the rat twin (kg).
pub const CONTACT_BODY_MASS_KG: f64 = 0.0845;

/// The normal contact the scenes test by default: 30 Hz, the damping ratio `zeta`.
pub fn default_normal(zeta: f64) -> NormalContact {
    NormalContact::Compliant {
        natural_frequency_hz: 30.0,
        damping_ratio: zeta,
    }
}

impl ContactSceneSpec {
    /// The scene `kind` under the normal contact `normal`.
    pub fn new(kind: ContactSceneKind, normal: NormalContact) -> ContactSceneSpec {
        let sphere = ContactBody::Sphere { radius_m: 0.01 };
        let flat = ContactSceneSpec {
            kind,
            normal,
            friction: 0.5,
            mass_kg: CONTACT_BODY_MASS_KG,
            body: sphere,
            slope_deg: 0.0,
            step_height_m: 0.0,
            step_x_m: 0.0,
            position_m: [0.0, 0.0, 0.01],
            velocity_mps: [0.0; 3],
            gravity_scale: 1.0,
            duration_s: 1.0,
        };
        let mu: f64 = 0.5;
        let incline = |offset_deg: f64| {
            let slope = mu.atan().to_degrees() + offset_deg;
            let h = [0.02, 0.02, 0.005];
            let n = normal_of(slope);
            ContactSceneSpec {
                body: ContactBody::Box { half_extents_m: h },
                slope_deg: slope,
                position_m: (n * h[2]).into(),
                ..flat
            }
        };
        match kind {
            ContactSceneKind::StaticLoad => flat,
            ContactSceneKind::Bounce => ContactSceneSpec {
                position_m: [0.0, 0.0, 0.04],
                duration_s: 0.3,
                ..flat
            },
            ContactSceneKind::InclineSlide => incline(3.0),
            ContactSceneKind::InclineStick => incline(-3.0),
            ContactSceneKind::Drag => ContactSceneSpec {
                body: ContactBody::CapsuleX {
                    radius_m: 0.005,
                    half_length_m: 0.01,
                },
                position_m: [0.0, 0.0, 0.005],
                velocity_mps: [0.5, 0.0, 0.0],
                duration_s: 0.3,
                ..flat
            },
            ContactSceneKind::StepEdge => ContactSceneSpec {
                body: ContactBody::Sphere { radius_m: 0.02 },
                friction: 0.0,
                step_height_m: 0.01,
                step_x_m: 0.05,
                position_m: [0.0, 0.0, 0.0205],
                velocity_mps: [0.3, 0.0, 0.0],
                gravity_scale: 0.0,
                duration_s: 0.5,
                ..flat
            },
        }
    }

    /// The default scene of `kind`: 30 Hz, damping ratio 0.2 for the bounce, 1 otherwise.
    pub fn default_of(kind: ContactSceneKind) -> ContactSceneSpec {
        let zeta = if kind == ContactSceneKind::Bounce {
            0.2
        } else {
            1.0
        };
        ContactSceneSpec::new(kind, default_normal(zeta))
    }

    /// Orientation of the body (and of the ground slab): the slope's rotation about `+y`.
    pub fn orientation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.slope_deg.to_radians())
    }

    /// Unit normal of the ground.
    pub fn normal(&self) -> Vector3<f64> {
        normal_of(self.slope_deg)
    }

    /// Unit vector down the slope.
    pub fn downhill(&self) -> Vector3<f64> {
        let a = self.slope_deg.to_radians();
        Vector3::new(a.cos(), 0.0, -a.sin())
    }

    /// What is compared, and its analytic value, under gravity `g` (m/s^2).
    pub fn analytic(&self, g: f64) -> (&'static str, f64) {
        let a = self.slope_deg.to_radians();
        match self.kind {
            ContactSceneKind::StaticLoad => (
                "sink at rest (mm)",
                1e3 * self.normal.static_penetration_m(g),
            ),
            ContactSceneKind::Bounce => ("restitution", self.normal.restitution()),
            ContactSceneKind::InclineSlide => (
                "acceleration down the slope (m/s^2)",
                g * (a.sin() - self.friction * a.cos()),
            ),
            ContactSceneKind::InclineStick => ("slip over 1 s per frictionless slide", 0.0),
            ContactSceneKind::Drag => ("friction force per weight", self.friction),
            ContactSceneKind::StepEdge => {
                let (r, dz) = (self.radius(), self.position_m[2] - self.step_height_m);
                (
                    "lift angle after the edge (deg)",
                    (dz / r).acos().to_degrees(),
                )
            }
        }
    }

    fn radius(&self) -> f64 {
        match self.body {
            ContactBody::Sphere { radius_m } | ContactBody::CapsuleX { radius_m, .. } => radius_m,
            ContactBody::Box { half_extents_m } => half_extents_m[2],
        }
    }
}

fn normal_of(slope_deg: f64) -> Vector3<f64> {
    let a = slope_deg.to_radians();
    Vector3::new(a.sin(), 0.0, a.cos())
}

/// The measured quantity of a contact scene's trajectory against its analytic value; `None` when
/// the trajectory holds no measurement (no impact, no sliding phase). A zero analytic value gives
/// the absolute error as the relative error (the quantity is already a ratio).
pub fn compare_contact(
    spec: &ContactSceneSpec,
    g: f64,
    traj: &[BodySample],
) -> Option<SceneComparison> {
    let (quantity, analytic) = spec.analytic(g);
    let first = traj.first()?;
    let last = traj.last()?;
    let measured = match spec.kind {
        ContactSceneKind::StaticLoad => {
            // Mean sink over the last quarter second.
            let tail: Vec<&BodySample> = traj.iter().filter(|s| s.t >= last.t - 0.25).collect();
            let z = tail.iter().map(|s| s.position.z).sum::<f64>() / tail.len() as f64;
            1e3 * (spec.radius() - z)
        }
        ContactSceneKind::Bounce => {
            let impact = traj.iter().map(|s| -s.velocity.z).fold(0.0, f64::max);
            let k = traj.iter().position(|s| -s.velocity.z >= impact)?;
            let rebound = traj[k..].iter().map(|s| s.velocity.z).fold(0.0, f64::max);
            (impact > 0.0).then_some(rebound / impact)?
        }
        ContactSceneKind::InclineSlide => {
            let s = (last.position - first.position).dot(&spec.downhill());
            2.0 * s / (last.t * last.t)
        }
        ContactSceneKind::InclineStick => {
            let s = (last.position - first.position).dot(&spec.downhill());
            let free = 0.5 * g * spec.slope_deg.to_radians().sin() * last.t * last.t;
            s / free
        }
        ContactSceneKind::Drag => {
            // Deceleration fitted over the sliding phase, 80 % to 20 % of the initial speed.
            let v0 = spec.velocity_mps[0];
            let pts: Vec<(f64, f64)> = traj
                .iter()
                .filter(|s| s.velocity.x < 0.8 * v0 && s.velocity.x > 0.2 * v0)
                .map(|s| (s.t, s.velocity.x))
                .collect();
            if pts.len() < 3 {
                return None;
            }
            let n = pts.len() as f64;
            let (mt, mv) = (
                pts.iter().map(|p| p.0).sum::<f64>() / n,
                pts.iter().map(|p| p.1).sum::<f64>() / n,
            );
            let slope = pts.iter().map(|p| (p.0 - mt) * (p.1 - mv)).sum::<f64>()
                / pts.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
            -slope / g
        }
        ContactSceneKind::StepEdge => {
            let v = last.velocity;
            if v.x.hypot(v.z) < 1e-3 {
                return None;
            }
            v.z.atan2(v.x).to_degrees()
        }
    };
    let mut c = comparison(spec.kind.name(), quantity, analytic, measured);
    if analytic == 0.0 {
        c.relative_error = measured;
    }
    Some(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, position: Vector3<f64>, velocity: Vector3<f64>) -> BodySample {
        BodySample {
            t,
            position,
            velocity,
            orientation: UnitQuaternion::identity(),
            angular_velocity: Vector3::zeros(),
        }
    }

    /// A unit-mass spring-damper on the ground, integrated finely (semi-implicit Euler).
    fn spring_damper(spec: &ContactSceneSpec, g: f64, dt: f64) -> Vec<BodySample> {
        let NormalContact::Compliant {
            natural_frequency_hz,
            damping_ratio,
        } = spec.normal
        else {
            panic!()
        };
        let w = 2.0 * std::f64::consts::PI * natural_frequency_hz;
        let r = spec.radius();
        let (mut z, mut v) = (spec.position_m[2], spec.velocity_mps[2]);
        let n = (spec.duration_s / dt).round() as usize;
        let mut out = vec![sample(
            0.0,
            Vector3::new(0.0, 0.0, z),
            Vector3::new(0.0, 0.0, v),
        )];
        for k in 1..=n {
            let pen = r - z;
            let a = -g
                + if pen > 0.0 {
                    (w * w * pen - 2.0 * damping_ratio * w * v).max(0.0)
                } else {
                    0.0
                };
            v += a * dt;
            z += v * dt;
            out.push(sample(
                k as f64 * dt,
                Vector3::new(0.0, 0.0, z),
                Vector3::new(0.0, 0.0, v),
            ));
        }
        out
    }

    #[test]
    fn a_spring_damper_meets_the_static_and_bounce_answers() {
        let g = 9.81;
        let s = ContactSceneSpec::default_of(ContactSceneKind::StaticLoad);
        let c = compare_contact(&s, g, &spring_damper(&s, g, 1e-5)).unwrap();
        assert!(c.relative_error.abs() < 1e-3, "{c:?}");
        assert!((c.analytic - 0.2761).abs() < 1e-4, "{c:?}");
        let b = ContactSceneSpec::default_of(ContactSceneKind::Bounce);
        let c = compare_contact(&b, g, &spring_damper(&b, g, 1e-5)).unwrap();
        // Gravity during the 17 ms contact costs a little of the rebound.
        assert!(c.relative_error.abs() < 0.03, "{c:?}");
        assert!((c.analytic - 0.5717).abs() < 1e-4, "{c:?}");
    }

    #[test]
    fn sliding_and_step_measurements() {
        let g = 9.81;
        let s = ContactSceneSpec::default_of(ContactSceneKind::InclineSlide);
        let (_, a) = s.analytic(g);
        assert!(a > 0.5 && a < 0.6, "{a}");
        let down = s.downhill();
        let traj: Vec<BodySample> = (0..=500)
            .map(|k| {
                let t = k as f64 * 0.002;
                sample(t, down * (0.5 * a * t * t), down * (a * t))
            })
            .collect();
        let c = compare_contact(&s, g, &traj).unwrap();
        assert!(c.relative_error.abs() < 1e-12, "{c:?}");
        let d = ContactSceneSpec::default_of(ContactSceneKind::Drag);
        let traj: Vec<BodySample> = (0..=150)
            .map(|k| {
                let t = k as f64 * 0.002;
                let v = (0.5 - 0.5 * g * t).max(0.0);
                sample(t, Vector3::zeros(), Vector3::new(v, 0.0, 0.0))
            })
            .collect();
        let c = compare_contact(&d, g, &traj).unwrap();
        assert!(c.relative_error.abs() < 1e-9, "{c:?}");
        let e = ContactSceneSpec::default_of(ContactSceneKind::StepEdge);
        let lift = e.analytic(g).1;
        assert!((lift - 0.525f64.acos().to_degrees()).abs() < 1e-9, "{lift}");
        let (c0, s0) = (lift.to_radians().cos(), lift.to_radians().sin());
        let c = compare_contact(
            &e,
            g,
            &[
                sample(0.0, Vector3::zeros(), Vector3::new(0.3, 0.0, 0.0)),
                sample(
                    0.5,
                    Vector3::zeros(),
                    Vector3::new(0.3 * c0 * c0, 0.0, 0.3 * c0 * s0),
                ),
            ],
        )
        .unwrap();
        assert!(c.relative_error.abs() < 1e-9, "{c:?}");
    }
}
