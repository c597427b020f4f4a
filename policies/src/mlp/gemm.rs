//! The products of backpropagation: `matrixmultiply::dgemm` on strided operands, bounds-checked.

use crate::error::NetworkError;

/// Operands of `c = a b + beta c` with `a` `m x k`, `b` `k x n`, `c` `m x n` column-major; each
/// operand is `(data, row stride, column stride)` so transposes are read without copies.
pub(super) struct Gemm<'a> {
    pub(super) m: usize,
    pub(super) k: usize,
    pub(super) n: usize,
    pub(super) a: (&'a [f64], usize, usize),
    pub(super) b: (&'a [f64], usize, usize),
    pub(super) beta: f64,
}

/// Checked call of `matrixmultiply::dgemm` (which handles any strides, unlike nalgebra's small-matrix
/// fallback): every element addressed must lie inside its slice.
pub(super) fn gemm(g: Gemm<'_>, c: &mut [f64]) -> Result<(), NetworkError> {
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
