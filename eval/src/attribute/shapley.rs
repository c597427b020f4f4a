//! Exact Shapley values of a cooperative game over `k` players, from the value of every
//! coalition, and confidence intervals over seeds.
//!
//! A coalition is a bit mask (`1 << i` for player `i`); `values[mask]` is its value. Player `i`'s
//! share is its marginal contribution averaged over every order in which the players can join:
//! `phi_i = sum over S without i of |S|! (k - |S| - 1)! / k! (v(S + i) - v(S))`. The shares sum to
//! `v(all) - v(none)` (efficiency), a player that never changes a value gets 0 (null player), and
//! two interchangeable players get equal shares (symmetry).

use serde::Serialize;

/// The most players: `2^k` coalitions are evaluated, each an evaluation of the policy.
pub const MAX_PLAYERS: usize = 10;

/// `n!` as `f64` (exact up to 18!).
fn factorial(n: usize) -> f64 {
    (1..=n).map(|i| i as f64).product()
}

/// Every player's Shapley value from the values of all `2^k` coalitions.
///
/// # Panics
/// Never for `values.len() == 1 << k` with `k <= MAX_PLAYERS`; other lengths are a caller's bug
/// and give `None`.
pub fn shapley(k: usize, values: &[f64]) -> Option<Vec<f64>> {
    if k > MAX_PLAYERS || values.len() != 1 << k {
        return None;
    }
    let weights: Vec<f64> = (0..k)
        .map(|s| factorial(s) * factorial(k - s - 1) / factorial(k))
        .collect();
    Some(
        (0..k)
            .map(|i| {
                let bit = 1usize << i;
                (0..values.len())
                    .filter(|m| m & bit == 0)
                    .map(|m| weights[m.count_ones() as usize] * (values[m | bit] - values[m]))
                    .sum()
            })
            .collect(),
    )
}

/// A mean with its two-sided 95 % confidence interval over independent samples (Student's t).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// The sample mean.
    pub mean: f64,
    /// Lower end of the 95 % interval (`None` for a single sample).
    pub low: Option<f64>,
    /// Upper end of the 95 % interval.
    pub high: Option<f64>,
}

/// The 97.5 % quantile of Student's t with `dof` degrees of freedom (1 to 30 tabulated, the normal
/// quantile beyond).
fn t975(dof: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::NAN,
        d if d <= 30 => T[d - 1],
        _ => 1.960,
    }
}

impl Interval {
    /// The mean of `samples` and its 95 % interval (none for fewer than 2 samples; an empty slice
    /// gives a NaN mean, which callers avoid by refusing zero episodes).
    pub fn of(samples: &[f64]) -> Interval {
        let n = samples.len();
        let mean = samples.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return Interval {
                mean,
                low: None,
                high: None,
            };
        }
        let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let half = t975(n - 1) * (var / n as f64).sqrt();
        Interval {
            mean,
            low: Some(mean - half),
            high: Some(mean + half),
        }
    }

    /// Whether `x` lies inside the interval (the mean itself when there is no interval).
    pub fn contains(&self, x: f64) -> bool {
        match (self.low, self.high) {
            (Some(l), Some(h)) => (l..=h).contains(&x),
            _ => x == self.mean,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn an_additive_game_gives_each_player_its_own_weight() {
        let w = [0.5, -1.25, 2.0];
        let values: Vec<f64> = (0..8usize)
            .map(|m| (0..3).filter(|i| m & (1 << i) != 0).map(|i| w[i]).sum())
            .collect();
        let phi = shapley(3, &values).unwrap();
        for (p, w) in phi.iter().zip(w) {
            assert!((p - w).abs() < 1e-12, "{phi:?}");
        }
    }

    #[test]
    fn an_interaction_is_split_evenly_between_the_two_players() {
        // v = 1 only when both players 0 and 1 are in; player 2 is a null player.
        let values: Vec<f64> = (0..8usize).map(|m| f64::from(m & 3 == 3)).collect();
        let phi = shapley(3, &values).unwrap();
        assert_eq!(phi, vec![0.5, 0.5, 0.0]);
    }

    #[test]
    fn bad_lengths_are_refused() {
        assert_eq!(shapley(2, &[0.0; 3]), None);
        assert_eq!(shapley(MAX_PLAYERS + 1, &[]), None);
        assert_eq!(shapley(0, &[4.0]), Some(vec![]));
    }

    #[test]
    fn intervals_follow_student_t() {
        let i = Interval::of(&[1.0, 2.0, 3.0]);
        assert_eq!(i.mean, 2.0);
        // s = 1, t(2) = 4.303: half width 4.303 / sqrt(3).
        assert!((i.high.unwrap() - 2.0 - 4.303 / 3f64.sqrt()).abs() < 1e-12);
        assert!(i.contains(0.0) && !i.contains(5.0));
        let one = Interval::of(&[1.5]);
        assert_eq!((one.low, one.high), (None, None));
        assert!(one.contains(1.5) && !one.contains(1.4));
    }

    proptest! {
        #[test]
        fn shares_sum_to_the_gap(k in 0usize..7, seed in any::<u64>()) {
            let mut x = seed | 1;
            let values: Vec<f64> = (0..1usize << k)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x % 10_000) as f64 / 1000.0 - 5.0
                })
                .collect();
            let phi = shapley(k, &values).unwrap();
            let gap = values[(1 << k) - 1] - values[0];
            prop_assert!((phi.iter().sum::<f64>() - gap).abs() < 1e-9);
        }
    }
}
