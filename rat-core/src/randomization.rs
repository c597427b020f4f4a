//! Domain randomisation: per-episode perturbations of the robot and the IMU, drawn from a seed.
//!
//! Specs are plain data, so randomising dynamics means sampling a perturbed [`Scene`] and building
//! a fresh backend from it; IMU noise and latency are applied by the env
//! ([`Env::set_imu_noise`](crate::env::Env::set_imu_noise)).
//!
//! ```
//! use rat_core::randomization::{DomainRandomization, Range};
//! use rat_core::spec::{ImuNoiseSpec, Scene};
//! let dr = DomainRandomization { mass_scale: Range::new(0.9, 1.1), ..DomainRandomization::default() };
//! let base = Scene::shipped("flat").unwrap();
//! let (scene, _imu) = dr.sample(&base, ImuNoiseSpec::default(), 42).unwrap();
//! let ratio = scene.robot.total_mass_kg() / base.robot.total_mass_kg();
//! assert!((0.9..=1.1).contains(&ratio));
//! assert_eq!(dr.sample(&base, ImuNoiseSpec::default(), 42).unwrap().0, scene); // seeded
//! ```

use crate::error::SpecError;
use crate::spec::{ImuNoiseSpec, Scene};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A closed interval `[low, high]` sampled uniformly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Range {
    /// Lower bound.
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

impl Range {
    /// `[low, high]`.
    pub const fn new(low: f64, high: f64) -> Self {
        Range { low, high }
    }

    /// The degenerate interval `[v, v]`.
    pub const fn fixed(v: f64) -> Self {
        Range { low: v, high: v }
    }

    fn sample(&self, rng: &mut ChaCha8Rng) -> f64 {
        if self.high > self.low {
            rng.random_range(self.low..=self.high)
        } else {
            self.low
        }
    }

    fn validate(&self, field: &str, min: f64) -> Result<(), SpecError> {
        if !(self.low.is_finite()
            && self.high.is_finite()
            && self.low <= self.high
            && self.low >= min)
        {
            return Err(SpecError::invalid(
                "randomization",
                field,
                format!("[{}, {}]", self.low, self.high),
                format!("must be a finite interval with {min} <= low <= high"),
            ));
        }
        Ok(())
    }

    /// Whether the range is a single value.
    pub(crate) fn is_fixed(&self) -> bool {
        self.low == self.high
    }
}

/// Ranges of the per-episode perturbations. The default perturbs nothing; a field left out of a
/// serialised table keeps its default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DomainRandomization {
    /// Factor on every mass (the centre of mass and inertia shapes stay).
    pub mass_scale: Range,
    /// Factor on every friction coefficient of robot and terrain.
    pub friction_scale: Range,
    /// Factor on the servos' position gains.
    pub kp_scale: Range,
    /// Factor on the servos' torque limit.
    pub torque_limit_scale: Range,
    /// IMU velocity noise standard deviation (m/s).
    pub imu_velocity_std_mps: Range,
    /// IMU gyro noise standard deviation (rad/s).
    pub imu_gyro_std_radps: Range,
    /// IMU latency (physics steps, rounded down).
    pub imu_latency_steps: Range,
}

impl Default for DomainRandomization {
    fn default() -> Self {
        DomainRandomization {
            mass_scale: Range::fixed(1.0),
            friction_scale: Range::fixed(1.0),
            kp_scale: Range::fixed(1.0),
            torque_limit_scale: Range::fixed(1.0),
            imu_velocity_std_mps: Range::fixed(0.0),
            imu_gyro_std_radps: Range::fixed(0.0),
            imu_latency_steps: Range::fixed(0.0),
        }
    }
}

impl DomainRandomization {
    /// True if nothing is perturbed.
    pub fn is_identity(&self) -> bool {
        *self == DomainRandomization::default()
    }

    /// Checks the ranges.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] for an empty, negative or non-finite range, or one outside
    /// [`RANDOMIZATION_BOUNDS`](crate::limits::RANDOMIZATION_BOUNDS).
    pub fn validate(&self) -> Result<(), SpecError> {
        self.mass_scale.validate("randomization.mass_scale", 1e-3)?;
        self.friction_scale
            .validate("randomization.friction_scale", 0.0)?;
        self.kp_scale.validate("randomization.kp_scale", 1e-3)?;
        self.torque_limit_scale
            .validate("randomization.torque_limit_scale", 1e-3)?;
        self.imu_velocity_std_mps
            .validate("randomization.imu_velocity_std_mps", 0.0)?;
        self.imu_gyro_std_radps
            .validate("randomization.imu_gyro_std_radps", 0.0)?;
        self.imu_latency_steps
            .validate("randomization.imu_latency_steps", 0.0)?;
        for (name, r) in self.ranges() {
            let bound = crate::limits::bound(crate::limits::RANDOMIZATION_BOUNDS, name);
            for (end, v) in [("low", r.low), ("high", r.high)] {
                bound.check("randomization", &format!("randomization.{name}.{end}"), v)?;
            }
        }
        Ok(())
    }

