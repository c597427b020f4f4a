//! The closed-form IK of [`LegGeometry::inverse`](super::LegGeometry::inverse) without branches or
//! calls, for one leg and for the four legs at once (lane by lane, so that it compiles to SIMD): the
//! hot path of the hierarchical mapping.

use crate::fastmath::{self, F4, fmax, fmin, lanes, quad};
use std::f64::consts::PI;

/// Constants of the closed-form IK of one leg, laid out for the four-leg loop of the mapping.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct IkParams {
    pub(super) max_reach: f64,
    pub(super) min_reach: f64,
    pub(super) slack: f64,
    pub(super) l1sq: f64,
    pub(super) lasq: f64,
    pub(super) sign: f64,
    pub(super) inv_2l1la: f64,
    pub(super) cos_beta: f64,
    pub(super) sin_beta: f64,
    pub(super) ob_c0: f64,
    pub(super) ob_c1: f64,
    pub(super) lr0: f64,
    pub(super) inv_rp: f64,
}

/// Output of [`solve`]: joint angles, motor signals (rad) and whether the target was valid.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Solved {
    pub(crate) hip: f64,
    pub(crate) knee: f64,
    pub(crate) q1: f64,
    pub(crate) q2: f64,
    pub(crate) ok: bool,
}

/// Constants of the four legs' IK, one lane per leg (structure of arrays for SIMD).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct IkParams4 {
    pub(super) max_reach: F4,
    pub(super) min_reach: F4,
    pub(super) slack: F4,
    pub(super) l1sq: F4,
    pub(super) lasq: F4,
    pub(super) sign: F4,
    pub(super) inv_2l1la: F4,
    pub(super) cos_beta: F4,
    pub(super) sin_beta: F4,
    pub(super) ob_c0: F4,
    pub(super) ob_c1: F4,
    pub(super) lr0: F4,
    pub(super) inv_rp: F4,
}

impl IkParams4 {
    /// Packs four legs' constants.
    pub(crate) fn new(p: [&IkParams; 4]) -> Self {
        let f = |g: fn(&IkParams) -> f64| [g(p[0]), g(p[1]), g(p[2]), g(p[3])];
        IkParams4 {
            max_reach: f(|p| p.max_reach),
            min_reach: f(|p| p.min_reach),
            slack: f(|p| p.slack),
            l1sq: f(|p| p.l1sq),
            lasq: f(|p| p.lasq),
            sign: f(|p| p.sign),
            inv_2l1la: f(|p| p.inv_2l1la),
            cos_beta: f(|p| p.cos_beta),
            sin_beta: f(|p| p.sin_beta),
            ob_c0: f(|p| p.ob_c0),
            ob_c1: f(|p| p.ob_c1),
            lr0: f(|p| p.lr0),
            inv_rp: f(|p| p.inv_rp),
        }
    }
}

/// Output of [`solve4`], one lane per leg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Solved4 {
    pub(crate) hip: F4,
    pub(crate) knee: F4,
    pub(crate) q1: F4,
    pub(crate) q2: F4,
    pub(crate) ok: [bool; 4],
}

/// The reach part of [`solve4`]: what the thigh, knee and tendon parts share, one lane per leg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Reach4 {
    /// `|target|^2` (m^2).
    d2: F4,
    /// 4 * area of the triangle `(l1, l_a, |target|)` (m^2).
    fa: F4,
    /// `l1^2 + l_a^2 - d^2` (m^2): the knee's cosine numerator.
    kc: F4,
    /// Whether the target is finite and reachable.
    ok: [bool; 4],
}

/// [`solve`] for four legs at once, operation by operation over the lanes so that it compiles to
/// SIMD; every lane computes exactly what [`solve`] computes. Always inlined, so that it compiles
/// with the caller's target features (the mapping's AVX kernel).
#[inline(always)]
pub(crate) fn solve4(p: &IkParams4, x: F4, z: F4) -> Solved4 {
    let r = reach4(p, x, z);
    let psi = thigh4(p, &r, x, z);
    let q2 = tendon4(p, &r);
    Solved4 {
        hip: lanes(|i| -psi[i]),
        knee: knee4(p, &r),
        q1: motor1_4(p, psi),
        q2,
        ok: r.ok,
    }
}

