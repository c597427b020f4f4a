//! Running observation normalisation: `clip((o - mean) / sqrt(var + eps), -clip, clip)`.
//!
//! Statistics are merged batch by batch with the parallel-variance formula of Chan et al., as SB3's
//! `RunningMeanStd`, starting from mean 0, variance 1 and a count of `1e-4`. The trainer freezes the
//! statistics while it collects a rollout and while it updates on it (so the log-probabilities and
//! values of a rollout are computed with one normalisation throughout), then merges that rollout's
//! raw observations in a fixed order (environment 0 first, oldest step first).

use crate::config::ObsNormConfig;
use crate::error::NetworkError;
use serde::{Deserialize, Serialize};

/// Running mean and variance of observations, and the normalisation they define (part of a
/// policy's [`PolicyState`](crate::gaussian::PolicyState)): running mean and variance merged with
/// Chan's parallel formula, as SB3's `RunningMeanStd`, from mean 0, variance 1 and a count of
/// `1e-4`; the trainer merges each rollout's raw observations after its update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsNormalizer {
    /// The settings.
    pub config: ObsNormConfig,
    /// Running mean per component.
    pub mean: Vec<f64>,
    /// Running (population) variance per component.
    pub var: Vec<f64>,
    /// Number of samples merged (starts at `1e-4`).
    pub count: f64,
}

/// Initial sample count, so the first batch all but replaces the prior (mean 0, variance 1).
pub(crate) const INITIAL_COUNT: f64 = 1e-4;

impl ObsNormalizer {
    /// A normaliser for `dim`-dimensional observations with no data yet.
    pub(crate) fn new(dim: usize, config: ObsNormConfig) -> ObsNormalizer {
        ObsNormalizer {
            config,
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: INITIAL_COUNT,
        }
    }

    /// Observation dimension.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Writes the normalised `raw` into `out` (a copy when normalisation is disabled). Both slices
    /// must have [`dim`](Self::dim) elements (extra elements are ignored).
    #[inline]
    pub fn normalize(&self, raw: &[f64], out: &mut [f64]) {
        if !self.config.enabled {
            out.copy_from_slice(raw);
            return;
        }
        let c = self.config.clip;
        for (((o, &x), &m), &v) in out.iter_mut().zip(raw).zip(&self.mean).zip(&self.var) {
            *o = ((x - m) / (v + self.config.epsilon).sqrt()).clamp(-c, c);
        }
    }

    /// Merges a batch of samples, `dim` values each, concatenated. Does nothing for an empty batch or
    /// when normalisation is disabled.
    ///
    /// # Errors
    /// [`NetworkError::InputShape`] if the length is not a multiple of the dimension.
    pub(crate) fn update(&mut self, samples: &[f64]) -> Result<(), NetworkError> {
        let d = self.dim();
        if d == 0 || !samples.len().is_multiple_of(d) {
            return Err(NetworkError::InputShape {
                expected: d,
                got: samples.len(),
            });
        }
        let n = samples.len() / d;
        if n == 0 || !self.config.enabled {
            return Ok(());
        }
        let nf = n as f64;
        let mut bmean = vec![0.0; d];
        for s in samples.chunks_exact(d) {
            for (m, x) in bmean.iter_mut().zip(s) {
                *m += x;
            }
        }
        for m in &mut bmean {
            *m /= nf;
        }
        let mut bvar = vec![0.0; d];
        for s in samples.chunks_exact(d) {
            for ((v, x), m) in bvar.iter_mut().zip(s).zip(&bmean) {
                *v += (x - m) * (x - m);
            }
        }
        for v in &mut bvar {
            *v /= nf;
        }
        let total = self.count + nf;
        for i in 0..d {
            let delta = bmean[i] - self.mean[i];
            let m2 =
                self.var[i] * self.count + bvar[i] * nf + delta * delta * self.count * nf / total;
            self.mean[i] += delta * nf / total;
            self.var[i] = m2 / total;
        }
        self.count = total;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> ObsNormConfig {
        ObsNormConfig {
            enabled: true,
            clip: 5.0,
            epsilon: 1e-8,
        }
    }

    #[test]
    fn the_first_batch_all_but_replaces_the_prior() {
        let mut n = ObsNormalizer::new(
            2,
            ObsNormConfig {
                clip: 10.0,
                ..cfg()
            },
        );
        n.update(&[1.0, 10.0, 3.0, 30.0]).unwrap(); // two samples of dimension 2
        let mut out = [0.0; 2];
        n.normalize(&[2.0, 20.0], &mut out);
        assert!(out[0].abs() < 1e-3 && out[1].abs() < 1e-3);
    }

    #[test]
    fn merged_batches_match_the_statistics_of_all_data() {
        let data: Vec<f64> = (0..300)
            .map(|i| ((i as f64) * 0.7).sin() * 3.0 + (i % 3) as f64)
            .collect();
        let mut n = ObsNormalizer::new(3, cfg());
        n.update(&data[..90]).unwrap();
        n.update(&data[90..]).unwrap();
        for j in 0..3 {
            let xs: Vec<f64> = data.iter().skip(j).step_by(3).copied().collect();
            let m = xs.iter().sum::<f64>() / xs.len() as f64;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64;
            // The prior (count 1e-4) shifts the result by about 1e-6 relative.
            assert!((n.mean[j] - m).abs() < 1e-5, "{} vs {m}", n.mean[j]);
            assert!(
                (n.var[j] - v).abs() < 1e-5 * (1.0 + v),
                "{} vs {v}",
                n.var[j]
            );
        }
        assert!((n.count - (100.0 + INITIAL_COUNT)).abs() < 1e-9);
    }

    #[test]
    fn normalisation_centres_scales_and_clips() {
        let mut n = ObsNormalizer::new(1, cfg());
        n.update(&[1.0, 3.0]).unwrap(); // mean 2, var 1
        let mut o = [0.0];
        n.normalize(&[3.0], &mut o);
        assert!((o[0] - 1.0).abs() < 1e-4);
        n.normalize(&[1e6], &mut o);
        assert_eq!(o[0], 5.0);
        n.normalize(&[-1e6], &mut o);
        assert_eq!(o[0], -5.0);
        let off = ObsNormalizer::new(
            1,
            ObsNormConfig {
                enabled: false,
                ..cfg()
            },
        );
        off.normalize(&[7.5], &mut o);
        assert_eq!(o[0], 7.5);
    }

    #[test]
    fn ragged_batches_are_typed_errors() {
        let mut n = ObsNormalizer::new(3, cfg());
        assert!(matches!(
            n.update(&[1.0; 4]),
            Err(NetworkError::InputShape {
                expected: 3,
                got: 4
            })
        ));
        n.update(&[]).unwrap();
        assert_eq!(n.count, INITIAL_COUNT);
    }
}
