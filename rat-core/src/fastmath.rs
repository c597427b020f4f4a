//! Branch-free maths kernels of the hot path, written so that the compiler can evaluate the four
//! legs in SIMD lanes. Results are deterministic: every lane runs the same IEEE operations.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// `tan(pi / 8)`: above it, the argument is reduced by `atan(t) = pi/4 + atan((t - 1) / (t + 1))`.
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;

/// Coefficients `c_k` of `atan(t) = t + t z (c_0 + c_1 z + ... + c_10 z^10)`, `z = t^2`, for
/// `|t| <= tan(pi/8)`: an interpolant at Chebyshev nodes computed in 50-digit arithmetic; its
/// relative error on that interval is below 2e-17 before rounding.
const ATAN_POLY: [f64; 11] = [
    -0.333_333_333_333_333_3,
    0.199_999_999_999_955_2,
    -0.142_857_142_846_665_42,
    0.111_111_110_152_563_61,
    -0.090_909_045_781_239_03,
    0.076_921_831_908_260_87,
    -0.066_645_114_473_819_48,
    0.058_581_489_128_022_1,
    -0.050_854_497_379_402_6,
    0.039_231_658_295_587_19,
    -0.019_176_887_119_062_26,
];

/// Four-quadrant arctangent of `y / x` in `[-pi, pi]`, within a few ulp of `f64::atan2`, without
/// branches or calls (so loops over legs vectorise). `atan2(0, 0)` is 0; inputs must be finite.
#[inline(always)]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (mx, mn) = (fmax(ax, ay), fmin(ax, ay));
    let t = if mx > 0.0 { mn / mx } else { 0.0 };
    let big = t > TAN_PI_8;
    let r = if big { (t - 1.0) / (t + 1.0) } else { t };
    let z = r * r;
    let mut p = ATAN_POLY[10];
    for c in ATAN_POLY[..10].iter().rev() {
        // Plain multiply-add: the x86-64 baseline has no FMA instruction and `mul_add` would
        // become a library call.
        p = p * z + *c;
    }
    let mut a = r * z * p + r + if big { FRAC_PI_4 } else { 0.0 };
    a = if ay > ax { FRAC_PI_2 - a } else { a };
    a = if x < 0.0 { PI - a } else { a };
    a.copysign(y)
}

/// Four lanes of `f64`.
pub(crate) type F4 = [f64; 4];

/// Applies `f` lane by lane; the closures are simple enough for the compiler to emit SIMD.
#[inline(always)]
pub(crate) fn lanes(f: impl Fn(usize) -> f64) -> F4 {
    [f(0), f(1), f(2), f(3)]
}

/// Four values of any type from `f` of the lane index, without `array::map` (which the compiler
/// may leave as a call, spilling the lanes).
#[inline(always)]
pub(crate) fn quad<T>(f: impl Fn(usize) -> T) -> [T; 4] {
    [f(0), f(1), f(2), f(3)]
}

