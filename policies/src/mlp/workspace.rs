//! The scratch space of an MLP's passes.

use nalgebra::DMatrix;

/// Scratch space of an MLP's forward and backward passes (activations and deltas per layer). Reused
/// between calls; resized when the batch size changes.
#[derive(Debug, Clone, Default)]
pub(crate) struct MlpWorkspace {
    pub(super) batch: usize,
    pub(super) acts: Vec<DMatrix<f64>>,
    pub(super) deltas: Vec<DMatrix<f64>>,
}

impl MlpWorkspace {
    pub(super) fn prepare(&mut self, sizes: &[usize], batch: usize) {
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
}