    /// The ranges with their field names.
    fn ranges(&self) -> [(&'static str, Range); 7] {
        [
            ("mass_scale", self.mass_scale),
            ("friction_scale", self.friction_scale),
            ("kp_scale", self.kp_scale),
            ("torque_limit_scale", self.torque_limit_scale),
            ("imu_velocity_std_mps", self.imu_velocity_std_mps),
            ("imu_gyro_std_radps", self.imu_gyro_std_radps),
            ("imu_latency_steps", self.imu_latency_steps),
        ]
    }

    /// Checks the ranges ([`validate`](Self::validate)) and that every sample of `base` is a
    /// valid scene: every perturbed field depends on one factor only, monotonically, so the
    /// scenes at both ends of all ranges (all factors at `low`, all at `high`) are validated
    /// like any robot and terrain. A range the specs would reject later is rejected up front.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] naming the range (`randomization.<range>`) and, in its reason,
    /// the field of the robot or terrain a sample at that end would break.
    pub fn validate_for(&self, base: &Scene) -> Result<(), SpecError> {
        self.validate()?;
        for end in ["low", "high"] {
            let pick = |r: Range| if end == "low" { r.low } else { r.high };
            let scene = Self::perturbed(
                base,
                pick(self.mass_scale),
                pick(self.friction_scale),
                pick(self.kp_scale),
                pick(self.torque_limit_scale),
            );
            let checked = scene
                .robot
                .validate()
                .and_then(|()| scene.terrain.validate());
            if let Err(e) = checked {
                let (range, value) = match &e {
                    SpecError::Invalid { field, .. } if field.contains("mass") => {
                        ("mass_scale", self.mass_scale)
                    }
                    SpecError::Invalid { field, .. } if field.contains("friction") => {
                        ("friction_scale", self.friction_scale)
                    }
                    SpecError::Invalid { field, .. } if field.contains("kp_") => {
                        ("kp_scale", self.kp_scale)
                    }
                    _ => ("torque_limit_scale", self.torque_limit_scale),
                };
                return Err(SpecError::invalid(
                    "randomization",
                    format!("randomization.{range}.{end}"),
                    pick(value),
                    format!("a sample at this end gives an invalid scene: {e}"),
                ));
            }
        }
        Ok(())
    }

    /// `base` with the factors applied, as a sample with these values would have them: every
    /// mass (and the faithful links' inertias) times `mass`, every sliding friction coefficient of
    /// robot and terrain times `friction`, the servos' position gains times `kp` and their torque
    /// limit times `torque`. The result is not validated (see [`sample`](Self::sample)).
    pub fn perturbed(base: &Scene, mass: f64, friction: f64, kp: f64, torque: f64) -> Scene {
        let mut scene = base.clone();
        let r = &mut scene.robot;
        for p in &mut r.trunk.parts {
            p.mass_kg *= mass;
        }
        for d in [&mut r.legs.front, &mut r.legs.hind] {
            d.thigh_mass_kg *= mass;
            d.shank_mass_kg *= mass;
            d.foot_mass_kg *= mass;
            d.servo_mass_kg *= mass;
            d.kp_nm_per_rad *= kp;
        }
        if let Some(f) = r.faithful.as_mut() {
            // The faithful twin's links carry their mass and inertia explicitly: both scale.
            let scale = |l: &mut crate::spec::LinkSpec| {
                l.mass_kg *= mass;
                for v in l.inertia_kgm2.iter_mut().flatten() {
                    *v *= mass;
                }
            };
            scale(&mut f.trunk);
            for leg in [&mut f.front, &mut f.hind] {
                scale(&mut leg.thigh);
                scale(&mut leg.shank);
                scale(&mut leg.foot);
                scale(&mut leg.reel.link);
            }
        }
        r.servo.torque_limit_nm *= torque;
        r.contact.foot_friction.sliding *= friction;
        r.contact.body_friction.sliding *= friction;
        scene.terrain.friction.sliding *= friction;
        for o in &mut scene.terrain.obstacles {
            if let Some(f) = o.friction.as_mut() {
                f.sliding *= friction;
            }
        }
        scene
    }

    /// Samples a perturbed scene and IMU spec from `seed`. `imu` is the base (its values are
    /// replaced by samples where the ranges are not fixed at zero).
    ///
    /// # Errors
    /// [`SpecError`] when the ranges are invalid or the perturbed robot fails validation.
    pub fn sample(
        &self,
        base: &Scene,
        imu: ImuNoiseSpec,
        seed: u64,
    ) -> Result<(Scene, ImuNoiseSpec), SpecError> {
        self.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xD1B5_4A32_D192_ED03);
        let mass = self.mass_scale.sample(&mut rng);
        let friction = self.friction_scale.sample(&mut rng);
        let kp = self.kp_scale.sample(&mut rng);
        let torque = self.torque_limit_scale.sample(&mut rng);
        let scene = Self::perturbed(base, mass, friction, kp, torque);
        scene.robot.validate()?;
        scene.terrain.validate()?;
        let mut out = imu;
        if !(self.imu_velocity_std_mps.is_fixed() && self.imu_velocity_std_mps.low == 0.0) {
            out.velocity_std_mps = self.imu_velocity_std_mps.sample(&mut rng);
        }
        if !(self.imu_gyro_std_radps.is_fixed() && self.imu_gyro_std_radps.low == 0.0) {
            out.gyro_std_radps = self.imu_gyro_std_radps.sample(&mut rng);
        }
        if !(self.imu_latency_steps.is_fixed() && self.imu_latency_steps.low == 0.0) {
            out.latency_steps = self.imu_latency_steps.sample(&mut rng).floor() as u32;
        }
        out.validate()?;
        Ok((scene, out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_changes_nothing() {
        let base = Scene::shipped("planks").unwrap();
        let (s, imu) = DomainRandomization::default()
            .sample(&base, ImuNoiseSpec::default(), 1)
            .unwrap();
        assert_eq!(s, base);
        assert_eq!(imu, ImuNoiseSpec::default());
        assert!(DomainRandomization::default().is_identity());
    }

    #[test]
    fn ranges_are_respected_and_seeded() {
        let dr = DomainRandomization {
            mass_scale: Range::new(0.8, 1.2),
            friction_scale: Range::new(0.7, 1.0),
            kp_scale: Range::new(0.5, 1.5),
            torque_limit_scale: Range::new(0.9, 1.1),
            imu_velocity_std_mps: Range::new(0.0, 0.05),
            imu_gyro_std_radps: Range::new(0.0, 0.1),
            imu_latency_steps: Range::new(0.0, 10.0),
        };
        let base = Scene::shipped("flat").unwrap();
        let mut distinct = std::collections::HashSet::new();
        for seed in 0..50 {
            let (s, imu) = dr.sample(&base, ImuNoiseSpec::default(), seed).unwrap();
            let m = s.robot.total_mass_kg() / base.robot.total_mass_kg();
            assert!((0.8..=1.2).contains(&m));
            let f = s.robot.contact.foot_friction.sliding / 1.4;
            assert!((0.7 - 1e-12..=1.0 + 1e-12).contains(&f));
            assert!(imu.latency_steps <= 10);
            distinct.insert(format!("{m:.6}"));
        }
        assert!(distinct.len() > 40);
        let bad = DomainRandomization {
            kp_scale: Range::new(2.0, 1.0),
            ..DomainRandomization::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn ranges_the_specs_would_reject_are_rejected_up_front() {
        let base = Scene::shipped("planks").unwrap();
        for (toml, field) in [
            (
                "friction_scale = { low = 0.0, high = 1.0 }",
                "friction_scale.low",
            ),
            ("mass_scale = { low = 0.001, high = 1.0 }", "mass_scale.low"),
            ("kp_scale = { low = 1.0, high = 1e300 }", "kp_scale.high"),
            // Within the range bounds, but a 10-fold kp on the shipped 300 N m/rad is fine while
            // 5000-fold torque is not: the scene check catches what the range bounds let pass.
            ("torque_limit_scale = { low = 1.0, high = 10.0 }", ""),
        ] {
            let dr: DomainRandomization = toml::from_str(toml).unwrap();
            match dr.validate_for(&base) {
                Ok(()) => assert!(field.is_empty(), "{toml} passed"),
                Err(SpecError::Invalid { field: f, .. }) => {
                    assert_eq!(f, format!("randomization.{field}"), "{toml}")
                }
                Err(e) => panic!("{e}"),
            }
        }
        let mut r = base.clone();
        r.robot.legs.front.thigh_mass_kg = 2e-5;
        let dr = DomainRandomization {
            mass_scale: Range::new(0.2, 1.0),
            ..DomainRandomization::default()
        };
        let e = dr.validate_for(&r).unwrap_err().to_string();
        assert!(
            e.contains("randomization.mass_scale.low") && e.contains("thigh_mass_kg"),
            "{e}"
        );
        DomainRandomization::default().validate_for(&base).unwrap();
    }

    #[test]
    fn the_faithful_twin_scales_its_link_masses_and_inertias() {
        let base = Scene {
            robot: crate::spec::RobotSpec::faithful(),
            terrain: crate::spec::TerrainSpec::named("flat").unwrap(),
        };
        let dr = DomainRandomization {
            mass_scale: Range::fixed(1.1),
            ..DomainRandomization::default()
        };
        let (s, _) = dr.sample(&base, ImuNoiseSpec::default(), 3).unwrap();
        let ratio = s.robot.total_mass_kg() / base.robot.total_mass_kg();
        assert!((ratio - 1.1).abs() < 1e-12, "{ratio}");
        let (a, b) = (base.robot.faithful.unwrap(), s.robot.faithful.unwrap());
        assert!(
            (b.front.shank.inertia_kgm2[1][1] / a.front.shank.inertia_kgm2[1][1] - 1.1).abs()
                < 1e-12
        );
        assert_eq!(a.front.shank.com_m, b.front.shank.com_m);
    }
}
