//! The clipped Gaussian of the policy and the map between its space and the env's action space.
//!
//! # Action convention
//!
//! The policy's Gaussian (eq. 14) lives in a **normalised space** `u` in which `[-1, 1]` covers the
//! env's action range, as in the authors' setup (SB3 acting in `[-1, 1]^4`, the env receiving
//! `a = (x + 1) / 2`). A sample `u ~ N(mu, sigma)` is clipped to `[-1, 1]` and rescaled:
//! `a = low + (clip(u) + 1) / 2 (high - low)`, i.e. `a = (clip(u) + 1) / 2` in the hierarchical space
//! (`[0, 1]`) and `a = clip(u)` in the joint space (`[-1, 1]`). The deterministic (evaluation) action
//! is the same map of the mean.
//!
//! # Log-probabilities of the action the env received
//!
//! The trainer stores `a`, the action the env actually received, and computes every
//! log-probability from it. Clipping turns the Gaussian into a *censored* Gaussian: a component the
//! env received at its lower bound had probability `P(u <= -1) = Phi((-1 - mu) / sigma)`, one at the
//! upper bound `P(u >= 1) = Phi((mu - 1) / sigma)`, and an interior component the Gaussian density.
//! [`log_prob`] uses exactly these terms (the "clipped action policy gradient" of Fujita & Maeda,
//! 2018), so the log-probability of a stored action is the same function of the policy at collection
//! and at update time, and the gradient is unbiased for the clipped action. Inside `(-1, 1)` this is
//! SB3's Gaussian log-density; SB3 instead stores the unclipped sample and evaluates the density
//! there, which scores actions the env never received.
//!
//! The entropy bonus uses the entropy of the unclipped Gaussian, `sum(log sigma + (1 + ln 2 pi) / 2)`
//! (as SB3; the censored distribution has no closed-form entropy).

use std::f64::consts::SQRT_2;

/// `ln(2 pi) / 2`.
pub(crate) const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;

/// `(1 + ln(2 pi)) / 2`: the entropy of a standard normal.
pub(crate) const NORMAL_ENTROPY_CONST: f64 = 0.5 + HALF_LN_2PI;

/// Maps a normalised value to the env's action range `[low, high]`, clipping to `[-1, 1]` first.
/// NaN maps to NaN (the env then rejects it).
#[inline]
pub(crate) fn to_env_action(u: f64, low: f64, high: f64) -> f64 {
    let c = u.clamp(-1.0, 1.0);
    if low == -1.0 && high == 1.0 {
        c
    } else {
        low + (c + 1.0) * 0.5 * (high - low)
    }
}

/// Maps an env action back to the normalised space; the bounds map exactly to `-1` and `1`.
#[inline]
pub(crate) fn to_normalized(a: f64, low: f64, high: f64) -> f64 {
    if a <= low {
        -1.0
    } else if a >= high {
        1.0
    } else if low == -1.0 && high == 1.0 {
        a
    } else {
        2.0 * (a - low) / (high - low) - 1.0
    }
}

/// `ln Phi(z)`, the log of the standard normal CDF, accurate in both tails.
pub(crate) fn log_ndtr(z: f64) -> f64 {
    if z > 0.0 {
        // Phi(z) = 1 - erfc(z / sqrt 2) / 2 close to 1.
        (-0.5 * libm::erfc(z / SQRT_2)).ln_1p()
    } else if z > -37.0 {
        (0.5 * libm::erfc(-z / SQRT_2)).ln()
    } else {
        // Asymptotic series: Phi(z) = phi(z) / (-z) (1 - 1/z^2 + 3/z^4 - 15/z^6 + ...).
        let z2 = z * z;
        -0.5 * z2 - (-z).ln() - HALF_LN_2PI
            + (1.0 - 1.0 / z2 + 3.0 / (z2 * z2) - 15.0 / (z2 * z2 * z2)).ln()
    }
}

/// `phi(z) / Phi(z)` (the inverse Mills ratio), the derivative of [`log_ndtr`].
pub(crate) fn inverse_mills(z: f64) -> f64 {
    (-0.5 * z * z - HALF_LN_2PI - log_ndtr(z)).exp()
}

/// Log-probability of one normalised action component `u` (in `[-1, 1]`; the bounds are censored
/// tails) under `N(mean, exp(log_std))`, and its derivatives with respect to `mean` and `log_std`.
#[inline]
pub(crate) fn log_prob_component(u: f64, mean: f64, log_std: f64) -> (f64, f64, f64) {
    let inv_std = (-log_std).exp();
    if u <= -1.0 {
        let w = (-1.0 - mean) * inv_std;
        let l = inverse_mills(w);
        (log_ndtr(w), -l * inv_std, -l * w)
    } else if u >= 1.0 {
        let w = (mean - 1.0) * inv_std;
        let l = inverse_mills(w);
        (log_ndtr(w), l * inv_std, -l * w)
    } else {
        let z = (u - mean) * inv_std;
        (
            -0.5 * z * z - log_std - HALF_LN_2PI,
            z * inv_std,
            z * z - 1.0,
        )
    }
}

/// Log-probability of the env action `action` (in `[low, high]` per component) under the clipped
/// Gaussian with `mean` and `log_std` (normalised space). Writes `d log p / d mean` and
/// `d log p / d log_std` per component into `d_mean` and `d_log_std` when given.
pub(crate) fn log_prob(
    action: &[f64],
    mean: &[f64],
    log_std: &[f64],
    low: f64,
    high: f64,
    mut d_mean: Option<&mut [f64]>,
    mut d_log_std: Option<&mut [f64]>,
) -> f64 {
    let mut total = 0.0;
    for j in 0..action.len() {
        let u = to_normalized(action[j], low, high);
        let (lp, dm, ds) = log_prob_component(u, mean[j], log_std[j]);
        total += lp;
        if let Some(d) = d_mean.as_deref_mut() {
            d[j] = dm;
        }
        if let Some(d) = d_log_std.as_deref_mut() {
            d[j] = ds;
        }
    }
    total
}

