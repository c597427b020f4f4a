//! Closed-form leg kinematics of the rat robot (paper eq. 1 and 8) and the transmission from motor
//! signals to the joint angles of the rigid twin.
//!
//! # Conventions
//! Each leg moves in its sagittal plane. Points in that plane are [`PlanePoint`]s relative to the hip
//! axis: `x` forward, `z` up (REP 103, metres). Angles called *swing angles* (`psi`) are measured from
//! the downward vertical towards `+x` (forward). Joint angles of the rigid twin are rotations about
//! the body's `+y` (left) axis by the right-hand rule, so a positive hip angle swings the leg
//! *backwards*: `hip = -psi_thigh`. The zero of every joint is the straight leg hanging down.
//!
//! # Geometry
//! The thigh `l1` runs from the hip `O` to the knee `K`. The shank is two rigid segments: `l3` from
//! the knee to the ankle, then `l4`, bent by `alpha` from `l3`, to the foot point `F`. The effective
//! shank `l_a = |KF| = sqrt(l3^2 + l4^2 - 2 l3 l4 cos(pi - alpha))` makes the angle `beta` with `l3`.
//! The front knee sits behind the hip-foot line (an elbow), the hind knee in front of it.
//! With `gamma_a` the interior angle at the knee between `KO` and `KF` (triangle `l1`, `l_a`, `|OF|`),
//! the interior angle between the thigh and `l3` is `gamma_3 = gamma_a + beta` (front) or
//! `gamma_a - beta` (hind). The tendon runs from the reel at the hip to the anchor `B` on `l3`, `l2`
//! from the knee, so `|OB|^2 = l1^2 + l2^2 - 2 l1 l2 cos(gamma_3)`.
//!
//! # Motor signals (eq. 8)
//! Motor 1 is the thigh swing angle `q1 = psi_thigh`; motor 2 winds the tendon on a reel of radius
//! `rp`: `q2 = (|OB| - lr0) / rp`. The hind leg's signals are negated (its servos are mounted
//! mirrored). Signals are clipped to the command range (eq. 1, `[-pi/2, pi/2]`, `+-1.57 rad` in the
//! authors' model).
//!
//! # Transmission
//! [`LegGeometry::motors_to_joints`] is the inverse map. It is a bijection between the motor box and
//! the joint angles the motors can reach; outside the triangle inequality of `(l1, l2, |OB|)` the
//! tendon is slack (or fully wound) and the knee saturates, which is reported.
//!
//! ```
//! use rat_core::kinematics::{LegGeometry, PlanePoint};
//! use rat_core::spec::RobotSpec;
//! use rat_core::leg::Leg;
//!
//! let robot = RobotSpec::shipped();
//! let front = LegGeometry::new(Leg::LF, &robot.legs.front.links).unwrap();
//! let target = PlanePoint::new(0.01, -0.045);
//! let sol = front.inverse(target).unwrap();
//! let back = front.foot_from_joints(sol.joints);
//! assert!((back.x - target.x).abs() < 1e-12 && (back.z - target.z).abs() < 1e-12);
//! ```

use crate::error::{KinematicsError, SpecError};
use crate::fastmath::{fmax, fmin};
use crate::leg::{Leg, LegKind};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

mod solver;
mod solver_n;

pub(crate) use solver::{IkParams, IkParams4, solve, solve4};
pub(crate) use solver_n::{IkParamsN, knee_n, motor1_n, reach_n, reachable, tendon_n, thigh_n};

/// Link lengths of one leg design (metres, radians), as given by the authors' model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkLengths {
    /// Rest length of the tendon at motor 2 = 0 (m).
    pub lr0_m: f64,
    /// Radius of motor 2's tendon reel (m).
    pub rp_m: f64,
    /// Thigh length, hip to knee (m).
    pub l1_m: f64,
    /// Distance of the tendon anchor `B` from the knee along `l3` (m).
    pub l2_m: f64,
    /// Upper shank segment, knee to ankle (m).
    pub l3_m: f64,
    /// Foot segment, ankle to foot point (m).
    pub l4_m: f64,
    /// Bend between `l3` and `l4` (degrees).
    pub alpha_deg: f64,
}

