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
//! ```
//! use rat_policies::mlp::{Activation, Mlp};
//! use rat_policies::rat_core::nalgebra::DMatrix;
//! let mlp = Mlp::new(&[3, 8, 2], Activation::Tanh, 7).unwrap();
//! let x = DMatrix::from_column_slice(3, 2, &[0.1, 0.2, 0.3, -0.1, 0.0, 0.5]);
//! let y = mlp.forward(&x).unwrap();
//! assert_eq!(y.shape(), (2, 2));
//! ```

use crate::error::NetworkError;
use crate::rng::standard_normal;
use nalgebra::{DMatrix, DMatrixView, DVectorView};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Hidden-layer activation function (the output layer is always linear).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// `tanh(z)`, the SB3 default for PPO's `MlpPolicy`.
    Tanh,
    /// `max(z, 0)`.
    Relu,
}

impl Activation {
    /// `"tanh"` or `"relu"`.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Tanh => "tanh",
            Activation::Relu => "relu",
        }
    }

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

/// `tanh(x)` to within 4.5e-16 (absolute; two units in the last place near 1) of the C library, about twice as fast as the
/// C library's `tanh` and written so that the compiler can vectorise loops over it (no calls, no
/// branches but selects). `tanh(x) = (1 - e) / (1 + e)` with `e = exp(-2|x|)`; `exp` by Cody-Waite
/// reduction to `|r| <= ln 2 / 2` and a degree-12 Taylor polynomial (truncation error below
/// `1.7e-16`), `2^k` assembled from its bits. NaN propagates; `+-inf` give `+-1`. Pure IEEE
/// arithmetic, so results do not depend on the C library.
///
/// ```
/// let x = 0.3_f64;
/// assert!((rat_policies::mlp::tanh(x) - x.tanh()).abs() < 4.5e-16);
/// ```
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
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

