//! Time clusters (eq. 9) and the timing pool's filters (eq. 10-11).
//!
//! One RL step is a *time cluster* of `n_step` physics steps, `1 / N_div` of the gait cycle. While it
//! runs, every IMU sample goes into a [`ClusterFilter`]; the filter's value at the end of the cluster
//! is the state's filtered velocity (and gyro). The default filter, [`IncrementalMean`], is eq. 11:
//! allocation-free and `O(1)` per sample.
//!
//! ```
//! use rat_core::cluster::{ClusterFilter, IncrementalMean};
//! use rat_core::nalgebra::Vector3;
//! let mut f = IncrementalMean::default();
//! for k in 1..=4 {
//!     f.push(Vector3::new(k as f64, 0.0, -(k as f64)));
//! }
//! assert_eq!(f.value(), Vector3::new(2.5, 0.0, -2.5));
//! assert_eq!(f.count(), 4);
//! ```

use crate::error::TimingError;
use crate::spec::CycleTiming;
use nalgebra::Vector3;

/// A validated time-cluster layout: `n_step` physics steps per RL step, `n_div` RL steps per cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimeCluster {
    n_step: u32,
    n_div: u32,
    timestep_ns: u64,
}

impl TimeCluster {
    /// A layout from explicit counts.
    ///
    /// # Errors
    /// [`TimingError::NonPositive`] for zero counts or a non-positive timestep.
    pub fn new(n_step: u32, n_div: u32, timestep_s: f64) -> Result<TimeCluster, TimingError> {
        if n_step == 0 {
            return Err(TimingError::NonPositive {
                field: "n_step",
                value: 0.0,
            });
        }
        if n_div == 0 {
            return Err(TimingError::NonPositive {
                field: "n_div",
                value: 0.0,
            });
        }
        if !(timestep_s.is_finite() && timestep_s > 0.0) {
            return Err(TimingError::NonPositive {
                field: "timestep_s",
                value: timestep_s,
            });
        }
        Ok(TimeCluster {
            n_step,
            n_div,
            timestep_ns: (timestep_s * 1e9).round() as u64,
        })
    }

    /// The layout given by a gait's timing rule (see [`CycleTiming`]).
    ///
    /// # Errors
    /// [`TimingError::NonPositive`] for a non-positive frequency, timestep or `n_div`;
    /// [`TimingError::NotWhole`] when [`CycleTiming::Eq9`] gives no positive whole number.
    pub(crate) fn from_gait(
        timing: CycleTiming,
        n_div: u32,
        timestep_s: f64,
    ) -> Result<TimeCluster, TimingError> {
        if n_div == 0 {
            return Err(TimingError::NonPositive {
                field: "n_div",
                value: 0.0,
            });
        }
        if !(timestep_s.is_finite() && timestep_s > 0.0) {
            return Err(TimingError::NonPositive {
                field: "timestep_s",
                value: timestep_s,
            });
        }
        match timing {
            CycleTiming::Eq9 { frequency_hz } => {
                if !(frequency_hz.is_finite() && frequency_hz > 0.0) {
                    return Err(TimingError::NonPositive {
                        field: "frequency_hz",
                        value: frequency_hz,
                    });
                }
                let exact = 1.0 / (frequency_hz * timestep_s * f64::from(n_div));
                let whole = exact.round();
                if whole < 1.0
                    || (exact - whole).abs() > 1e-6 * whole.max(1.0)
                    || whole > f64::from(u32::MAX)
                {
                    return Err(TimingError::NotWhole {
                        frequency_hz,
                        timestep_s,
                        n_div,
                        n_step_exact: exact,
                    });
                }
                TimeCluster::new(whole as u32, n_div, timestep_s)
            }
            CycleTiming::AuthorsCode { frequency_hz } => {
                if !(frequency_hz.is_finite() && frequency_hz > 0.0) {
                    return Err(TimingError::NonPositive {
                        field: "frequency_hz",
                        value: frequency_hz,
                    });
                }
                let raw = (1.0 / (timestep_s * frequency_hz) / 2.0).floor();
                if !(raw >= 1.0 && raw < f64::from(u32::MAX)) {
                    return Err(TimingError::NotWhole {
                        frequency_hz,
                        timestep_s,
                        n_div,
                        n_step_exact: raw / f64::from(n_div),
                    });
                }
                let per_cycle = (raw as u64).div_ceil(u64::from(n_div)) * u64::from(n_div);
                TimeCluster::new((per_cycle / u64::from(n_div)) as u32, n_div, timestep_s)
            }
        }
    }