/// A point in a leg's sagittal plane relative to its hip axis: `x` forward, `z` up (metres).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlanePoint {
    /// Forward coordinate (m).
    pub x: f64,
    /// Upward coordinate (m).
    pub z: f64,
}

impl PlanePoint {
    /// A point from its forward and upward coordinates (m).
    pub const fn new(x: f64, z: f64) -> Self {
        PlanePoint { x, z }
    }

    /// Distance from the hip axis (m).
    pub fn norm(self) -> f64 {
        self.x.hypot(self.z)
    }
}

/// The two motor signals of a leg (radians of servo rotation).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MotorSignals {
    /// Motor 1, thigh (rad).
    pub q1: f64,
    /// Motor 2, tendon reel (rad).
    pub q2: f64,
}

/// The two joint angles of a leg of the rigid twin (radians about body `+y`, zero = straight down).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JointAngles {
    /// Hip joint (rad).
    pub hip: f64,
    /// Knee joint (rad), relative to the thigh.
    pub knee: f64,
}

/// Result of inverse kinematics: joint angles of the twin and the motor signals that produce them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegSolution {
    /// Joint angles (rad).
    pub joints: JointAngles,
    /// Unclipped motor signals (rad).
    pub motors: MotorSignals,
}

/// Result of the motor-to-joint transmission.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transmission {
    /// Joint angles (rad).
    pub joints: JointAngles,
    /// True when motor 2 lies outside the range where the tendon is taut and the knee saturated
    /// at its extension (or folding) limit.
    pub saturated: bool,
}

/// Validated geometry of one leg with everything the closed forms need precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    leg: Leg,
    links: LinkLengths,
    l_a: f64,
    beta: f64,
    cos_beta: f64,
    sin_beta: f64,
    alpha: f64,
    min_reach: f64,
    max_reach: f64,
    /// `+1` front, `-1` hind: the sign of `beta` in `gamma_3` and of the motor signals.
    sign: f64,
    ik: IkParams,
}

/// Interior angle opposite side `c` in a triangle with sides `a`, `b`, `c`, accurate even for
/// near-degenerate triangles (Kahan's stable Heron formula for the sine, law of cosines for the
/// cosine). Sides must satisfy the triangle inequality up to rounding; the result is in `[0, pi]`.
fn angle_opposite(a: f64, b: f64, c: f64) -> f64 {
    let cos = (a * a + b * b - c * c) / (2.0 * a * b);
    // Sort sides descending for Kahan's formula.
    let (mut x, mut y, mut z) = (a, b, c);
    if x < y {
        std::mem::swap(&mut x, &mut y);
    }
    if y < z {
        std::mem::swap(&mut y, &mut z);
    }
    if x < y {
        std::mem::swap(&mut x, &mut y);
    }
    let p = (x + (y + z)) * (z - (x - y)) * (z + (x - y)) * (x + (y - z));
    let area = 0.25 * p.max(0.0).sqrt();
    let sin = 2.0 * area / (a * b);
    sin.atan2(cos)
}

