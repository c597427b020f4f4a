//! Where an MLP's parameters sit in a flat slice, its initialisation, and its forward and backward
//! passes.

use super::gemm::{Gemm, gemm};
use super::workspace::MlpWorkspace;
use crate::config::Activation;
use crate::error::NetworkError;
use crate::rng::standard_normal;
use nalgebra::{DMatrix, DMatrixView, DVectorView};
use rand_chacha::ChaCha8Rng;

/// The shape of an MLP and where its parameters start in a flat parameter slice.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct MlpLayout {
    sizes: Vec<usize>,
    activation: Activation,
    offset: usize,
}

impl MlpLayout {
    /// A layout for layer widths `sizes` (input first, output last) whose parameters start at
    /// `offset` in the flat slice.
    ///
    /// # Errors
    /// [`NetworkError::Shape`] for fewer than two sizes or a zero width.
    pub(crate) fn new(
        sizes: &[usize],
        activation: Activation,
        offset: usize,
    ) -> Result<MlpLayout, NetworkError> {
        if sizes.len() < 2 {
            return Err(NetworkError::Shape {
                reason: format!("an MLP needs an input and an output size, got {sizes:?}"),
            });
        }
        if let Some(i) = sizes.iter().position(|&s| s == 0) {
            return Err(NetworkError::Shape {
                reason: format!("layer width {i} of {sizes:?} is zero"),
            });
        }
        Ok(MlpLayout {
            sizes: sizes.to_vec(),
            activation,
            offset,
        })
    }

    /// Layer widths, input first.
    pub(crate) fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Input width.
    pub(crate) fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Output width.
    pub(crate) fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Index of the first parameter in the flat slice.
    pub(crate) fn offset(&self) -> usize {
        self.offset
    }