/// Branch-free `max` (no NaN handling: inputs are finite or the lane is discarded).
#[inline(always)]
pub(crate) fn fmax(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// Branch-free `min` (no NaN handling).
#[inline(always)]
pub(crate) fn fmin(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// [`atan2`] on four lanes, written as one operation over all lanes at a time.
#[inline(always)]
pub(crate) fn atan2_4(y: F4, x: F4) -> F4 {
    let ax = lanes(|i| x[i].abs());
    let ay = lanes(|i| y[i].abs());
    let mx = lanes(|i| fmax(ax[i], ay[i]));
    let mn = lanes(|i| fmin(ax[i], ay[i]));
    let t = lanes(|i| if mx[i] > 0.0 { mn[i] / mx[i] } else { 0.0 });
    let r = lanes(|i| {
        if t[i] > TAN_PI_8 {
            (t[i] - 1.0) / (t[i] + 1.0)
        } else {
            t[i]
        }
    });
    let z = lanes(|i| r[i] * r[i]);
    let mut p = [ATAN_POLY[10]; 4];
    for c in ATAN_POLY[..10].iter().rev() {
        p = lanes(|i| p[i] * z[i] + *c);
    }
    let a = lanes(|i| r[i] * z[i] * p[i] + r[i] + if t[i] > TAN_PI_8 { FRAC_PI_4 } else { 0.0 });
    let a = lanes(|i| {
        if ay[i] > ax[i] {
            FRAC_PI_2 - a[i]
        } else {
            a[i]
        }
    });
    let a = lanes(|i| if x[i] < 0.0 { PI - a[i] } else { a[i] });
    lanes(|i| a[i].copysign(y[i]))
}

/// `N` lanes of `f64` built from array literals (which the compiler turns into SIMD far better
/// than a loop over a generic length): the mapping's batches of physics steps.
pub(crate) trait Lanes: Copy + AsRef<[f64]> + std::ops::Index<usize, Output = f64> {
    /// Number of lanes.
    const N: usize;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl Fn(usize) -> f64) -> Self;
    /// Whether `f(i)` holds for every lane, evaluated for all lanes without branches.
    fn all(f: impl Fn(usize) -> bool) -> bool;
}

macro_rules! lanes_impl {
    ($n:literal: $($i:literal)*) => {
        impl Lanes for [f64; $n] {
            const N: usize = $n;
            #[inline(always)]
            fn from_fn(f: impl Fn(usize) -> f64) -> Self {
                [$(f($i)),*]
            }
            #[inline(always)]
            fn all(f: impl Fn(usize) -> bool) -> bool {
                true $(& f($i))*
            }
        }
    };
}
lanes_impl!(4: 0 1 2 3);
lanes_impl!(8: 0 1 2 3 4 5 6 7);
lanes_impl!(12: 0 1 2 3 4 5 6 7 8 9 10 11);
lanes_impl!(16: 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);

/// Applies `f` lane by lane over the lanes of `L`.
#[inline(always)]
pub(crate) fn lanes_n<L: Lanes>(f: impl Fn(usize) -> f64) -> L {
    L::from_fn(f)
}

/// [`atan2`] on `N` lanes, one operation over all lanes at a time (the same operations as
/// [`atan2_4`], so the same bits).
#[inline(always)]
pub(crate) fn atan2_n<L: Lanes>(y: L, x: L) -> L {
    let ax: L = lanes_n(|i| x[i].abs());
    let ay: L = lanes_n(|i| y[i].abs());
    let mx: L = lanes_n(|i| fmax(ax[i], ay[i]));
    let mn: L = lanes_n(|i| fmin(ax[i], ay[i]));
    // Both arms of each select are computed in every lane (no lane-wise branch, so the compiler
    // keeps the lanes in SIMD registers); the selected values are those of `atan2`.
    let q: L = lanes_n(|i| mn[i] / mx[i]);
    let t: L = lanes_n(|i| if mx[i] > 0.0 { q[i] } else { 0.0 });
    let rb: L = lanes_n(|i| (t[i] - 1.0) / (t[i] + 1.0));
    let r: L = lanes_n(|i| if t[i] > TAN_PI_8 { rb[i] } else { t[i] });
    let z: L = lanes_n(|i| r[i] * r[i]);
    let mut p: L = lanes_n(|_| ATAN_POLY[10]);
    for c in ATAN_POLY[..10].iter().rev() {
        p = lanes_n(|i| p[i] * z[i] + *c);
    }
    let a: L =
        lanes_n(|i| r[i] * z[i] * p[i] + r[i] + if t[i] > TAN_PI_8 { FRAC_PI_4 } else { 0.0 });
    let a: L = lanes_n(|i| {
        if ay[i] > ax[i] {
            FRAC_PI_2 - a[i]
        } else {
            a[i]
        }
    });
    let a: L = lanes_n(|i| if x[i] < 0.0 { PI - a[i] } else { a[i] });
    lanes_n(|i| a[i].copysign(y[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b) / b.abs().max(f64::MIN_POSITIVE) / f64::EPSILON).abs()
    }

    #[test]
    fn matches_libm_atan2_within_a_few_ulp() {
        let mut worst = 0.0f64;
        let mut s = 0x2545_F491_4F6C_DD1Du64;
        for _ in 0..200_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let v = (s >> 11) as f64 / (1u64 << 53) as f64;
            let (y, x) = ((u - 0.5) * 2.0, (v - 0.5) * 2.0);
            let e = ulps(atan2(y, x), y.atan2(x));
            worst = worst.max(e);
        }
        assert!(worst < 4.0, "worst error {worst} ulp");
    }

    #[test]
    fn four_lanes_equal_the_scalar_version_bit_for_bit() {
        let ys = [0.3, -1.0, 0.0, 1e-9];
        let xs = [-0.2, -1e-3, -1.0, 2.0];
        let v = atan2_4(ys, xs);
        for i in 0..4 {
            assert_eq!(v[i].to_bits(), atan2(ys[i], xs[i]).to_bits());
        }
    }

    #[test]
    fn special_directions() {
        for (y, x) in [
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (1.0, 1.0),
            (-1.0, -1.0),
            (1e-300, 1.0),
            (1.0, 1e-300),
        ] {
            let (a, b) = (atan2(y, x), f64::atan2(y, x));
            assert!(
                (a - b).abs() <= 2.0 * f64::EPSILON * b.abs().max(1e-300),
                "atan2({y}, {x}) = {a}, libm {b}"
            );
        }
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert_eq!(atan2(0.0, -1.0), PI);
    }
}