    /// Physics steps per RL step, `n_step`.
    pub fn n_step(&self) -> u32 {
        self.n_step
    }

    /// RL steps per gait cycle, `N_div`.
    pub fn n_div(&self) -> u32 {
        self.n_div
    }

    /// Physics steps per gait cycle, `n_step * N_div`.
    pub fn steps_per_cycle(&self) -> u32 {
        self.n_step * self.n_div
    }

    /// Physics timestep (s).
    pub fn timestep_s(&self) -> f64 {
        self.timestep_ns as f64 * 1e-9
    }

    /// Gait cycle duration `T` (s).
    pub fn cycle_seconds(&self) -> f64 {
        f64::from(self.steps_per_cycle()) * self.timestep_s()
    }

    /// Effective gait frequency `1 / T` (Hz).
    pub fn frequency_hz(&self) -> f64 {
        1.0 / self.cycle_seconds()
    }

    /// Duration of one RL step (s).
    pub fn cluster_seconds(&self) -> f64 {
        f64::from(self.n_step) * self.timestep_s()
    }

    /// Phase index `i_C` of the RL step number `rl_step` (counted from the gait start).
    pub fn phase_index(&self, rl_step: u64) -> u32 {
        (rl_step % u64::from(self.n_div)) as u32
    }
}

/// A filter of the timing pool: sees every sample of a cluster, gives one value at its end.
///
/// Implementations must not allocate in [`push`](Self::push) or [`reset`](Self::reset).
pub trait ClusterFilter: Send {
    /// Forgets all samples (start of a cluster).
    fn reset(&mut self);
    /// Adds one sample.
    fn push(&mut self, sample: Vector3<f64>);
    /// The filtered value of the samples since the last reset (zero if none).
    fn value(&self) -> Vector3<f64>;
    /// Number of samples since the last reset.
    fn count(&self) -> u32;
}

/// Eq. 11: `V_k = (k - 1) / k V_(k-1) + v_k / k`, computed as `V_(k-1) + (v_k - V_(k-1)) / k`
/// (algebraically identical, one division, no growth of rounding error with `k`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IncrementalMean {
    mean: Vector3<f64>,
    k: u32,
}

/// `1 / k` for `k < RECIPROCALS.len()`, so the filter's hot path has no division.
static RECIPROCALS: [f64; 1024] = {
    let mut t = [0.0; 1024];
    let mut k = 1;
    while k < 1024 {
        t[k] = 1.0 / k as f64;
        k += 1;
    }
    t
};

impl ClusterFilter for IncrementalMean {
    #[inline]
    fn reset(&mut self) {
        self.mean = Vector3::zeros();
        self.k = 0;
    }

    #[inline]
    fn push(&mut self, sample: Vector3<f64>) {
        self.k += 1;
        let inv = match RECIPROCALS.get(self.k as usize) {
            Some(r) => *r,
            None => 1.0 / f64::from(self.k),
        };
        self.mean += (sample - self.mean) * inv;
    }

    #[inline]
    fn value(&self) -> Vector3<f64> {
        self.mean
    }

    #[inline]
    fn count(&self) -> u32 {
        self.k
    }
}

/// An exponential moving average `y <- y + alpha (v - y)` seeded with the first sample: an
/// alternative filter that weights the end of the cluster more.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExponentialAverage {
    alpha: f64,
    value: Vector3<f64>,
    k: u32,
}