/// The shape of an MLP and where its parameters start in a flat parameter slice.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MlpLayout {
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
    pub fn new(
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
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Output width.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Hidden activation.
    pub fn activation(&self) -> Activation {
        self.activation
    }

    /// Index of the first parameter in the flat slice.
    pub fn offset(&self) -> usize {
        self.offset
    }

    /// Number of layers with weights (`sizes.len() - 1`).
    pub fn num_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Number of parameters (weights and biases).
    pub fn num_params(&self) -> usize {
        self.sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// One past the last parameter in the flat slice.
    pub fn end(&self) -> usize {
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

    fn weights<'a>(&self, params: &'a [f64], l: usize) -> DMatrixView<'a, f64> {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l);
        DMatrixView::from_slice(&params[o..o + n_in * n_out], n_out, n_in)
    }

    fn weights_slice<'a>(&self, params: &'a [f64], l: usize) -> &'a [f64] {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l);
        &params[o..o + n_in * n_out]
    }

    fn bias<'a>(&self, params: &'a [f64], l: usize) -> DVectorView<'a, f64> {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l) + n_in * n_out;
        DVectorView::from_slice(&params[o..o + n_out], n_out)
    }

    /// The biases of the output layer in `params`, mutably (for initialising the output).
    ///
    /// # Errors
    /// [`NetworkError::ParamLength`] if `params` is too short.
    pub fn output_bias_mut<'a>(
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
    pub fn init_orthogonal(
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
    pub fn forward<'w>(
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
    pub fn backward(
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

/// Operands of `c = a b + beta c` with `a` `m x k`, `b` `k x n`, `c` `m x n` column-major; each
/// operand is `(data, row stride, column stride)` so transposes are read without copies.
struct Gemm<'a> {
    m: usize,
    k: usize,
    n: usize,
    a: (&'a [f64], usize, usize),
    b: (&'a [f64], usize, usize),
    beta: f64,
}

/// Checked call of `matrixmultiply::dgemm` (which handles any strides, unlike nalgebra's small-matrix
/// fallback): every element addressed must lie inside its slice.
fn gemm(g: Gemm<'_>, c: &mut [f64]) -> Result<(), NetworkError> {
    let extent = |rows: usize, cols: usize, rs: usize, cs: usize| {
        if rows == 0 || cols == 0 {
            0
        } else {
            (rows - 1) * rs + (cols - 1) * cs + 1
        }
    };
    let need = [
        (extent(g.m, g.k, g.a.1, g.a.2), g.a.0.len()),
        (extent(g.k, g.n, g.b.1, g.b.2), g.b.0.len()),
        (extent(g.m, g.n, 1, g.m), c.len()),
    ];
    for (expected, got) in need {
        if got < expected {
            return Err(NetworkError::ParamLength { expected, got });
        }
    }
    if g.m == 0 || g.n == 0 {
        return Ok(());
    }
    // SAFETY: the extents checked above keep every address matrixmultiply computes from the
    // dimensions and strides inside the three slices; `c` is borrowed mutably and does not alias
    // `a` or `b` (distinct borrows).
    unsafe {
        matrixmultiply::dgemm(
            g.m,
            g.k,
            g.n,
            1.0,
            g.a.0.as_ptr(),
            g.a.1 as isize,
            g.a.2 as isize,
            g.b.0.as_ptr(),
            g.b.1 as isize,
            g.b.2 as isize,
            g.beta,
            c.as_mut_ptr(),
            1,
            g.m as isize,
        );
    }
    Ok(())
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

/// Scratch space of an MLP's forward and backward passes (activations and deltas per layer). Reused
/// between calls; resized when the batch size changes.
#[derive(Debug, Clone, Default)]
pub struct MlpWorkspace {
    batch: usize,
    acts: Vec<DMatrix<f64>>,
    deltas: Vec<DMatrix<f64>>,
}

impl MlpWorkspace {
    /// An empty workspace (allocates on first use).
    pub fn new() -> Self {
        Self::default()
    }

    fn prepare(&mut self, sizes: &[usize], batch: usize) {
        let fits = self.batch == batch
            && self.acts.len() == sizes.len()
            && self.acts.iter().zip(sizes).all(|(a, &s)| a.nrows() == s);
        if !fits {
            self.batch = batch;
            self.acts = sizes.iter().map(|&s| DMatrix::zeros(s, batch)).collect();
            self.deltas = sizes[1..]
                .iter()
                .map(|&s| DMatrix::zeros(s, batch))
                .collect();
        }
    }

    /// The output of the last forward pass.
    pub fn output(&self) -> Option<&DMatrix<f64>> {
        self.acts.last()
    }
}

/// A standalone MLP that owns its parameters: [`MlpLayout`] at offset 0 plus the parameter vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    layout: MlpLayout,
    params: Vec<f64>,
}

impl Mlp {
    /// An orthogonally initialised MLP (hidden gain `sqrt(2)`, output gain 1) seeded by `seed`.
    ///
    /// # Errors
    /// [`NetworkError::Shape`] for fewer than two sizes or a zero width.
    pub fn new(sizes: &[usize], activation: Activation, seed: u64) -> Result<Mlp, NetworkError> {
        let layout = MlpLayout::new(sizes, activation, 0)?;
        let mut params = vec![0.0; layout.num_params()];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        layout.init_orthogonal(&mut params, std::f64::consts::SQRT_2, 1.0, &mut rng)?;
        Ok(Mlp { layout, params })
    }

    /// The layout.
    pub fn layout(&self) -> &MlpLayout {
        &self.layout
    }

    /// The flat parameters.
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// The flat parameters, mutably.
    pub fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    /// Output for a batch (one sample per column); allocates a workspace.
    ///
    /// # Errors
    /// [`NetworkError::InputShape`] if `input` does not have `input_dim` rows.
    pub fn forward(&self, input: &DMatrix<f64>) -> Result<DMatrix<f64>, NetworkError> {
        let mut ws = MlpWorkspace::new();
        Ok(self
            .layout
            .forward(&self.params, &input.as_view(), &mut ws)?
            .clone())
    }

    /// Forward pass into a reusable workspace.
    ///
    /// # Errors
    /// [`NetworkError::InputShape`] if `input` does not have `input_dim` rows.
    pub fn forward_ws<'w>(
        &self,
        input: &DMatrixView<'_, f64>,
        ws: &'w mut MlpWorkspace,
    ) -> Result<&'w DMatrix<f64>, NetworkError> {
        self.layout.forward(&self.params, input, ws)
    }

    /// Backward pass after [`forward_ws`](Self::forward_ws); adds the gradient into `grad`.
    ///
    /// # Errors
    /// As [`MlpLayout::backward`].
    pub fn backward_ws(
        &self,
        ws: &mut MlpWorkspace,
        d_output: &DMatrix<f64>,
        grad: &mut [f64],
    ) -> Result<(), NetworkError> {
        self.layout.backward(&self.params, ws, d_output, grad, None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let mut ws = MlpWorkspace::new();
        let y = mlp.forward_ws(&x.as_view(), &mut ws).unwrap().clone();
        let d_out = &y - &target;
        let mut grad = vec![0.0; n];
        let mut d_in = DMatrix::zeros(5, 4);
        mlp.layout
            .backward(&mlp.params, &mut ws, &d_out, &mut grad, Some(&mut d_in))
            .unwrap();
        let h = 1e-6;
        for (i, &g) in grad.iter().enumerate() {
            let orig = mlp.params[i];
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
        let mut ws = MlpWorkspace::new();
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
