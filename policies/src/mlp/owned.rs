//! A standalone MLP that owns its parameters (for the tests and the benches).

use super::layout::MlpLayout;
use super::workspace::MlpWorkspace;
use crate::config::Activation;
use crate::error::NetworkError;
use nalgebra::{DMatrix, DMatrixView};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A standalone MLP that owns its parameters: [`MlpLayout`] at offset 0 plus the parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Mlp {
    layout: MlpLayout,
    params: Vec<f64>,
}

impl Mlp {
    /// An orthogonally initialised MLP (hidden gain `sqrt(2)`, output gain 1) seeded by `seed`.
    ///
    /// # Errors
    /// [`NetworkError::Shape`] for fewer than two sizes or a zero width.
    pub(crate) fn new(
        sizes: &[usize],
        activation: Activation,
        seed: u64,
    ) -> Result<Mlp, NetworkError> {
        let layout = MlpLayout::new(sizes, activation, 0)?;
        let mut params = vec![0.0; layout.num_params()];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        layout.init_orthogonal(&mut params, std::f64::consts::SQRT_2, 1.0, &mut rng)?;
        Ok(Mlp { layout, params })
    }

    /// The layout.
    #[cfg(test)]
    pub(crate) fn layout(&self) -> &MlpLayout {
        &self.layout
    }

    /// The flat parameters.
    pub(crate) fn params(&self) -> &[f64] {
        &self.params
    }

    /// The flat parameters, mutably.
    pub(crate) fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    /// Output for a batch (one sample per column); allocates a workspace.
    ///
    /// # Errors
    /// [`NetworkError::InputShape`] if `input` does not have `input_dim` rows.
    #[cfg(test)]
    pub(crate) fn forward(&self, input: &DMatrix<f64>) -> Result<DMatrix<f64>, NetworkError> {
        let mut ws = MlpWorkspace::default();
        Ok(self
            .layout
            .forward(&self.params, &input.as_view(), &mut ws)?
            .clone())
    }

    /// Forward pass into a reusable workspace.
    ///
    /// # Errors
    /// [`NetworkError::InputShape`] if `input` does not have `input_dim` rows.
    pub(crate) fn forward_ws<'w>(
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
    pub(crate) fn backward_ws(
        &self,
        ws: &mut MlpWorkspace,
        d_output: &DMatrix<f64>,
        grad: &mut [f64],
    ) -> Result<(), NetworkError> {
        self.layout.backward(&self.params, ws, d_output, grad, None)
    }
}
