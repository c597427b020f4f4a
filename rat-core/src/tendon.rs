//! The faithful twin's leg tendon as pure maths (`docs/authors-model.md`, sections 5 and 16.3): its
//! exact closed-form length, its moment arms, and the unilateral penalty that emulates MuJoCo's
//! soft length limit in engines without tendons.
//!
//! The tendon winds on the reel of servo m2, wraps the reel on the side of a side point, runs to a
//! router on the hip servo's axis and then straight to a pickup on the shank. Because the router
//! lies on the hip axis the length splits exactly:
//!
//! `L(m2, theta) = L_reel0 + s_r m2 + d(theta)`, with `s_r = +-r` (the reel radius; the sign is the
//! wrap direction) and `d` the hip-to-pickup distance, a function of the knee angle `theta` only.
//!
//! ```
//! use rat_core::model::RobotModel;
//! use rat_core::spec::RobotSpec;
//! let model = RobotModel::compile(&RobotSpec::faithful()).unwrap();
//! let front = &model.tendons[0].closed_form;
//! assert!((front.reel_length_at_zero_m - 0.0282755).abs() < 1e-6);
//! assert_eq!(front.reel_moment_arm_m, -0.008);
//! ```

use crate::leg::Leg;
use crate::spec::Softness;
use nalgebra::{Vector2, Vector3};
use std::f64::consts::PI;

/// The tendon's closed form in its leg's plane (`x` forward, `z` up of the leg frame, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TendonClosedForm {
    /// Length of the reel part at `m2 = 0`: anchor to reel, the wrapped arc, reel to the hip
    /// axis (m).
    pub reel_length_at_zero_m: f64,
    /// `dL/dm2` (m/rad): minus or plus the reel radius, by the wrap direction.
    pub reel_moment_arm_m: f64,
    /// The knee axis relative to the hip axis (m).
    pub knee: Vector2<f64>,
    /// The pickup relative to the knee at `theta = 0` (m).
    pub pickup_from_knee: Vector2<f64>,
    /// The range of `m2` (rad) over which the tendon stays wrapped on the reel (arc in `(0, 2 pi)`),
    /// where the closed form is exact.
    pub wrapped_m2_rad: (f64, f64),
}

/// Rotation of a plane vector `(x, z)` by `theta` about `+y`.
#[inline]
fn rot(v: Vector2<f64>, theta: f64) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    Vector2::new(c * v.x + s * v.y, -s * v.x + c * v.y)
}

fn wrap_2pi(a: f64) -> f64 {
    a.rem_euclid(2.0 * PI)
}

impl TendonClosedForm {
    /// The closed form of a route (all points in the leg plane at zero joint angles, relative to
    /// the hip axis, m): the reel axis, its radius, the anchor on the reel, the side point, the
    /// knee axis and the pickup. Requires the anchor, the side point and the hip outside the reel.
    pub fn new(
        reel_axis: Vector2<f64>,
        radius: f64,
        anchor: Vector2<f64>,
        side: Vector2<f64>,
        knee: Vector2<f64>,
        pickup: Vector2<f64>,
    ) -> TendonClosedForm {
        // Angles in the (x, z) plane; a rotation by theta about +y subtracts theta from them.
        let a = anchor - reel_axis;
        let h = -reel_axis;
        let s = side - reel_axis;
        let angle = |v: Vector2<f64>| v.y.atan2(v.x);
        let (pa, ph, ps) = (angle(a), angle(h), angle(s));
        // Wrap direction: decreasing angle (sign -1) when the side comes first that way.
        let sign = if wrap_2pi(pa - ps) < wrap_2pi(pa - ph) {
            -1.0
        } else {
            1.0
        };
        let ta = (radius / a.norm()).acos();
        let th = (radius / h.norm()).acos();
        let t1 = pa + sign * ta;
        let t2 = ph - sign * th;
        let arc = wrap_2pi(sign * (t2 - t1));
        let straight = (a.norm_squared() - radius * radius).sqrt()
            + (h.norm_squared() - radius * radius).sqrt();
        // arc(m2) = arc + sign m2 must stay in (0, 2 pi).
        let (lo, hi) = if sign > 0.0 {
            (-arc, 2.0 * PI - arc)
        } else {
            (arc - 2.0 * PI, arc)
        };
        TendonClosedForm {
            reel_length_at_zero_m: straight + radius * arc,
            reel_moment_arm_m: sign * radius,
            knee,
            pickup_from_knee: pickup - knee,
            wrapped_m2_rad: (lo, hi),
        }
    }