impl ExponentialAverage {
    /// A filter with smoothing factor `alpha` in `(0, 1]` (clamped into that range).
    pub fn new(alpha: f64) -> Self {
        let alpha = if alpha.is_finite() {
            alpha.clamp(f64::MIN_POSITIVE, 1.0)
        } else {
            1.0
        };
        ExponentialAverage {
            alpha,
            value: Vector3::zeros(),
            k: 0,
        }
    }
}

impl ClusterFilter for ExponentialAverage {
    fn reset(&mut self) {
        self.value = Vector3::zeros();
        self.k = 0;
    }

    fn push(&mut self, sample: Vector3<f64>) {
        if self.k == 0 {
            self.value = sample;
        } else {
            self.value += (sample - self.value) * self.alpha;
        }
        self.k += 1;
    }

    fn value(&self) -> Vector3<f64> {
        self.value
    }

    fn count(&self) -> u32 {
        self.k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn authors_timing_gives_47_steps_and_0_752_s() {
        let c = TimeCluster::from_gait(CycleTiming::AuthorsCode { frequency_hz: 0.67 }, 8, 0.002)
            .unwrap();
        assert_eq!(c.n_step(), 47);
        assert_eq!(c.steps_per_cycle(), 376);
        assert!((c.cycle_seconds() - 0.752).abs() < 1e-12);
        assert_eq!(c.phase_index(9), 1);
    }

    #[test]
    fn eq9_accepts_whole_and_rejects_fractional() {
        let c = TimeCluster::from_gait(
            CycleTiming::Eq9 {
                frequency_hz: 1.0 / 0.752,
            },
            8,
            0.002,
        )
        .unwrap();
        assert_eq!(c.n_step(), 47);
        let c = TimeCluster::from_gait(CycleTiming::Eq9 { frequency_hz: 1.25 }, 8, 0.002).unwrap();
        assert_eq!(c.n_step(), 50);
        let e =
            TimeCluster::from_gait(CycleTiming::Eq9 { frequency_hz: 0.67 }, 8, 0.002).unwrap_err();
        match e {
            TimingError::NotWhole { n_step_exact, .. } => {
                assert!((n_step_exact - 93.2835).abs() < 1e-3)
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            TimeCluster::from_gait(CycleTiming::Eq9 { frequency_hz: -1.0 }, 8, 0.002),
            Err(TimingError::NonPositive { .. })
        ));
        assert!(
            TimeCluster::from_gait(
                CycleTiming::Eq9 {
                    frequency_hz: 1000.0
                },
                8,
                0.002
            )
            .is_err()
        );
    }

    #[test]
    fn incremental_mean_equals_batch_mean() {
        let samples: Vec<Vector3<f64>> = (0..47)
            .map(|k| Vector3::new((k as f64 * 0.37).sin(), k as f64, 1e-3 * k as f64))
            .collect();
        let mut f = IncrementalMean::default();
        for s in &samples {
            f.push(*s);
        }
        let batch: Vector3<f64> = samples.iter().sum::<Vector3<f64>>() / samples.len() as f64;
        assert!((f.value() - batch).norm() < 1e-12);
        assert_eq!(f.count(), 47);
        f.reset();
        assert_eq!(f.value(), Vector3::zeros());
        assert_eq!(f.count(), 0);
    }

    #[test]
    fn long_clusters_past_the_reciprocal_table_stay_exact() {
        let mut f = IncrementalMean::default();
        for k in 0..3000 {
            f.push(Vector3::new(k as f64, 1.0, -2.0));
        }
        assert!((f.value() - Vector3::new(1499.5, 1.0, -2.0)).norm() < 1e-9);
    }

    #[test]
    fn exponential_average_tracks_a_step() {
        let mut f = ExponentialAverage::new(0.5);
        f.push(Vector3::new(0.0, 0.0, 0.0));
        for _ in 0..40 {
            f.push(Vector3::new(1.0, 0.0, 0.0));
        }
        assert!((f.value().x - 1.0).abs() < 1e-9);
    }
}