impl LegGeometry {
    /// Validates `links` for `leg` and precomputes `l_a`, `beta` and the reach.
    ///
    /// # Errors
    /// [`SpecError::Invalid`] when a length is not positive and finite, `alpha` is outside
    /// `[0, 180)` degrees, or `l2 > l3` (the tendon anchor must lie on the upper shank).
    pub fn new(leg: Leg, links: &LinkLengths) -> Result<Self, SpecError> {
        let what = "robot";
        let prefix = match leg.kind() {
            LegKind::Front => "legs.front.links",
            LegKind::Hind => "legs.hind.links",
        };
        for (name, v) in [
            ("lr0_m", links.lr0_m),
            ("rp_m", links.rp_m),
            ("l1_m", links.l1_m),
            ("l2_m", links.l2_m),
            ("l3_m", links.l3_m),
            ("l4_m", links.l4_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SpecError::invalid(
                    what,
                    format!("{prefix}.{name}"),
                    v,
                    "must be a positive, finite length in metres",
                ));
            }
        }
        if !(links.alpha_deg.is_finite() && (0.0..180.0).contains(&links.alpha_deg)) {
            return Err(SpecError::invalid(
                what,
                format!("{prefix}.alpha_deg"),
                links.alpha_deg,
                "must lie in [0, 180) degrees",
            ));
        }
        if links.l2_m > links.l3_m {
            return Err(SpecError::invalid(
                what,
                format!("{prefix}.l2_m"),
                links.l2_m,
                format!(
                    "the tendon anchor must lie on l3 (l2 <= l3 = {})",
                    links.l3_m
                ),
            ));
        }
        let alpha = links.alpha_deg.to_radians();
        let (l3, l4) = (links.l3_m, links.l4_m);
        let l_a = (l3 * l3 + l4 * l4 - 2.0 * l3 * l4 * (PI - alpha).cos()).sqrt();
        // beta: angle at the knee between l3 and l_a, opposite l4 in triangle (l3, l4, l_a).
        let beta = angle_opposite(l3, l_a, l4);
        let sign = match leg.kind() {
            LegKind::Front => 1.0,
            LegKind::Hind => -1.0,
        };
        let (min_reach, max_reach) = ((links.l1_m - l_a).abs(), links.l1_m + l_a);
        let (l1, l2) = (links.l1_m, links.l2_m);
        let ik = IkParams {
            max_reach,
            min_reach,
            slack: 1e-12 * max_reach,
            l1sq: l1 * l1,
            lasq: l_a * l_a,
            sign,
            inv_2l1la: 1.0 / (2.0 * l1 * l_a),
            cos_beta: beta.cos(),
            sin_beta: beta.sin(),
            ob_c0: l1 * l1 + l2 * l2,
            ob_c1: 2.0 * l1 * l2,
            lr0: links.lr0_m,
            inv_rp: 1.0 / links.rp_m,
        };
        Ok(LegGeometry {
            leg,
            links: *links,
            l_a,
            beta,
            cos_beta: beta.cos(),
            sin_beta: beta.sin(),
            alpha,
            min_reach,
            max_reach,
            sign,
            ik,
        })
    }

    /// The leg this geometry belongs to.
    pub fn leg(&self) -> Leg {
        self.leg
    }

    /// The link lengths.
    pub fn links(&self) -> &LinkLengths {
        &self.links
    }

    /// Effective shank length `l_a` (m).
    pub fn effective_shank(&self) -> f64 {
        self.l_a
    }

    /// Angle `beta` between `l3` and the effective shank (rad).
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Bend `alpha` between `l3` and `l4` (rad).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Reachable distances from the hip `[|l1 - l_a|, l1 + l_a]` (m).
    pub fn reach(&self) -> (f64, f64) {
        (self.min_reach, self.max_reach)
    }

    /// Inverse kinematics (eq. 8): joint angles and motor signals that put the foot at `target`.
    ///
    /// Closed form with two `atan2` and three square roots: with `S = l1 + l_a`, `D = |l1 - l_a|`
    /// and `d = |target|`, the triangle `(l1, l_a, d)` has `16 A^2 = (S - d)(S + d)(d - D)(d + D)`
    /// (a product that stays accurate near the edges of the workspace); the knee interior angle is
    /// `atan2(4A, l1^2 + l_a^2 - d^2)` and the thigh angle the direction of the target turned by
    /// the hip's interior angle `atan2(4A, l1^2 + d^2 - l_a^2)`, folded into one `atan2`.
    ///
    /// # Errors
    /// [`KinematicsError::NonFinite`] for a NaN/infinite target, [`KinematicsError::Unreachable`]
    /// when `|target|` lies outside [`reach`](Self::reach) (beyond a relative rounding slack of 1e-12).
    #[inline]
    pub fn inverse(&self, target: PlanePoint) -> Result<LegSolution, KinematicsError> {
        let r = solve(&self.ik, target.x, target.z);
        if r.ok {
            return Ok(LegSolution {
                joints: JointAngles {
                    hip: r.hip,
                    knee: r.knee,
                },
                motors: MotorSignals { q1: r.q1, q2: r.q2 },
            });
        }
        let PlanePoint { x, z } = target;
        if !(x.is_finite() && z.is_finite()) {
            return Err(KinematicsError::NonFinite {
                leg: self.leg,
                x_m: x,
                z_m: z,
            });
        }
        Err(KinematicsError::Unreachable {
            leg: self.leg,
            x_m: x,
            z_m: z,
            distance_m: (x * x + z * z).sqrt(),
            min_reach_m: self.min_reach,
            max_reach_m: self.max_reach,
        })
    }

    /// The precomputed constants of [`solve`].
    pub(crate) fn ik_params(&self) -> &IkParams {
        &self.ik
    }

    /// Joint angles from the thigh swing angle and the knee interior angle.
    #[inline]
    fn joints_from_config(&self, psi_thigh: f64, gamma_a: f64) -> JointAngles {
        JointAngles {
            hip: -psi_thigh,
            knee: self.sign * (gamma_a - PI),
        }
    }

    /// Motor signals from the thigh swing angle and the knee interior angle.
    #[inline]
    fn motors_from_config(&self, psi_thigh: f64, gamma_a: f64) -> MotorSignals {
        // cos(gamma_a + sign * beta)
        let cos_g3 = gamma_a.cos() * self.cos_beta - self.sign * gamma_a.sin() * self.sin_beta;
        self.motors_from_cos(psi_thigh, cos_g3)
    }

    /// Motor signals from the thigh swing angle and `cos(gamma_3)`.
    #[inline]
    fn motors_from_cos(&self, psi_thigh: f64, cos_g3: f64) -> MotorSignals {
        let LinkLengths {
            l1_m: l1,
            l2_m: l2,
            lr0_m,
            rp_m,
            ..
        } = self.links;
        let ob = (l1 * l1 + l2 * l2 - 2.0 * l1 * l2 * cos_g3).max(0.0).sqrt();
        MotorSignals {
            q1: self.sign * psi_thigh,
            q2: self.sign * (ob - lr0_m) / rp_m,
        }
    }

    /// Thigh swing angle and knee interior angle from joint angles.
    #[inline]
    fn config_from_joints(&self, j: JointAngles) -> (f64, f64) {
        (-j.hip, PI + self.sign * j.knee)
    }

    /// Forward kinematics of the rigid twin: the foot point for the given joint angles.
    #[inline]
    pub fn foot_from_joints(&self, j: JointAngles) -> PlanePoint {
        let (psi_t, gamma_a) = self.config_from_joints(j);
        let psi_s = psi_t + self.sign * (PI - gamma_a);
        let l1 = self.links.l1_m;
        let (st, ct) = psi_t.sin_cos();
        let (ss, cs) = psi_s.sin_cos();
        PlanePoint::new(l1 * st + self.l_a * ss, -l1 * ct - self.l_a * cs)
    }

    /// Knee position for the given joint angles (hip frame, m).
    pub fn knee_from_joints(&self, j: JointAngles) -> PlanePoint {
        let (st, ct) = (-j.hip).sin_cos();
        PlanePoint::new(self.links.l1_m * st, -self.links.l1_m * ct)
    }

    /// Motor signals that hold the given joint angles (the inverse transmission).
    pub fn joints_to_motors(&self, j: JointAngles) -> MotorSignals {
        let (psi_t, gamma_a) = self.config_from_joints(j);
        self.motors_from_config(psi_t, gamma_a)
    }

    /// The transmission: joint angles of the rigid twin produced by the motor signals `m`.
    ///
    /// Motor 2 sets the tendon length `|OB| = lr0 + rp q2` (sign-flipped for hind legs). Where
    /// `(l1, l2, |OB|)` is no triangle the knee saturates and `saturated` is set.
    pub fn motors_to_joints(&self, m: MotorSignals) -> Transmission {
        let LinkLengths {
            l1_m: l1,
            l2_m: l2,
            lr0_m,
            rp_m,
            ..
        } = self.links;
        let psi_t = self.sign * m.q1;
        let ob_raw = lr0_m + self.sign * m.q2 * rp_m;
        let (lo, hi) = ((l1 - l2).abs(), l1 + l2);
        let ob = ob_raw.clamp(lo, hi);
        let mut saturated = ob != ob_raw;
        let gamma_3 = angle_opposite(l1, l2, ob);
        let gamma_a_raw = gamma_3 - self.sign * self.beta;
        let gamma_a = gamma_a_raw.clamp(0.0, PI);
        saturated |= gamma_a != gamma_a_raw;
        Transmission {
            joints: self.joints_from_config(psi_t, gamma_a),
            saturated,
        }
    }

    /// Whether the tendon can hold these joint angles: the interior angle `gamma_3` between the
    /// thigh and `l3` lies in `[0, pi]`. The transmission is a bijection on this set (intersected with
    /// the motor command box); outside it the shank would have to fold through the tendon anchor.
    pub fn tendon_taut(&self, j: JointAngles) -> bool {
        let (_, gamma_a) = self.config_from_joints(j);
        let g3 = gamma_a + self.sign * self.beta;
        (0.0..=PI).contains(&g3)
    }

    /// Forward kinematics from motor signals: transmission, then [`foot_from_joints`](Self::foot_from_joints).
    pub fn foot_from_motors(&self, m: MotorSignals) -> PlanePoint {
        self.foot_from_joints(self.motors_to_joints(m).joints)
    }

    /// Geometry of the shank in the shank body frame (origin at the knee, `-z` along `l_a` at a zero
    /// knee angle): the ankle point where `l3` ends and `l4` begins (x forward, z up, m).
    pub(crate) fn ankle_in_shank_frame(&self) -> PlanePoint {
        // l3 is rotated by -beta (towards -x in swing-angle terms) from l_a.
        let l3 = self.links.l3_m;
        PlanePoint::new(-l3 * self.beta.sin(), -l3 * self.beta.cos())
    }

    /// Foot point in the shank body frame (m): `(0, -l_a)`.
    pub(crate) fn foot_in_shank_frame(&self) -> PlanePoint {
        PlanePoint::new(0.0, -self.l_a)
    }
}