    /// The hip-to-pickup distance `d(theta)` (m) for the knee angle `theta` (rad).
    #[inline]
    pub fn hip_pickup_m(&self, theta: f64) -> f64 {
        (self.knee + rot(self.pickup_from_knee, theta)).norm()
    }

    /// The tendon length (m) for the reel angle `m2` and knee angle `theta` (rad).
    #[inline]
    pub fn length_m(&self, m2: f64, theta: f64) -> f64 {
        self.reel_length_at_zero_m + self.reel_moment_arm_m * m2 + self.hip_pickup_m(theta)
    }

    /// Moment arms `(dL/dm2, dL/dtheta)` (m/rad).
    #[inline]
    pub fn moment_arms_m(&self, theta: f64) -> (f64, f64) {
        let r = rot(self.pickup_from_knee, theta);
        let p = self.knee + r;
        // d/dtheta of rot(v, theta) is (-s x + c z, -c x - s z) = rot(v, theta) turned by -90 deg.
        let dr = Vector2::new(r.y, -r.x);
        (self.reel_moment_arm_m, p.dot(&dr) / p.norm())
    }

    /// The knee angle (rad) at which the tendon is taut (`L = length_max`) for reel angle `m2`,
    /// searched in `range` (the knee's limits), the root nearest `near`; `None` when the tendon
    /// cannot be taut there.
    pub fn taut_knee_rad(
        &self,
        m2: f64,
        length_max: f64,
        range: (f64, f64),
        near: f64,
    ) -> Option<f64> {
        let target = length_max - self.reel_length_at_zero_m - self.reel_moment_arm_m * m2;
        let f = |t: f64| self.hip_pickup_m(t) - target;
        let n = 720;
        let mut best: Option<f64> = None;
        let step = (range.1 - range.0) / n as f64;
        for k in 0..n {
            let (mut a, mut b) = (range.0 + k as f64 * step, range.0 + (k + 1) as f64 * step);
            let (mut fa, fb) = (f(a), f(b));
            if fa == 0.0 {
                b = a;
            } else if fa * fb > 0.0 {
                continue;
            }
            for _ in 0..80 {
                let m = 0.5 * (a + b);
                let fm = f(m);
                if fm * fa <= 0.0 {
                    b = m;
                } else {
                    a = m;
                    fa = fm;
                }
            }
            let root = 0.5 * (a + b);
            if best.is_none_or(|r| (root - near).abs() < (r - near).abs()) {
                best = Some(root);
            }
        }
        best
    }
}

/// One leg tendon of the compiled faithful twin: closed form, limit and route.
#[derive(Debug, Clone, PartialEq)]
pub struct TendonModel {
    /// Unique name, e.g. `"LF_tendon"`.
    pub name: String,
    /// Leg.
    pub leg: Leg,
    /// The reel servo's joint (crate-wide servo index).
    pub reel_joint: usize,
    /// The knee (index into `RobotModel::passive_joints`).
    pub knee_joint: usize,
    /// The exact closed form.
    pub closed_form: TendonClosedForm,
    /// Maximum length (m).
    pub length_max_m: f64,
    /// Softness of the length limit.
    pub limit_softness: Softness,
    /// The spatial route for engines with tendons: site indices (into `RobotModel::sites`) of the
    /// anchor on the reel, the side point, the router on the hip axis and the pickup on the shank,
    /// and the reel's body and geom (the wrapping cylinder).
    pub route: TendonRoute,
}

/// Where a tendon runs (indices into the compiled model).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TendonRoute {
    /// Anchor site on the reel.
    pub anchor_site: usize,
    /// The reel body.
    pub reel_body: usize,
    /// The reel cylinder (geom index in the reel body).
    pub reel_geom: usize,
    /// The side site (on the trunk).
    pub side_site: usize,
    /// The router site on the hip axis.
    pub router_site: usize,
    /// The pickup site on the shank.
    pub pickup_site: usize,
}