/// The shared part of [`solve4`]: distance, reach test, triangle area, knee cosine numerator.
#[inline(always)]
fn reach4(p: &IkParams4, x: F4, z: F4) -> Reach4 {
    let d2 = lanes(|i| x[i] * x[i] + z[i] * z[i]);
    let d = lanes(|i| d2[i].sqrt());
    let ok = quad(|i| {
        (d[i] <= p.max_reach[i] + p.slack[i]) & (d[i] >= p.min_reach[i] - p.slack[i]) & (d[i] > 0.0)
    });
    let dc = lanes(|i| fmin(fmax(d[i], p.min_reach[i]), p.max_reach[i]));
    let fa = lanes(|i| {
        fmax(
            (p.max_reach[i] - dc[i])
                * (p.max_reach[i] + dc[i])
                * (dc[i] - p.min_reach[i])
                * (dc[i] + p.min_reach[i]),
            0.0,
        )
    });
    let fa = lanes(|i| fa[i].sqrt());
    let kc = lanes(|i| p.l1sq[i] + p.lasq[i] - d2[i]);
    Reach4 { d2, fa, kc, ok }
}

/// The thigh swing angle `psi` of [`solve4`] (rad): motor 1 is `sign * psi`, the hip `-psi`.
#[inline(always)]
fn thigh4(p: &IkParams4, r: &Reach4, x: F4, z: F4) -> F4 {
    let hc = lanes(|i| p.l1sq[i] + r.d2[i] - p.lasq[i]);
    let hs = lanes(|i| p.sign[i] * r.fa[i]);
    fastmath::atan2_4(
        lanes(|i| x[i] * hc[i] + z[i] * hs[i]),
        lanes(|i| -z[i] * hc[i] + x[i] * hs[i]),
    )
}

/// The knee joint angle of [`solve4`] (rad).
#[inline(always)]
fn knee4(p: &IkParams4, r: &Reach4) -> F4 {
    let gamma_a = fastmath::atan2_4(r.fa, r.kc);
    lanes(|i| p.sign[i] * (gamma_a[i] - PI))
}

/// Motor 2 of [`solve4`] (rad), from `cos(gamma_3)` without trigonometry.
#[inline(always)]
fn tendon4(p: &IkParams4, r: &Reach4) -> F4 {
    let cos_g3 = lanes(|i| {
        (r.kc[i] * p.inv_2l1la[i]) * p.cos_beta[i]
            - p.sign[i] * (r.fa[i] * p.inv_2l1la[i]) * p.sin_beta[i]
    });
    let ob = lanes(|i| fmax(p.ob_c0[i] - p.ob_c1[i] * cos_g3[i], 0.0));
    let ob = lanes(|i| ob[i].sqrt());
    lanes(|i| p.sign[i] * (ob[i] - p.lr0[i]) * p.inv_rp[i])
}

/// Motor 1 of [`solve4`] (rad) from the thigh swing angle.
#[inline(always)]
fn motor1_4(p: &IkParams4, psi: F4) -> F4 {
    lanes(|i| p.sign[i] * psi[i])
}

/// The closed-form IK without branches or calls (see [`LegGeometry::inverse`]); `ok` is false for
/// non-finite or unreachable targets, whose other outputs are then meaningless.
#[inline(always)]
pub(crate) fn solve(p: &IkParams, x: f64, z: f64) -> Solved {
    let d2 = x * x + z * z;
    let d = d2.sqrt();
    let ok = d <= p.max_reach + p.slack && d >= p.min_reach - p.slack && d > 0.0;
    let dc = fmin(fmax(d, p.min_reach), p.max_reach);
    // 4 * area of the triangle (l1, l_a, d).
    let four_area = fmax(
        (p.max_reach - dc) * (p.max_reach + dc) * (dc - p.min_reach) * (dc + p.min_reach),
        0.0,
    )
    .sqrt();
    // Knee interior angle: cos ~ (l1^2 + l_a^2 - d^2), sin ~ 4A (common factor 2 l1 l_a).
    let knee_cos_num = p.l1sq + p.lasq - d2;
    let gamma_a = fastmath::atan2(four_area, knee_cos_num);
    // Hip interior angle: cos ~ (l1^2 + d^2 - l_a^2), sin ~ 4A (common factor 2 l1 d); the target
    // direction from the downward vertical has sin ~ x, cos ~ -z; thigh = phi - sign * gamma_o.
    let hc = p.l1sq + d2 - p.lasq;
    let hs = p.sign * four_area;
    let psi_thigh = fastmath::atan2(x * hc + z * hs, -z * hc + x * hs);
    // Motor 2 from cos(gamma_3) = cos(gamma_a + sign beta), no trigonometry needed.
    let (ca, sa) = (knee_cos_num * p.inv_2l1la, four_area * p.inv_2l1la);
    let cos_g3 = ca * p.cos_beta - p.sign * sa * p.sin_beta;
    let ob = fmax(p.ob_c0 - p.ob_c1 * cos_g3, 0.0).sqrt();
    Solved {
        hip: -psi_thigh,
        knee: p.sign * (gamma_a - PI),
        q1: p.sign * psi_thigh,
        q2: p.sign * (ob - p.lr0) * p.inv_rp,
        ok,
    }
}
