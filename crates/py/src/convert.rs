//! Conversions between numpy arrays and the engine's types, and error mapping.

use nalgebra::{Matrix3, Vector3};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyType;

/// Raises one of the exception classes of `spherocyl.errors` (which subclass ValueError or
/// RuntimeError as well as SpherocylError).
pub fn raise(py: Python<'_>, class: &str, message: String) -> PyErr {
    match py
        .import("spherocyl.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|t| t.cast_into::<PyType>().map_err(PyErr::from))
    {
        Ok(t) => PyErr::from_type(t, message),
        Err(e) => e,
    }
}

/// A bad argument: `InvalidParameterError` (a ValueError).
pub fn invalid(py: Python<'_>, message: String) -> PyErr {
    raise(py, "InvalidParameterError", message)
}

/// An engine error: range and array errors are `InvalidParameterError` (ValueError), the rest
/// `SimulationError` (RuntimeError).
pub fn core_err(py: Python<'_>, e: spherocyl_core::Error) -> PyErr {
    if e.is_input_error() {
        invalid(py, e.to_string())
    } else {
        raise(py, "SimulationError", e.to_string())
    }
}

/// A run error: bad input (a configuration, a protocol the backend does not run) is
/// `InvalidParameterError`, the rest `SimulationError`.
pub fn run_err(py: Python<'_>, e: spherocyl_run::RunError) -> PyErr {
    if e.is_input_error() {
        invalid(py, e.to_string())
    } else {
        raise(py, "SimulationError", e.to_string())
    }
}

/// The backend named by `backend` and `precision`, or InvalidParameterError.
pub fn backend_of(py: Python<'_>, backend: &str, precision: &str) -> PyResult<spherocyl_run::Backend> {
    spherocyl_run::Backend::parse(backend, precision).map_err(|e| invalid(py, e.to_string()))
}

/// A whole number given as any Python integer (numpy integers included), in `min..=max`, or
/// `default` when not given; anything else (a negative or too large number, a float, a bool)
/// is an InvalidParameterError naming `name` and the range, not a bare OverflowError.
pub fn count(
    py: Python<'_>,
    v: Option<&Bound<'_, PyAny>>,
    name: &str,
    default: Option<u64>,
    min: u64,
    max: u64,
) -> PyResult<Option<u64>> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(default);
    };
    let refuse = || invalid(py, format!("`{name}` = {}: allowed: an integer {min} to {max}", v.repr().map_or("?".into(), |r| r.to_string())));
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(refuse());
    }
    let i = py
        .import("operator")?
        .call_method1("index", (v,))
        .map_err(|_| refuse())?;
    if i.lt(min)? || i.gt(max)? {
        return Err(refuse());
    }
    Ok(Some(i.extract::<u64>().map_err(|_| refuse())?))
}

/// `obj` as a numpy array of real numbers, refusing what a float conversion would silently
/// change: complex numbers (the imaginary part dropped), dates and times, objects, strings,
/// and masked arrays with masked entries (the mask dropped).
fn real_array<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>, name: &str, shape: &str) -> PyResult<Bound<'py, PyAny>> {
    let np = py.import("numpy")?;
    let ma = np.getattr("ma")?;
    if ma.call_method1("isMaskedArray", (obj,))?.is_truthy()?
        && ma.call_method1("getmaskarray", (obj,))?.call_method0("any")?.is_truthy()?
    {
        return Err(invalid(py, format!("`{name}` has masked entries: fill or drop them first")));
    }
    let arr = np.call_method1("asarray", (obj,)).map_err(|e| {
        invalid(py, format!("`{name}` must be a numeric array of shape {shape}: {e}"))
    })?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "b" | "i" | "u" | "f") {
        let dtype = arr.getattr("dtype")?.str()?.to_string();
        return Err(invalid(
            py,
            format!("`{name}` must hold real numbers (bool, integer or float), got dtype {dtype}"),
        ));
    }
    arr.call_method1("astype", ("float64",)).map_err(|e| invalid(py, format!("`{name}`: {e}")))
}