/// The unilateral penalty of `docs/authors-model.md` section 16.3, emulating a soft length limit
/// with explicit forces: for `x = L - L_max > 0`,
/// `f = max(0, K min(x, saturation) + B v)`, `K = m_eff k d / (1 - d)`, `B = 2 sqrt(K m_eff)`,
/// `k = 1 / (d^2 tc^2 zeta^2)`, with `d = impedance_max`, `tc` and `zeta` the limit's time constant
/// and damping ratio. `K` equals MuJoCo's soft limit in statics; the damping is critical.
///
/// ```
/// use rat_core::tendon::LimitPenalty;
/// use rat_core::spec::RobotSpec;
/// let spec = RobotSpec::faithful();
/// let p = LimitPenalty::new(&spec.faithful.unwrap().hind.tendon.limit_softness);
/// assert!((p.k_per_s2 - 2770.0).abs() < 1.0);
/// assert_eq!(p.tension_n(-0.001, 1.0, 0.18), 0.0); // slack: no force
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitPenalty {
    /// MuJoCo's reference stiffness per unit effective mass, `1 / (d^2 tc^2 zeta^2)` (1/s^2).
    pub k_per_s2: f64,
    /// `d / (1 - d)`.
    pub gain: f64,
    /// Stretch beyond which the spring force stops growing (m): 3 mm.
    pub saturation_m: f64,
}

impl LimitPenalty {
    /// The penalty of a limit's softness.
    pub fn new(s: &Softness) -> LimitPenalty {
        let d = s.impedance_max;
        LimitPenalty {
            k_per_s2: 1.0 / (d * d * s.time_constant_s.powi(2) * s.damping_ratio.powi(2)),
            gain: d / (1.0 - d),
            saturation_m: 0.003,
        }
    }

    /// Stiffness `K` (N/m) for the effective mass `m_eff` (kg).
    pub fn stiffness_n_per_m(&self, m_eff: f64) -> f64 {
        m_eff * self.k_per_s2 * self.gain
    }

    /// Tension (N) at stretch `x = L - L_max` (m), stretch rate `v` (m/s) and effective mass
    /// `m_eff` (kg); 0 when slack.
    pub fn tension_n(&self, x: f64, v: f64, m_eff: f64) -> f64 {
        if x <= 0.0 {
            return 0.0;
        }
        let k = self.stiffness_n_per_m(m_eff);
        let b = 2.0 * (k * m_eff).sqrt();
        (k * x.min(self.saturation_m) + b * v).max(0.0)
    }

    /// The joint torques `(tau_m2, tau_knee)` (N m) of a tension `f` (N) through the moment arms.
    pub fn torques_nm(f: f64, arms: (f64, f64)) -> (f64, f64) {
        (-f * arms.0, -f * arms.1)
    }

    /// Effective mass of the tendon (kg) from the moment arms (m/rad) and the reel's and knee's
    /// inertias about their axes (kg m^2; the armatures dominate).
    pub fn effective_mass_kg(arms: (f64, f64), i_reel: f64, i_knee: f64) -> f64 {
        1.0 / (arms.0 * arms.0 / i_reel + arms.1 * arms.1 / i_knee)
    }
}

/// Converts a leg-frame point to its plane coordinates `(x, z)`.
pub(crate) fn plane(p: [f64; 3]) -> Vector2<f64> {
    Vector2::new(p[0], p[2])
}

