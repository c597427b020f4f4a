//! Adam (Kingma & Ba 2015) over a flat parameter vector, and gradient-norm clipping.
//!
//! The update follows PyTorch's `torch.optim.Adam` (which SB3 uses):
//! `m = b1 m + (1 - b1) g`, `v = b2 v + (1 - b2) g^2`,
//! `p -= (lr / (1 - b1^t)) m / (sqrt(v) / sqrt(1 - b2^t) + eps)`.

use crate::config::AdamConfig;
use serde::{Deserialize, Serialize};

/// Adam's state: first and second moment estimates and the step count (the optimiser state a
/// [`Checkpoint`](crate::checkpoint::Checkpoint) saves).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Adam {
    /// The constants.
    pub config: AdamConfig,
    /// First-moment estimate per parameter.
    pub m: Vec<f64>,
    /// Second-moment estimate per parameter.
    pub v: Vec<f64>,
    /// Steps taken.
    pub t: u64,
}

impl Adam {
    /// A fresh optimiser for `n` parameters.
    pub(crate) fn new(n: usize, config: AdamConfig) -> Adam {
        Adam {
            config,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One step with learning rate `lr` on `params` given `grad` (both as long as the moments;
    /// extra elements are ignored).
    pub(crate) fn step(&mut self, params: &mut [f64], grad: &[f64], lr: f64) {
        self.t += 1;
        let AdamConfig {
            beta1: b1,
            beta2: b2,
            epsilon: eps,
        } = self.config;
        let t = self.t.min(i32::MAX as u64) as i32;
        let bc1 = 1.0 - b1.powi(t);
        let bc2_sqrt = (1.0 - b2.powi(t)).sqrt();
        let step_size = lr / bc1;
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grad)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            let denom = v.sqrt() / bc2_sqrt + eps;
            *p -= step_size * *m / denom;
        }
    }
}

/// The L2 norm of `grad`, summed in index order.
pub(crate) fn l2_norm(grad: &[f64]) -> f64 {
    grad.iter().map(|g| g * g).sum::<f64>().sqrt()
}

/// Rescales `grad` so that its L2 norm is at most `max_norm` (PyTorch's `clip_grad_norm_`: factor
/// `max_norm / (norm + 1e-6)` when below 1). Returns the norm before clipping.
pub(crate) fn clip_grad_norm(grad: &mut [f64], max_norm: f64) -> f64 {
    let norm = l2_norm(grad);
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        for g in grad.iter_mut() {
            *g *= coef;
        }
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_step_moves_by_about_the_learning_rate() {
        let mut adam = Adam::new(
            1,
            AdamConfig {
                beta1: 0.9,
                beta2: 0.999,
                epsilon: 1e-8,
            },
        );
        let mut p = [1.0];
        adam.step(&mut p, &[0.5], 0.1);
        assert!((p[0] - 0.9).abs() < 1e-6);
    }

    #[test]
    fn two_steps_match_a_hand_computation() {
        let cfg = AdamConfig {
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        };
        let mut adam = Adam::new(2, cfg);
        let mut p = [1.0, -2.0];
        adam.step(&mut p, &[0.2, -0.4], 0.01);
        // t = 1: m = 0.1 g, v = 0.001 g^2, m_hat = g, v_hat = g^2: p -= lr * g / (|g| + eps).
        assert!((p[0] - (1.0 - 0.01 * 0.2 / (0.2 + 1e-8))).abs() < 1e-15);
        assert!((p[1] - (-2.0 + 0.01 * 0.4 / (0.4 + 1e-8))).abs() < 1e-15);
        adam.step(&mut p, &[0.1, 0.0], 0.01);
        // t = 2, component 0: m = 0.9*0.02 + 0.1*0.1 = 0.028; v = 0.999*4e-5 + 0.001*0.01 = 4.996e-5.
        let m = 0.028_f64;
        let v = 4.996e-5_f64;
        let step = 0.01 / (1.0 - 0.81) * m / (v.sqrt() / (1.0 - 0.998001_f64).sqrt() + 1e-8);
        let expected0 = 1.0 - 0.01 * 0.2 / (0.2 + 1e-8) - step;
        assert!((p[0] - expected0).abs() < 1e-12, "{} vs {expected0}", p[0]);
        assert_eq!(adam.t, 2);
    }

    #[test]
    fn adam_minimises_a_quadratic() {
        let mut adam = Adam::new(
            3,
            AdamConfig {
                beta1: 0.9,
                beta2: 0.999,
                epsilon: 1e-8,
            },
        );
        let target = [1.0, -3.0, 0.5];
        let mut p = [0.0; 3];
        for _ in 0..3000 {
            let g: Vec<f64> = p.iter().zip(&target).map(|(x, t)| 2.0 * (x - t)).collect();
            adam.step(&mut p, &g, 0.01);
        }
        for (x, t) in p.iter().zip(&target) {
            assert!((x - t).abs() < 1e-3, "{x} vs {t}");
        }
    }

    #[test]
    fn clipping_rescales_only_large_gradients() {
        let mut g = [3.0, 4.0];
        let n = clip_grad_norm(&mut g, 1.0);
        assert_eq!(n, 5.0);
        assert!((l2_norm(&g) - 1.0).abs() < 1e-6);
        assert!((g[0] / g[1] - 0.75).abs() < 1e-12);
        let mut small = [0.3, 0.4];
        assert!((clip_grad_norm(&mut small, 1.0) - 0.5).abs() < 1e-15);
        assert_eq!(small, [0.3, 0.4]);
    }
}
