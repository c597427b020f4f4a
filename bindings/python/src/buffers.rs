//! Reading actions from and writing observations into Python buffers (numpy arrays) without
//! allocating: the buffer protocol gives the array's memory, which is copied (memcpy) into or
//! from the Rust env's fixed-size arrays.

use crate::error::{BindingError, Result};
use pyo3::buffer::PyBuffer;
use pyo3::prelude::*;

/// A C-contiguous `float64` buffer of exactly `len` elements.
///
/// # Errors
/// [`BindingError::Argument`] naming `field` for another dtype, layout or length.
pub fn f64_buffer(
    obj: &Bound<'_, PyAny>,
    field: &'static str,
    len: usize,
) -> Result<PyBuffer<f64>> {
    let buf = PyBuffer::<f64>::get(obj).map_err(|e| BindingError::Argument {
        field,
        value: e.to_string(),
        expected: "a float64 numpy array".into(),
    })?;
    if !buf.is_c_contiguous() || buf.item_count() != len {
        return Err(BindingError::Argument {
            field,
            value: format!("shape {:?}", buf.shape()),
            expected: format!("a C-contiguous float64 array of {len} elements"),
        });
    }
    Ok(buf)
}

/// Copies the float64 array `obj` (C-contiguous, `out.len()` elements) into `out`.
///
/// # Errors
/// As [`f64_buffer`].
pub fn read(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    field: &'static str,
    out: &mut [f64],
) -> Result<()> {
    let buf = f64_buffer(obj, field, out.len())?;
    buf.copy_to_slice(py, out)
        .map_err(|e| BindingError::Argument {
            field,
            value: e.to_string(),
            expected: "a readable float64 array".into(),
        })
}

/// Copies `values` into the whole of the writable float64 buffer `buf`.
///
/// # Errors
/// [`BindingError::Argument`] naming `field` for a read-only buffer or another length.
pub fn write(
    py: Python<'_>,
    buf: &PyBuffer<f64>,
    field: &'static str,
    values: &[f64],
) -> Result<()> {
    buf.copy_from_slice(py, values)
        .map_err(|e| BindingError::Argument {
            field,
            value: e.to_string(),
            expected: format!("a writable float64 array of {} elements", values.len()),
        })
}