/// A float64 array of shape `(n, cols)` from any array-like (lists, float32 arrays and other
/// real dtypes are converted by numpy; anything else is refused naming the argument).
pub fn rows<const C: usize>(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<Vec<[f64; C]>> {
    let arr = real_array(py, obj, name, &format!("(N, {C})"))?;
    let a: PyReadonlyArrayDyn<'_, f64> = arr
        .extract()
        .map_err(|e| invalid(py, format!("`{name}`: {e}")))?;
    let v = a.as_array();
    if v.ndim() != 2 || v.shape()[1] != C {
        return Err(invalid(
            py,
            format!("`{name}` must have shape (N, {C}), got {:?}", v.shape()),
        ));
    }
    let mut out = Vec::with_capacity(v.shape()[0]);
    for r in v.outer_iter() {
        let mut row = [0.0; C];
        for (k, x) in r.iter().enumerate() {
            row[k] = *x;
        }
        out.push(row);
    }
    Ok(out)
}

/// A float64 vector from any array-like of shape `(n,)`.
pub fn vector(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let arr = real_array(py, obj, name, "(N,)")?;
    let a: PyReadonlyArrayDyn<'_, f64> = arr
        .extract()
        .map_err(|e| invalid(py, format!("`{name}`: {e}")))?;
    let v = a.as_array();
    if v.ndim() != 1 {
        return Err(invalid(
            py,
            format!("`{name}` must have shape (N,), got {:?}", v.shape()),
        ));
    }
    Ok(v.iter().copied().collect())
}

/// Unit axes from an `(N, 3)` array-like with at least one row (normalised; zero rows
/// refused): what an order parameter needs.
pub fn some_axes(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Vector3<f64>>> {
    let u = axes(py, obj, name)?;
    if u.is_empty() {
        return Err(invalid(py, format!("`{name}` holds no axis: allowed: at least one")));
    }
    Ok(u)
}

/// Unit axes from an `(N, 3)` array-like (normalised; zero rows refused).
pub fn axes(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Vector3<f64>>> {
    rows::<3>(py, obj, name)?
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            let u = Vector3::from(r);
            let n = u.norm();
            if n.is_finite() && n > 0.0 {
                Ok(u / n)
            } else {
                Err(invalid(
                    py,
                    format!("`{name}` row {i} is not a finite non-zero vector"),
                ))
            }
        })
        .collect()
}

/// `(n, 3)` array of vectors.
pub fn vec3_array<'py>(py: Python<'py>, v: &[Vector3<f64>]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v.iter().flat_map(|x| [x.x, x.y, x.z]).collect();
    Array2::from_shape_vec((v.len(), 3), flat)
        .expect("n x 3")
        .into_pyarray(py)
}

/// `(n, k)` array from rows.
pub fn rows_array<'py, const K: usize>(
    py: Python<'py>,
    v: &[[f64; K]],
) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v.iter().flatten().copied().collect();
    Array2::from_shape_vec((v.len(), K), flat)
        .expect("n x k")
        .into_pyarray(py)
}

/// 1-D array.
pub fn array1<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>) -> Bound<'py, PyArray1<T>> {
    Array1::from_vec(v).into_pyarray(py)
}

/// `(3, 3)` array.
pub fn matrix<'py>(py: Python<'py>, m: &Matrix3<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((3, 3), |(r, c)| m[(r, c)]).into_pyarray(py)
}

/// `(n, 3, 3)` array from row-major 3x3 blocks.
pub fn tensors<'py>(py: Python<'py>, v: &[[f64; 9]]) -> Bound<'py, PyArray3<f64>> {
    let flat: Vec<f64> = v.iter().flatten().copied().collect();
    Array3::from_shape_vec((v.len(), 3, 3), flat)
        .expect("n x 3 x 3")
        .into_pyarray(py)
}