/// Rotation of a leg-frame vector into the trunk's axes: pitch about `+y`, then mirrored for
/// right legs.
pub(crate) fn leg_to_trunk(p: [f64; 3], pitch: f64, side: f64) -> Vector3<f64> {
    let r = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), pitch);
    r * Vector3::new(p[0], side * p[1], p[2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RobotModel;
    use crate::spec::RobotSpec;

    fn model() -> RobotModel {
        RobotModel::compile(&RobotSpec::faithful()).unwrap()
    }

    #[test]
    fn closed_form_matches_the_authors_figures() {
        // docs/authors-model.md section 5: L_reel0 = 28.2755 mm, dL/dm2 = -8 / +8 mm, taut
        // hip-pickup distance at m2 = 0 of 33.7245 / 31.7245 mm, reference-pose lengths 72.3 / 65.8
        // mm (m2 = 0, knee at the XML pose, theta = 0).
        let m = model();
        for t in &m.tendons {
            let c = &t.closed_form;
            let front = t.leg.kind() == crate::leg::LegKind::Front;
            assert!(
                (c.reel_length_at_zero_m - 0.0282755).abs() < 5e-7,
                "{}",
                c.reel_length_at_zero_m
            );
            assert_eq!(c.reel_moment_arm_m, if front { -0.008 } else { 0.008 });
            let taut = t.length_max_m - c.reel_length_at_zero_m;
            let expect = if front { 0.0337245 } else { 0.0317245 };
            assert!((taut - expect).abs() < 5e-7, "{taut}");
            let reference = c.length_m(0.0, 0.0);
            let expect = if front { 0.0722755 } else { 0.0657573 };
            assert!((reference - expect).abs() < 5e-7, "{} {reference}", t.name);
        }
    }

    #[test]
    fn moment_arms_are_the_derivatives_and_the_authors_ranges() {
        let m = model();
        for t in &m.tendons {
            let c = &t.closed_form;
            let knee = &m.passive_joints[t.knee_joint];
            let (lo, hi) = knee.range_rad;
            let (mut amin, mut amax) = (f64::INFINITY, f64::NEG_INFINITY);
            for k in 0..=100 {
                let th = lo + (hi - lo) * k as f64 / 100.0;
                let (_, arm) = c.moment_arms_m(th);
                let h = 1e-6;
                let num = (c.length_m(0.3, th + h) - c.length_m(0.3, th - h)) / (2.0 * h);
                assert!((arm - num).abs() < 1e-8, "{arm} {num}");
                amin = amin.min(arm);
                amax = amax.max(arm);
            }
            // Section 5: front 5.0..14.4 mm, hind -19.8..3.2 mm over the knee range (the facts'
            // sampled front maximum is 14.40 mm; the closed form's is l2 = 14.5 mm).
            if t.leg.kind() == crate::leg::LegKind::Front {
                assert!((amin - 0.0050114).abs() < 2e-5, "{amin}");
                assert!(amax > 0.0144004 && amax < 0.0145 + 1e-12, "{amax}");
            } else {
                // The facts' sampled minimum is -19.78 mm; the closed form's is -l2 = -20 mm.
                assert!((-0.02..-0.0197753).contains(&amin), "{amin}");
                assert!((amax - 0.00319988).abs() < 2e-5, "{amax}");
            }
        }
    }

    #[test]
    fn taut_knee_solves_the_length_limit() {
        let m = model();
        let t = &m.tendons[2];
        let knee = &m.passive_joints[t.knee_joint];
        let th = t
            .closed_form
            .taut_knee_rad(-1.2, t.length_max_m, knee.range_rad, knee.rest_rad)
            .unwrap();
        assert!((t.closed_form.length_m(-1.2, th) - t.length_max_m).abs() < 1e-12);
    }

    #[test]
    fn penalty_is_unilateral_saturated_and_critically_damped() {
        let s = RobotSpec::faithful()
            .faithful
            .unwrap()
            .hind
            .tendon
            .limit_softness;
        let p = LimitPenalty::new(&s);
        // k = 1 / (0.95^2 0.02^2) = 2770 1/s^2; hind m_eff 0.18 kg: K ~ 9.5e3 N/m (doc: 9.3e3).
        let k = p.stiffness_n_per_m(0.18);
        assert!((k - 0.18 * 2770.08 * 19.0).abs() < 1.0, "{k}");
        assert_eq!(p.tension_n(0.0, 5.0, 0.18), 0.0);
        assert!((p.tension_n(0.001, 0.0, 0.18) - k * 0.001).abs() < 1e-9);
        // Saturated spring part beyond 3 mm.
        assert!((p.tension_n(0.01, 0.0, 0.18) - k * 0.003).abs() < 1e-9);
        // Never pushes: a fast shortening gives 0, not a negative tension.
        assert_eq!(p.tension_n(0.001, -10.0, 0.18), 0.0);
        let b = 2.0 * (k * 0.18).sqrt();
        assert!((p.tension_n(0.001, 0.01, 0.18) - (k * 0.001 + b * 0.01)).abs() < 1e-9);
        // Torques oppose the stretch through the moment arms.
        let (tm, tk) = LimitPenalty::torques_nm(10.0, (0.008, -0.015));
        assert_eq!((tm, tk), (-0.08, 0.15));
        // Effective mass: armature-only formula (reel 6.5e-4, knee 6.5e-5 kg m^2).
        let me = LimitPenalty::effective_mass_kg((0.008, -0.0185), 6.5e-4, 6.5e-5);
        assert!(me > 0.15 && me < 0.2, "{me}");
    }
}
