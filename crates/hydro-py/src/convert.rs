//! NumPy ↔ nalgebra conversions [A3.7].
//!
//! Inputs: any 1-D array-like whose NumPy dtype is boolean, integer or
//! floating (a list, a tuple, an `ndarray` of any of those) is converted to
//! float64; anything else (strings, objects, complex numbers) is a
//! `TypeError`, and a shape other than the expected one a `ValueError`
//! naming the argument. A float64 `ndarray`, and a list or tuple of Python
//! floats and ints, are read without a Python call.
//!
//! Outputs: new float64 arrays, C-order; matrices are copied element by
//! element, never handed across in nalgebra's column-major layout.

use hydro_sim::hydro_core::na::{SMatrix, SVector};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyFloat, PyInt, PyList, PyTuple};

use crate::error::{Error, Result};

/// Reads a 1-D array-like of `len` numbers.
///
/// # Errors
/// [`Error::NotNumeric`] if NumPy cannot see a numeric array in `obj`,
/// [`Error::Shape`] if its shape is not `(len,)`.
pub(crate) fn to_vec(obj: &Bound<'_, PyAny>, arg: &'static str, len: usize) -> Result<Vec<f64>> {
    if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        if a.len() != len {
            return Err(Error::Shape {
                arg,
                want: vec![len],
                got: vec![a.len()],
            });
        }
        return Ok(a.to_owned_array().to_vec());
    }
    // A sequence far longer than any argument is refused before NumPy
    // converts it element by element.
    if let Ok(n) = obj.len() {
        if n > hydro_sim::limits::MAX_ARRAY_LEN {
            return Err(Error::Shape {
                arg,
                want: vec![len],
                got: vec![n],
            });
        }
    }
    // A list or tuple of `len` Python floats and ints (bools included) is
    // read item by item without NumPy: through `numpy.asarray` it cost
    // ~10 µs per argument, 15× a float64 array. Anything else (another
    // length, nested sequences, strings, NumPy scalars, ints beyond f64)
    // takes the NumPy path below, which also words the errors.
    fn numbers<'py>(
        items: impl Iterator<Item = Bound<'py, PyAny>>,
        len: usize,
    ) -> Option<Vec<f64>> {
        let mut v = Vec::with_capacity(len);
        for x in items {
            if let Ok(f) = x.cast::<PyFloat>() {
                v.push(f.value());
            } else if x.is_instance_of::<PyInt>() {
                v.push(x.extract::<f64>().ok()?);
            } else {
                return None;
            }
        }
        Some(v)
    }
    let fast = if let Ok(l) = obj.cast::<PyList>() {
        (l.len() == len).then(|| numbers(l.iter(), len)).flatten()
    } else if let Ok(t) = obj.cast::<PyTuple>() {
        (t.len() == len).then(|| numbers(t.iter(), len)).flatten()
    } else {
        None
    };
    // (An int subclass's `__float__` may change the list: length again.)
    if let Some(v) = fast.filter(|v| v.len() == len) {
        return Ok(v);
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    let not_numeric = || Error::NotNumeric {
        arg,
        got: obj
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".into()),
    };
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|_| not_numeric())?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "b" | "i" | "u" | "f") {
        let dtype = arr.getattr("dtype")?.str()?.to_string();
        return Err(Error::NotNumeric {
            arg,
            got: format!("an array of dtype {dtype}"),
        });
    }
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    if shape.as_slice() != [len] {
        return Err(Error::Shape {
            arg,
            want: vec![len],
            got: shape,
        });
    }
    let arr = arr.call_method1("astype", ("float64",))?;
    let arr = arr.cast::<PyArray1<f64>>().map_err(PyErr::from)?;
    Ok(arr.to_owned_array().to_vec())
}

/// Reads a 1-D array-like of `N` numbers as a vector.
///
/// # Errors
/// As [`to_vec`].
pub(crate) fn to_vector<const N: usize>(
    obj: &Bound<'_, PyAny>,
    arg: &'static str,
) -> Result<SVector<f64, N>> {
    Ok(SVector::from_column_slice(&to_vec(obj, arg, N)?))
}

/// A finite scalar argument.
///
/// # Errors
/// [`Error::Value`] if `x` is NaN or infinite.
pub(crate) fn finite(x: f64, arg: &str) -> Result<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::Value(format!("{arg}: must be finite, got {x}")))
    }
}

/// A new (n,) float64 array.
pub(crate) fn array1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// A new (n, n) C-order float64 array of a matrix.
pub(crate) fn array2<'py, const N: usize>(
    py: Python<'py>,
    m: &SMatrix<f64, N, N>,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((N, N), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// A (rows, cols) C-order array that takes ownership of a row-major buffer
/// (no copy).
pub(crate) fn rows<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    cols: usize,
) -> Result<Bound<'py, PyArray2<f64>>> {
    let n_rows = data.len().checked_div(cols).unwrap_or(0);
    Array2::from_shape_vec((n_rows, cols), data)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| Error::Internal(format!("recording layout: {e}")))
}

/// Marks an array read-only (`arr.flags.writeable = False`).
pub(crate) fn read_only<'py>(arr: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let kwargs = pyo3::types::PyDict::new(arr.py());
    kwargs.set_item("write", false)?;
    arr.call_method("setflags", (), Some(&kwargs))?;
    Ok(arr)
}

/// One of the paper's controller names (`ppf-rise-nn`, `rise-nn`, `rise`):
/// what `hydro.Controller` and `hydro.Simulator` run.
///
/// # Errors
/// [`Error::UnknownVariant`] for any other name (its message says when the
/// name is a law on another plant).
pub(crate) fn variant(name: &str) -> Result<hydro_sim::hydro_core::Variant> {
    hydro_sim::hydro_core::Variant::from_name(name)
        .ok_or_else(|| Error::UnknownVariant(name.to_string()))
}

/// A law of the registry, `hydro_sim::laws::LAWS` (what `hydro.simulate`
/// runs by name).
///
/// # Errors
/// [`Error::UnknownController`] for any other name.
pub(crate) fn law(name: &str) -> Result<&'static hydro_sim::laws::Entry> {
    hydro_sim::laws::get(name).ok_or_else(|| Error::UnknownController(name.to_string()))
}
