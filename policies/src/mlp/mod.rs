//! A small multilayer perceptron on nalgebra with hand-written backpropagation.
//!
//! # Why hand-written
//!
//! The networks of this project are tiny (12-64-64-4 for the policy mean, 12-64-64-1 for the value)
//! and are trained on minibatches of 64. At that size a deep-learning framework's graph building,
//! dispatch and allocation cost more than the arithmetic: the project's issue measured candle and burn
//! 1.5 to 2.5 times slower than this code on a 12-64-64-4 batch-64 train step, and each added 6 to 7
//! minutes to a clean build of the workspace (the CI machine has 2 cores). Here the three matrix
//! products of each layer go through nalgebra's `gemm`, which hands dynamic matrices larger than 5x5
//! to `matrixmultiply` (already a dependency of nalgebra, so this module adds no compile time); the
//! train step measured by `cargo bench -p rat-policies --bench ppo -- mlp_train_step` is in the
//! crate's README figures.
//!
//! # Layout
//!
//! Parameters live in one flat `f64` slice so that the optimiser and the gradient-norm clipping see a
//! single vector. An [`MlpLayout`] says where each layer sits: for layer `l` with `n_in` inputs and
//! `n_out` outputs, the weights `W_l` (`n_out x n_in`, column-major) come first, then the bias `b_l`
//! (`n_out`). Batches are matrices with one sample per **column** (`features x batch`).
//!
//! # Files
//!
//! [`layout`] (where the parameters sit, initialisation, forward and backward passes), [`gemm`]
//! (the strided products of backpropagation), [`tanh`] (the hidden activation), [`workspace`]
//! (activations and deltas kept between the passes), `owned` (an MLP owning its parameters, for
//! the tests and the benches).

mod gemm;
mod layout;
#[cfg(any(test, feature = "testing"))]
mod owned;
mod tanh;
mod workspace;

pub(crate) use layout::MlpLayout;
#[cfg(any(test, feature = "testing"))]
pub(crate) use owned::Mlp;
pub(crate) use workspace::MlpWorkspace;

use crate::config::Activation;
use tanh::tanh;

impl Activation {
    /// The activation of a pre-activation `z`.
    #[inline]
    fn apply(self, z: f64) -> f64 {
        match self {
            Activation::Tanh => tanh(z),
            Activation::Relu => z.max(0.0),
        }
    }

    /// Derivative expressed through the activation's output `h`.
    #[inline]
    fn derivative_from_output(self, h: f64) -> f64 {
        match self {
            Activation::Tanh => 1.0 - h * h,
            Activation::Relu => {
                if h > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::NetworkError;
    use nalgebra::DMatrix;

    fn loss(mlp: &Mlp, x: &DMatrix<f64>, target: &DMatrix<f64>) -> f64 {
        let y = mlp.forward(x).unwrap();
        0.5 * (y - target).norm_squared()
    }

    fn check_gradient(activation: Activation) {
        let mut mlp = Mlp::new(&[5, 7, 6, 3], activation, 11).unwrap();
        // Non-zero biases so every path is exercised.
        let n = mlp.params().len();
        for (i, p) in mlp.params_mut().iter_mut().enumerate() {
            *p += 0.01 * ((i as f64) * 0.37).sin();
        }
        let x = DMatrix::from_fn(5, 4, |i, j| ((i * 4 + j) as f64 * 0.61).cos());
        let target = DMatrix::from_fn(3, 4, |i, j| ((i + 2 * j) as f64 * 0.3).sin());
        let mut ws = MlpWorkspace::default();
        let y = mlp.forward_ws(&x.as_view(), &mut ws).unwrap().clone();
        let d_out = &y - &target;
        let mut grad = vec![0.0; n];
        let mut d_in = DMatrix::zeros(5, 4);
        let params = mlp.params().to_vec();
        mlp.layout()
            .backward(&params, &mut ws, &d_out, &mut grad, Some(&mut d_in))
            .unwrap();
        let h = 1e-6;
        for (i, &g) in grad.iter().enumerate() {
            let orig = mlp.params()[i];
            mlp.params_mut()[i] = orig + h;
            let lp = loss(&mlp, &x, &target);
            mlp.params_mut()[i] = orig - h;
            let lm = loss(&mlp, &x, &target);
            mlp.params_mut()[i] = orig;
            let fd = (lp - lm) / (2.0 * h);
            assert!(
                (fd - g).abs() <= 1e-6 * (1.0 + fd.abs()),
                "{activation:?} param {i}: fd {fd}, analytic {}",
                g
            );
        }
        for r in 0..5 {
            for c in 0..4 {
                let mut xp = x.clone();
                xp[(r, c)] += h;
                let mut xm = x.clone();
                xm[(r, c)] -= h;
                let fd = (loss(&mlp, &xp, &target) - loss(&mlp, &xm, &target)) / (2.0 * h);
                assert!(
                    (fd - d_in[(r, c)]).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "input ({r},{c}): fd {fd}, analytic {}",
                    d_in[(r, c)]
                );
            }
        }
    }

    #[test]
    fn tanh_gradient_matches_finite_differences() {
        check_gradient(Activation::Tanh);
    }

    #[test]
    fn relu_gradient_matches_finite_differences() {
        check_gradient(Activation::Relu);
    }

    #[test]
    fn large_batches_use_the_same_maths_as_single_samples() {
        // Batch 64 goes through matrixmultiply; single columns through nalgebra's gemv.
        let mlp = Mlp::new(&[12, 64, 64, 4], Activation::Tanh, 3).unwrap();
        let x = DMatrix::from_fn(12, 64, |i, j| ((i * 64 + j) as f64 * 0.013).sin());
        let y = mlp.forward(&x).unwrap();
        for j in [0, 17, 63] {
            let yj = mlp.forward(&x.columns(j, 1).into_owned()).unwrap();
            for i in 0..4 {
                assert!((y[(i, j)] - yj[(i, 0)]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn bad_shapes_are_typed_errors() {
        assert!(matches!(
            MlpLayout::new(&[3], Activation::Tanh, 0),
            Err(NetworkError::Shape { .. })
        ));
        assert!(matches!(
            MlpLayout::new(&[3, 0, 2], Activation::Tanh, 0),
            Err(NetworkError::Shape { .. })
        ));
        let mlp = Mlp::new(&[3, 4, 2], Activation::Tanh, 0).unwrap();
        assert!(matches!(
            mlp.forward(&DMatrix::zeros(2, 1)),
            Err(NetworkError::InputShape {
                expected: 3,
                got: 2
            })
        ));
        let mut ws = MlpWorkspace::default();
        let layout = mlp.layout().clone();
        assert!(matches!(
            layout.forward(&[0.0; 3], &DMatrix::zeros(3, 1).as_view(), &mut ws),
            Err(NetworkError::ParamLength {
                expected: 26,
                got: 3
            })
        ));
    }
}