/// Entropy of the unclipped diagonal Gaussian with `log_std` (nats).
pub(crate) fn gaussian_entropy(log_std: &[f64]) -> f64 {
    log_std.iter().map(|l| l + NORMAL_ENTROPY_CONST).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_authors_map_and_a_censored_bound() {
        // The authors' map for the hierarchical space [0, 1]: a = (x + 1) / 2.
        assert_eq!(to_env_action(0.0, 0.0, 1.0), 0.5);
        assert_eq!(to_env_action(3.0, 0.0, 1.0), 1.0); // clipped
        assert_eq!(to_normalized(1.0, 0.0, 1.0), 1.0);
        // A component received at the upper bound scores P(u >= 1): 1/2 when the mean sits on it.
        let (lp, _, _) = log_prob_component(1.0, 1.0, 0.0);
        assert!((lp - 0.5f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn constants() {
        assert!((HALF_LN_2PI - 0.5 * (2.0 * PI).ln()).abs() < 1e-15);
    }

    #[test]
    fn log_ndtr_matches_known_values_and_is_smooth_at_the_branches() {
        assert!((log_ndtr(0.0) - 0.5f64.ln()).abs() < 1e-15);
        // Phi(1.96) = 0.9750021048517795
        assert!((log_ndtr(1.96) - 0.975_002_104_851_779_5_f64.ln()).abs() < 1e-13);
        // Phi(-5) = 2.866515718791939e-7
        assert!((log_ndtr(-5.0) - 2.866_515_718_791_939e-7_f64.ln()).abs() < 1e-11);
        // Far tail: ln Phi(-40) = -804.608442013754...
        assert!(
            (log_ndtr(-40.0) - (-804.608_442_013_754)).abs() < 1e-8,
            "{}",
            log_ndtr(-40.0)
        );
        let a = log_ndtr(-37.0 + 1e-9);
        let b = log_ndtr(-37.0 - 1e-9);
        assert!((a - b).abs() < 1e-6, "{a} {b}");
        assert!(log_ndtr(40.0) <= 0.0 && log_ndtr(40.0) > -1e-300);
        assert!(log_ndtr(-1e6).is_finite());
    }

    #[test]
    fn component_gradients_match_finite_differences() {
        let h = 1e-6;
        for &(u, m, s) in &[
            (0.3, -0.2, -0.5),
            (-1.0, 0.4, 0.1),
            (1.0, 0.4, -0.7),
            (1.0, 3.0, -1.0),
            (-1.0, 2.0, -2.0),
            (-0.99, -1.5, 0.3),
        ] {
            let (_, dm, ds) = log_prob_component(u, m, s);
            let fm =
                (log_prob_component(u, m + h, s).0 - log_prob_component(u, m - h, s).0) / (2.0 * h);
            let fs =
                (log_prob_component(u, m, s + h).0 - log_prob_component(u, m, s - h).0) / (2.0 * h);
            assert!(
                (fm - dm).abs() < 1e-6 * (1.0 + dm.abs()),
                "u {u} m {m} s {s}: dmean {dm} vs {fm}"
            );
            assert!(
                (fs - ds).abs() < 1e-6 * (1.0 + ds.abs()),
                "u {u} m {m} s {s}: dlogstd {ds} vs {fs}"
            );
        }
    }

    #[test]
    fn censored_probabilities_sum_to_one() {
        // P(u <= -1) + integral of the density over (-1, 1) + P(u >= 1) = 1.
        let (m, s) = (0.3_f64, -0.4_f64);
        let lo = log_prob_component(-1.0, m, s).0.exp();
        let hi = log_prob_component(1.0, m, s).0.exp();
        let n = 20_000;
        let mid: f64 = (0..n)
            .map(|k| {
                let u = -1.0 + (k as f64 + 0.5) * 2.0 / n as f64;
                log_prob_component(u, m, s).0.exp() * 2.0 / n as f64
            })
            .sum();
        assert!((lo + mid + hi - 1.0).abs() < 1e-7, "{}", lo + mid + hi);
    }

    #[test]
    fn action_maps_round_trip_and_clip() {
        for &(lo, hi) in &[(0.0, 1.0), (-1.0, 1.0)] {
            assert_eq!(to_env_action(-5.0, lo, hi), lo);
            assert_eq!(to_env_action(5.0, lo, hi), hi);
            assert_eq!(to_normalized(lo, lo, hi), -1.0);
            assert_eq!(to_normalized(hi, lo, hi), 1.0);
            for &u in &[-0.75, -0.1, 0.0, 0.5, 0.9] {
                assert!((to_normalized(to_env_action(u, lo, hi), lo, hi) - u).abs() < 1e-15);
            }
        }
        assert_eq!(to_env_action(0.2, -1.0, 1.0), 0.2);
        assert!(to_env_action(f64::NAN, 0.0, 1.0).is_nan());
    }

    #[test]
    fn entropy_of_a_standard_normal() {
        assert!((gaussian_entropy(&[0.0]) - 1.418_938_533_204_672_7).abs() < 1e-15);
        assert!(
            (gaussian_entropy(&[0.0, 1.0]) - (2.0 * 1.418_938_533_204_672_7 + 1.0)).abs() < 1e-14
        );
    }
}