    /// Number of layers with weights (`sizes.len() - 1`).
    pub(crate) fn num_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Number of parameters (weights and biases).
    pub(crate) fn num_params(&self) -> usize {
        self.sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// One past the last parameter in the flat slice.
    pub(crate) fn end(&self) -> usize {
        self.offset + self.num_params()
    }

    /// Start of the weights of layer `l` relative to the flat slice.
    fn layer_offset(&self, l: usize) -> usize {
        self.offset
            + self
                .sizes
                .windows(2)
                .take(l)
                .map(|w| w[0] * w[1] + w[1])
                .sum::<usize>()
    }

    pub(super) fn weights<'a>(&self, params: &'a [f64], l: usize) -> DMatrixView<'a, f64> {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l);
        DMatrixView::from_slice(&params[o..o + n_in * n_out], n_out, n_in)
    }

    fn weights_slice<'a>(&self, params: &'a [f64], l: usize) -> &'a [f64] {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l);
        &params[o..o + n_in * n_out]
    }

    pub(super) fn bias<'a>(&self, params: &'a [f64], l: usize) -> DVectorView<'a, f64> {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l) + n_in * n_out;
        DVectorView::from_slice(&params[o..o + n_out], n_out)
    }

    /// The biases of the output layer in `params`, mutably (for initialising the output).
    ///
    /// # Errors
    /// [`NetworkError::ParamLength`] if `params` is too short.
    pub(crate) fn output_bias_mut<'a>(
        &self,
        params: &'a mut [f64],
    ) -> Result<&'a mut [f64], NetworkError> {
        self.check_params(params)?;
        let l = self.num_layers() - 1;
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l) + n_in * n_out;
        Ok(&mut params[o..o + n_out])
    }

    fn check_params(&self, params: &[f64]) -> Result<(), NetworkError> {
        if params.len() < self.end() {
            return Err(NetworkError::ParamLength {
                expected: self.end(),
                got: params.len(),
            });
        }
        Ok(())
    }

    /// Fills this network's parameters with the orthogonal initialisation of Saxe et al. (as
    /// PyTorch's `orthogonal_` and SB3's `ortho_init`): each weight matrix is a random orthogonal
    /// matrix times `hidden_gain` (hidden layers) or `output_gain` (last layer); biases are zero.
    ///
    /// # Errors
    /// [`NetworkError::ParamLength`] if `params` is too short.
    pub(crate) fn init_orthogonal(
        &self,
        params: &mut [f64],
        hidden_gain: f64,
        output_gain: f64,
        rng: &mut ChaCha8Rng,
    ) -> Result<(), NetworkError> {
        self.check_params(params)?;
        for l in 0..self.num_layers() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let gain = if l + 1 == self.num_layers() {
                output_gain
            } else {
                hidden_gain
            };
            let w = orthogonal(n_out, n_in, rng) * gain;
            let o = self.layer_offset(l);
            params[o..o + n_in * n_out].copy_from_slice(w.as_slice());
            params[o + n_in * n_out..o + n_in * n_out + n_out].fill(0.0);
        }
        Ok(())
    }

    /// Forward pass of a batch `input` (`input_dim x batch`); the activations stay in `ws` for
    /// [`backward`](Self::backward). Returns the output (`output_dim x batch`).
    ///
    /// # Errors
    /// [`NetworkError::ParamLength`] or [`NetworkError::InputShape`].
    pub(crate) fn forward<'w>(
        &self,
        params: &[f64],
        input: &DMatrixView<'_, f64>,
        ws: &'w mut MlpWorkspace,
    ) -> Result<&'w DMatrix<f64>, NetworkError> {
        self.check_params(params)?;
        if input.nrows() != self.input_dim() {
            return Err(NetworkError::InputShape {
                expected: self.input_dim(),
                got: input.nrows(),
            });
        }
        let batch = input.ncols();
        ws.prepare(&self.sizes, batch);
        ws.acts[0].copy_from(input);
        let last = self.num_layers() - 1;
        for l in 0..self.num_layers() {
            let (prev, next) = ws.acts.split_at_mut(l + 1);
            let x = &prev[l];
            let y = &mut next[0];
            y.gemm(1.0, &self.weights(params, l), x, 0.0);
            let b = self.bias(params, l);
            let rows = y.nrows();
            for col in y.as_mut_slice().chunks_exact_mut(rows) {
                for (v, bi) in col.iter_mut().zip(b.iter()) {
                    *v += *bi;
                }
            }
            if l < last {
                let act = self.activation;
                for v in y.as_mut_slice() {
                    *v = act.apply(*v);
                }
            }
        }
        Ok(&ws.acts[self.num_layers()])
    }

    /// Backward pass after [`forward`](Self::forward) with the same `params` and `ws`: given
    /// `d_output = dL/dy` (`output_dim x batch`), **adds** `dL/dparams` into `grad` (same layout as
    /// `params`) and, if `d_input` is given, writes `dL/dinput` there.
    ///
    /// # Errors
    /// [`NetworkError::ParamLength`] or [`NetworkError::InputShape`] for mismatched buffers.
    pub(crate) fn backward(
        &self,
        params: &[f64],
        ws: &mut MlpWorkspace,
        d_output: &DMatrix<f64>,
        grad: &mut [f64],
        mut d_input: Option<&mut DMatrix<f64>>,
    ) -> Result<(), NetworkError> {
        self.check_params(params)?;
        self.check_params(grad)?;
        let batch = ws.batch;
        if ws.acts.len() != self.sizes.len() || d_output.shape() != (self.output_dim(), batch) {
            return Err(NetworkError::InputShape {
                expected: self.output_dim(),
                got: d_output.nrows(),
            });
        }
        let n = self.num_layers();
        ws.deltas[n - 1].copy_from(d_output);
        for l in (0..n).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let o = self.layer_offset(l);
            {
                let (gw, gb) = grad[o..o + n_in * n_out + n_out].split_at_mut(n_in * n_out);
                let delta = &ws.deltas[l];
                let x = &ws.acts[l];
                // dW += delta x^T, with x^T a strided view of x.
                // dW += delta x^T: x (n_in x batch) read with swapped strides.
                gemm(
                    Gemm {
                        m: n_out,
                        k: batch,
                        n: n_in,
                        a: (delta.as_slice(), 1, n_out),
                        b: (x.as_slice(), n_in, 1),
                        beta: 1.0,
                    },
                    gw,
                )?;
                for col in delta.as_slice().chunks_exact(n_out) {
                    for (g, d) in gb.iter_mut().zip(col) {
                        *g += *d;
                    }
                }
            }
            if l > 0 {
                // delta_(l-1) = (W_l^T delta_l) .* act'(h_l): W_l (n_out x n_in) read transposed.
                let (lo, hi) = ws.deltas.split_at_mut(l);
                let target = &mut lo[l - 1];
                gemm(
                    Gemm {
                        m: n_in,
                        k: n_out,
                        n: batch,
                        a: (self.weights_slice(params, l), n_out, 1),
                        b: (hi[0].as_slice(), 1, n_out),
                        beta: 0.0,
                    },
                    target.as_mut_slice(),
                )?;
                let act = self.activation;
                for (d, h) in target.as_mut_slice().iter_mut().zip(ws.acts[l].as_slice()) {
                    *d *= act.derivative_from_output(*h);
                }
            } else if let Some(d) = d_input.as_deref_mut() {
                if d.shape() != (n_in, batch) {
                    d.resize_mut(n_in, batch, 0.0);
                }
                gemm(
                    Gemm {
                        m: n_in,
                        k: n_out,
                        n: batch,
                        a: (self.weights_slice(params, 0), n_out, 1),
                        b: (ws.deltas[0].as_slice(), 1, n_out),
                        beta: 0.0,
                    },
                    d.as_mut_slice(),
                )?;
            }
        }
        Ok(())
    }
}

/// A random `rows x cols` matrix with orthonormal rows or columns (whichever are fewer), from the QR
/// decomposition of a Gaussian matrix with the sign of `R`'s diagonal folded into `Q`.
fn orthogonal(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
    let tall = rows >= cols;
    let (r, c) = if tall { (rows, cols) } else { (cols, rows) };
    let g = DMatrix::from_fn(r, c, |_, _| standard_normal(rng));
    let qr = g.qr();
    let mut q = qr.q();
    let rr = qr.r();
    for j in 0..q.ncols() {
        if rr[(j, j)] < 0.0 {
            q.column_mut(j).neg_mut();
        }
    }
    if tall { q } else { q.transpose() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn orthogonal_init_is_orthogonal_with_gain() {
        let layout = MlpLayout::new(&[12, 64, 4], Activation::Tanh, 0).unwrap();
        let mut p = vec![1.0; layout.num_params()];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        layout.init_orthogonal(&mut p, 2.0, 0.01, &mut rng).unwrap();
        let w0 = layout.weights(&p, 0).into_owned(); // 64 x 12: orthonormal columns * 2
        let g = w0.transpose() * &w0;
        assert!((g - DMatrix::identity(12, 12) * 4.0).norm() < 1e-9);
        let w1 = layout.weights(&p, 1).into_owned(); // 4 x 64: orthonormal rows * 0.01
        let g = &w1 * w1.transpose();
        assert!((g - DMatrix::identity(4, 4) * 1e-4).norm() < 1e-12);
        assert!(layout.bias(&p, 0).iter().all(|&b| b == 0.0));
        assert!(layout.bias(&p, 1).iter().all(|&b| b == 0.0));
    }
}