/// Clips motor signals to the command range `[low, high]` (eq. 1). Returns the clipped signals and
/// how many of the two were changed. A NaN signal becomes `low` and counts as clipped.
#[inline]
pub(crate) fn clip_motors(m: MotorSignals, low: f64, high: f64) -> (MotorSignals, u32) {
    // NaN-free clamps (the inputs come from the closed forms): no panicking branch.
    let q1 = fmin(fmax(m.q1, low), high);
    let q2 = fmin(fmax(m.q2, low), high);
    let n = u32::from(q1 != m.q1) + u32::from(q2 != m.q2);
    (MotorSignals { q1, q2 }, n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fastmath::F4;
    use crate::spec::RobotSpec;
    use proptest::prelude::*;

    fn geometries() -> [LegGeometry; 4] {
        let r = RobotSpec::shipped();
        Leg::ALL.map(|leg| {
            let links = match leg.kind() {
                LegKind::Front => &r.legs.front.links,
                LegKind::Hind => &r.legs.hind.links,
            };
            LegGeometry::new(leg, links).unwrap()
        })
    }

    #[test]
    fn effective_shank_matches_law_of_cosines() {
        let [f, _, h, _] = geometries();
        // Front: l3 0.0225, l4 0.0145, alpha 23 deg.
        assert!(
            (f.effective_shank() - 0.036_292).abs() < 1e-6,
            "{}",
            f.effective_shank()
        );
        assert!(
            (h.effective_shank() - 0.041_426).abs() < 1e-6,
            "{}",
            h.effective_shank()
        );
        // beta by the law of cosines.
        let fb = ((0.0225f64.powi(2) + f.effective_shank().powi(2) - 0.0145f64.powi(2))
            / (2.0 * 0.0225 * f.effective_shank()))
        .acos();
        assert!((f.beta() - fb).abs() < 1e-12);
    }

    #[test]
    fn shank_frame_points_are_consistent() {
        for g in geometries() {
            let a = g.ankle_in_shank_frame();
            let f = g.foot_in_shank_frame();
            let l3 = a.norm();
            let l4 = (f.x - a.x).hypot(f.z - a.z);
            assert!((l3 - g.links().l3_m).abs() < 1e-15);
            assert!((l4 - g.links().l4_m).abs() < 1e-12, "{l4}");
        }
    }

    #[test]
    fn front_knee_is_behind_hind_knee_in_front() {
        let [f, _, h, _] = geometries();
        let sf = f.inverse(PlanePoint::new(0.0, -0.045)).unwrap();
        let sh = h.inverse(PlanePoint::new(0.0, -0.050)).unwrap();
        assert!(f.knee_from_joints(sf.joints).x < 0.0);
        assert!(h.knee_from_joints(sh.joints).x > 0.0);
    }

    #[test]
    fn tendon_length_matches_anchor_geometry() {
        // |OB| computed from points must equal lr0 + rp q2.
        for g in geometries() {
            let c = if g.leg().kind() == LegKind::Front {
                -0.045
            } else {
                -0.05
            };
            let sol = g.inverse(PlanePoint::new(0.01, c)).unwrap();
            let k = g.knee_from_joints(sol.joints);
            let psi_s = -sol.joints.hip - sol.joints.knee;
            let psi_3 = psi_s - g.beta();
            let l2 = g.links().l2_m;
            let b = PlanePoint::new(k.x + l2 * psi_3.sin(), k.z - l2 * psi_3.cos());
            let ob = b.norm();
            let q2 = g.sign * (ob - g.links().lr0_m) / g.links().rp_m;
            assert!(
                (q2 - sol.motors.q2).abs() < 1e-9,
                "{q2} vs {}",
                sol.motors.q2
            );
        }
    }

    #[test]
    fn unreachable_target_names_leg_and_reach() {
        let [f, ..] = geometries();
        let e = f.inverse(PlanePoint::new(0.0, -0.2)).unwrap_err();
        match e {
            KinematicsError::Unreachable {
                leg,
                distance_m,
                max_reach_m,
                ..
            } => {
                assert_eq!(leg, Leg::LF);
                assert!((distance_m - 0.2).abs() < 1e-15);
                assert!(max_reach_m < 0.07);
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(e.to_string().contains("LF"));
        assert!(matches!(
            f.inverse(PlanePoint::new(f64::NAN, 0.0)),
            Err(KinematicsError::NonFinite { .. })
        ));
        assert!(matches!(
            f.inverse(PlanePoint::new(0.0, -0.001)),
            Err(KinematicsError::Unreachable { .. })
        ));
    }

    #[test]
    fn motor_clip_counts() {
        let (m, n) = clip_motors(MotorSignals { q1: 2.0, q2: -0.1 }, -1.57, 1.57);
        assert_eq!(n, 1);
        assert_eq!(m.q1, 1.57);
    }

    #[test]
    fn slack_tendon_saturates_front_knee() {
        let [f, ..] = geometries();
        let t = f.motors_to_joints(MotorSignals { q1: 0.0, q2: 1.57 });
        assert!(t.saturated);
        let t = f.motors_to_joints(MotorSignals { q1: 0.0, q2: 0.0 });
        assert!(!t.saturated);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// FK(IK(p)) = p within 1e-9 m over the whole reachable annulus of every leg.
        #[test]
        fn fk_inverts_ik(leg in 0usize..4, u in 0.0f64..=1.0, ang in -PI..PI) {
            let g = geometries()[leg];
            let (lo, hi) = g.reach();
            let d = lo + (hi - lo) * u;
            let p = PlanePoint::new(d * ang.sin(), -d * ang.cos());
            let sol = g.inverse(p).unwrap();
            let q = g.foot_from_joints(sol.joints);
            prop_assert!((q.x - p.x).abs() < 1e-9 && (q.z - p.z).abs() < 1e-9,
                "leg {leg}: {p:?} -> {q:?}");
        }

        /// Each lane of the four-leg solver is the scalar solver's answer bit for bit, for
        /// reachable and unreachable targets alike (x, z in metres, up to twice the reach).
        #[test]
        fn four_leg_solver_lanes_equal_the_scalar_solver(
            u in proptest::array::uniform4(0.0f64..=2.0),
            ang in proptest::array::uniform4(-PI..PI),
        ) {
            let g = geometries();
            let p = IkParams4::new([0, 1, 2, 3].map(|i| g[i].ik_params()));
            let x: F4 = std::array::from_fn(|i| u[i] * g[i].reach().1 * ang[i].sin());
            let z: F4 = std::array::from_fn(|i| -u[i] * g[i].reach().1 * ang[i].cos());
            let plain = solve4(&p, x, z);
            for i in 0..4 {
                let s = solve(g[i].ik_params(), x[i], z[i]);
                prop_assert_eq!(s.ok, plain.ok[i]);
                if s.ok {
                    prop_assert_eq!(s.q1.to_bits(), plain.q1[i].to_bits());
                    prop_assert_eq!(s.q2.to_bits(), plain.q2[i].to_bits());
                    prop_assert_eq!(s.hip.to_bits(), plain.hip[i].to_bits());
                    prop_assert_eq!(s.knee.to_bits(), plain.knee[i].to_bits());
                }
            }
        }

        /// Motor signals -> joints -> motor signals is the identity where the tendon is taut.
        #[test]
        fn transmission_is_a_bijection_on_reachable_set(leg in 0usize..4, u in 0.0f64..=1.0, ang in -PI..PI) {
            let g = geometries()[leg];
            let (lo, hi) = g.reach();
            let d = lo + (hi - lo) * u;
            let p = PlanePoint::new(d * ang.sin(), -d * ang.cos());
            let sol = g.inverse(p).unwrap();
            let t = g.motors_to_joints(sol.motors);
            prop_assume!(g.tendon_taut(sol.joints));
            prop_assert!(!t.saturated, "a taut configuration must not saturate");
            {
                prop_assert!((t.joints.hip - sol.joints.hip).abs() < 1e-9);
                prop_assert!((t.joints.knee - sol.joints.knee).abs() < 1e-7,
                    "{} vs {}", t.joints.knee, sol.joints.knee);
                let m = g.joints_to_motors(t.joints);
                prop_assert!((m.q2 - sol.motors.q2).abs() < 1e-9);
            }
        }

        /// Points outside the annulus always give a typed error, never a panic or garbage.
        #[test]
        fn outside_reach_is_an_error(leg in 0usize..4, extra in 1e-6f64..1.0, ang in -PI..PI) {
            let g = geometries()[leg];
            let d = g.reach().1 + extra;
            let p = PlanePoint::new(d * ang.sin(), -d * ang.cos());
            let is_unreachable = matches!(g.inverse(p), Err(KinematicsError::Unreachable { .. }));
            prop_assert!(is_unreachable);
        }
    }
}
