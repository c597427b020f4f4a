//! A fast, vectorisable `tanh` for the hidden layers.

/// `tanh(x)` to within 4.5e-16 (absolute; two units in the last place near 1) of the C library,
/// about twice as fast as the C library's `tanh` and written so that the compiler can vectorise loops over it (no calls, no
/// branches but selects). `tanh(x) = (1 - e) / (1 + e)` with `e = exp(-2|x|)`; `exp` by Cody-Waite
/// reduction to `|r| <= ln 2 / 2` and a degree-12 Taylor polynomial (truncation error below
/// `1.7e-16`), `2^k` assembled from its bits. NaN propagates; `+-inf` give `+-1`. Pure IEEE
/// arithmetic, so results do not depend on the C library.
#[inline(always)]
pub(crate) fn tanh(x: f64) -> f64 {
    // ln 2 split into a head with trailing zero bits (exact products with small k) and a tail.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // 1.5 * 2^52: adding it rounds to an integer held in the low mantissa bits.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let y = -2.0 * x.abs();
    // Below -40, exp(y) < 4.3e-18 and tanh rounds to 1; the comparison keeps NaN.
    let y = if y < -40.0 { -40.0 } else { y };
    let kf = (y * std::f64::consts::LOG2_E + MAGIC) - MAGIC;
    let r = (y - kf * LN2_HI) - kf * LN2_LO;
    // exp(r) = sum r^n / n!, n <= 12, in Estrin's scheme.
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = 1.0 + r;
    let p23 = 0.5 + r * (1.0 / 6.0);
    let p45 = 1.0 / 24.0 + r * (1.0 / 120.0);
    let p67 = 1.0 / 720.0 + r * (1.0 / 5_040.0);
    let p89 = 1.0 / 40_320.0 + r * (1.0 / 362_880.0);
    let p1011 = 1.0 / 3_628_800.0 + r * (1.0 / 39_916_800.0);
    let p12 = 1.0 / 479_001_600.0;
    let lo = (p01 + r2 * p23) + r4 * (p45 + r2 * p67);
    let hi = (p89 + r2 * p1011) + r4 * p12;
    let p = lo + r8 * hi;
    let k = (kf + MAGIC).to_bits() as i64 - MAGIC.to_bits() as i64;
    let e = p * f64::from_bits(((k + 1023) as u64) << 52);
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_tanh_matches_the_c_library() {
        let mut worst = 0.0f64;
        let mut x = -25.0;
        while x < 25.0 {
            worst = worst.max((tanh(x) - x.tanh()).abs());
            x += 0.000_731;
        }
        assert!(worst <= 4.5e-16, "{worst:e}");
        for x in [0.0, 1e-300, 1e-12, 0.01, 0.5, 1.0, 3.7, 19.0, 40.0, 1e300] {
            assert_eq!(tanh(-x), -tanh(x));
            assert!((tanh(x) - x.tanh()).abs() <= 4.5e-16, "{x}");
        }
        assert_eq!(tanh(f64::INFINITY), 1.0);
        assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
        assert!(tanh(f64::NAN).is_nan());
    }
}
