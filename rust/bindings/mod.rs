//! Python bindings (`ec2c_gym._core`), a thin layer over the pure-Rust core.
//!
//! All conversions of [`Error`] to Python exceptions happen in `impl From<Error> for PyErr`
//! here; the shared input/output helpers live here too. The classes and functions are in
//! [`arm`] (kinematics, the per-step stack, pose helpers), [`batch`] (the stack over N
//! environments) and [`chunking`] (chunk executor and
//! latency model), each with a `register` function called by the module initialiser.

mod arm;
mod batch;
mod chunking;
mod tasks;

use crate::error::Error;
use numpy::{PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;

create_exception!(
    ec2c_gym._core,
    CoreError,
    PyValueError,
    "Base class of the errors raised by ec2c_gym._core (a ValueError)."
);
create_exception!(
    ec2c_gym._core,
    ShapeError,
    CoreError,
    "An input has the wrong number of values or the wrong shape."
);
create_exception!(
    ec2c_gym._core,
    NonFiniteError,
    CoreError,
    "An input contains NaN or an infinity."
);

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        let msg = e.to_string();
        match e {
            Error::Shape { .. } => ShapeError::new_err(msg),
            Error::NonFinite { .. } => NonFiniteError::new_err(msg),
            Error::InvalidArgument(_) | Error::InvalidState(_) => CoreError::new_err(msg),
        }
    }
}

/// A float64 view of an array-like input: borrowed when it already is a contiguous float64
/// ndarray, copied otherwise.
struct F64Input<'py> {
    arr: PyReadonlyArrayDyn<'py, f64>,
    owned: Option<Vec<f64>>,
}

impl<'py> F64Input<'py> {
    fn new(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Self> {
        let arr: Bound<'py, PyArrayDyn<f64>> = match obj.cast::<PyArrayDyn<f64>>() {
            Ok(a) => a.clone(),
            Err(_) => {
                let py = obj.py();
                let np = py.import(intern!(py, "numpy"))?;
                let kwargs = PyDict::new(py);
                kwargs.set_item(intern!(py, "dtype"), intern!(py, "float64"))?;
                let converted = np
                    .getattr(intern!(py, "asarray"))?
                    .call((obj,), Some(&kwargs))
                    .map_err(|e| {
                        let msg = format!("{what}: cannot convert to a float64 array: {e}");
                        pyo3::exceptions::PyTypeError::new_err(msg)
                    })?;
                converted.cast_into::<PyArrayDyn<f64>>()?
            }
        };
        let arr = arr
            .try_readonly()
            .map_err(|e| CoreError::new_err(format!("{what}: {e}")))?;
        let owned = if arr.as_slice().is_ok() {
            None
        } else {
            Some(arr.as_array().iter().copied().collect())
        };
        Ok(F64Input { arr, owned })
    }

    fn shape(&self) -> &[usize] {
        self.arr.shape()
    }

    fn values(&self) -> &[f64] {
        match &self.owned {
            Some(v) => v,
            None => self.arr.as_slice().unwrap_or(&[]),
        }
    }

    /// Values of a 1-D input (length checked by the core).
    fn vector(&self, what: &str) -> PyResult<&[f64]> {
        if self.shape().len() != 1 {
            return Err(Error::shape(
                what,
                "a 1-D array",
                format!("shape {}", fmt_shape(self.shape())),
            )
            .into());
        }
        Ok(self.values())
    }
}

fn fmt_shape(s: &[usize]) -> String {
    match s {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            s.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Reads an input of exactly one of the `allowed` shapes, flattened row-major.
fn read_shaped(obj: &Bound<'_, PyAny>, what: &str, allowed: &[&[usize]]) -> PyResult<Vec<f64>> {
    let inp = F64Input::new(obj, what)?;
    if allowed.iter().any(|s| *s == inp.shape()) {
        Ok(inp.values().to_vec())
    } else {
        let expected = allowed
            .iter()
            .map(|s| format!("shape {}", fmt_shape(s)))
            .collect::<Vec<_>>()
            .join(" or ");
        Err(Error::shape(what, expected, format!("shape {}", fmt_shape(inp.shape()))).into())
    }
}

/// A fresh C-contiguous 2-D float64 array holding `data` (row-major `rows x cols`).
fn new_array2<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    data: &[f64],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let arr = PyArray2::<f64>::zeros(py, [rows, cols], false);
    // SAFETY: `arr` was just created here and is not visible to any other code yet.
    let slice = unsafe { arr.as_slice_mut() }.map_err(|e| CoreError::new_err(e.to_string()))?;
    if slice.len() != data.len() {
        return Err(CoreError::new_err("internal: array size mismatch"));
    }
    slice.copy_from_slice(data);
    Ok(arr)
}

fn non_negative(what: &str, v: i64) -> PyResult<usize> {
    usize::try_from(v)
        .map_err(|_| Error::invalid(format!("{what}: must be non-negative, got {v}")).into())
}

/// Rust core of ec2c_gym: ARX-R5 kinematics and damped-least-squares IK, 7-D pose mismatch,
/// observation histories (E / C / EC), the per-step task-space stack (ArmStack), the
/// action-chunk executor (ChunkExecutor) and the inference latency model (LatencyModel).
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("CoreError", py.get_type::<CoreError>())?;
    m.add("ShapeError", py.get_type::<ShapeError>())?;
    m.add("NonFiniteError", py.get_type::<NonFiniteError>())?;
    arm::register(m)?;
    batch::register(m)?;
    chunking::register(m)?;
    tasks::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
