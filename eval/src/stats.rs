//! The statistics every report uses: mean, population standard deviation, rates.
//!
//! One behaviour on empty input everywhere: the mean, the standard deviation and a rate of no
//! values are NaN (not 0), so an empty aggregate can never pass for a measured zero. The
//! evaluation configurations reject zero episodes ([`EvalError::Config`](crate::EvalError)), so
//! no report produces an empty aggregate from valid settings; where a report aggregates a subset
//! that can be empty (a heatmap cell without policies), NaN renders as `-`.
//!
//! The formulas are fixed, for bit-identical reports: the mean is the left-to-right sum divided
//! by the count, the standard deviation the square root of the mean squared deviation from it
//! (population, `1/n`).

/// Mean of `v` (NaN for an empty slice).
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Mean and population standard deviation of `v` (both NaN for an empty slice).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// `count / total` as a fraction (NaN when `total` is 0).
pub fn rate(count: usize, total: usize) -> f64 {
    if total == 0 {
        f64::NAN
    } else {
        count as f64 / total as f64
    }
}

/// Mean of `v` when it has values, else `None` (the optional figures of the reports).
pub fn mean_if_any(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| mean(v))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_input_is_nan_everywhere() {
        assert!(mean(&[]).is_nan());
        let (m, s) = mean_std(&[]);
        assert!(m.is_nan() && s.is_nan());
        assert!(rate(0, 0).is_nan());
        assert_eq!(mean_if_any(&[]), None);
    }

    #[test]
    fn population_statistics() {
        assert_eq!(mean_std(&[1.0, 3.0]), (2.0, 1.0));
        assert_eq!(mean_std(&[5.0]), (5.0, 0.0));
        assert_eq!(rate(2, 3), 2.0 / 3.0);
        assert_eq!(mean_if_any(&[1.0, 2.0]), Some(1.5));
        // The same bits as the formula written out (the reports' figures depend on it).
        let v = [0.1, 0.7, 1.0 / 3.0, 2.5e-3];
        let m = v.iter().sum::<f64>() / 4.0;
        let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 4.0).sqrt();
        assert_eq!(mean_std(&v).0.to_bits(), m.to_bits());
        assert_eq!(mean_std(&v).1.to_bits(), s.to_bits());
    }
}
