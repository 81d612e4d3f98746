//! Python bindings (`fjms._core`), compiled only with the `python` feature.
//!
//! Thin wrappers: arrays are read through numpy views (any strides), shapes are checked here
//! and reported as `fjms.errors.ShapeError`, heavy calls release the GIL (`py.detach`). Every
//! [`FjmsError`] becomes the matching `fjms.errors` class in one place: `From<FjmsError> for PyErr`.

use std::borrow::Cow;

mod certificate;
mod conic;
mod verify;

use nalgebra::{DMatrix, SMatrix, SVector};
use numpy::{IntoPyArray, PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyType;

use crate::batch::{self, Cases, Policy};
use crate::discretize;
use crate::error::FjmsError;
use crate::integrate::Rk4;
use crate::params::Params;
use crate::plant::Plant;
use crate::types::{Gain, Input, InputMatrix, State, Stiffness, NU, NX};

impl From<FjmsError> for PyErr {
    fn from(err: FjmsError) -> PyErr {
        let class = match err {
            FjmsError::Parameter { .. } => "ParameterError",
            FjmsError::Shape { .. } => "ShapeError",
        };
        let msg = err.to_string();
        Python::attach(|py| {
            let cls = py.import("fjms.errors").and_then(|m| m.getattr(class));
            match cls.and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from)) {
                Ok(cls) => PyErr::from_type(cls, msg),
                Err(_) => PyRuntimeError::new_err(format!("{class}: {msg} (fjms.errors could not be imported)")),
            }
        })
    }
}

type Arr<'py> = PyReadonlyArrayDyn<'py, f64>;

fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

fn check_shape(name: &str, a: &Arr<'_>, expected: &[Option<usize>], spec: &str) -> Result<(), FjmsError> {
    let shape = a.shape();
    let ok = shape.len() == expected.len() && shape.iter().zip(expected).all(|(s, e)| e.is_none_or(|e| e == *s));
    if ok {
        Ok(())
    } else {
        Err(FjmsError::shape(name, spec, shape_str(shape)))
    }
}

fn vector<const N: usize>(name: &str, a: &Arr<'_>) -> Result<SVector<f64, N>, FjmsError> {
    check_shape(name, a, &[Some(N)], &format!("({N},)"))?;
    Ok(SVector::from_iterator(a.as_array().iter().copied()))
}

fn matrix<const R: usize, const C: usize>(name: &str, a: &Arr<'_>) -> Result<SMatrix<f64, R, C>, FjmsError> {
    check_shape(name, a, &[Some(R), Some(C)], &format!("({R}, {C})"))?;
    Ok(SMatrix::from_row_iterator(a.as_array().iter().copied()))
}

fn dmatrix(name: &str, a: &Arr<'_>) -> Result<DMatrix<f64>, FjmsError> {
    check_shape(name, a, &[None, None], "(n, m)")?;
    let s = a.shape();
    Ok(DMatrix::from_row_iterator(s[0], s[1], a.as_array().iter().copied()))
}

/// Row-major buffer of an array, borrowed when C-contiguous, copied otherwise.
fn flat<'a>(a: &'a Arr<'_>) -> Cow<'a, [f64]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

fn to_py_matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let data: Vec<f64> = m.transpose().as_slice().to_vec(); // row-major
    PyArray1::from_vec(py, data).reshape(vec![m.nrows(), m.ncols()])
}

fn state_to_py<'py>(py: Python<'py>, x: &State) -> Bound<'py, PyArray1<f64>> {
    x.as_slice().to_vec().into_pyarray(py)
}

fn usize_arg(name: &str, v: i64, bound: &str) -> Result<usize, FjmsError> {
    usize::try_from(v).map_err(|_| FjmsError::param(name, bound, v as f64))
}

/// Validated parameters (paper Table 2), the Rust side of `fjms.Params`.
#[pyclass(name = "Params", module = "fjms._core", frozen)]
pub struct PyParams {
    pub inner: Params,
}

#[pymethods]
impl PyParams {
    #[new]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    #[pyo3(signature = (*, L1=0.5, L2=0.5, Lc1=0.25, Lc2=0.25, m1=20.0, m2=10.0, I1=5.6, I2=2.8, J1=6.183, J2=0.858, k1=1000.0, k2=1000.0, g=9.81))]
    fn new(
        L1: f64,
        L2: f64,
        Lc1: f64,
        Lc2: f64,
        m1: f64,
        m2: f64,
        I1: f64,
        I2: f64,
        J1: f64,
        J2: f64,
        k1: f64,
        k2: f64,
        g: f64,
    ) -> PyResult<Self> {
        Ok(PyParams { inner: Params::new(L1, L2, Lc1, Lc2, m1, m2, I1, I2, J1, J2, k1, k2, g)? })
    }

    /// (α1, …, α5) of eq. (4).
    fn alphas(&self) -> (f64, f64, f64, f64, f64) {
        let a = self.inner.alphas();
        (a[0], a[1], a[2], a[3], a[4])
    }

    fn __repr__(&self) -> String {
        format!("{:?}", self.inner)
    }
}

fn plant_of(params: &PyParams) -> Result<Plant, FjmsError> {
    Plant::new(&params.inner)
}

/// ẋ = f(x, u; k) + Bω ω (eq. 3–4).
#[pyfunction]
fn dynamics<'py>(
    py: Python<'py>,
    x: Arr<'py>,
    u: Arr<'py>,
    w: Arr<'py>,
    params: PyRef<'py, PyParams>,
    k: Arr<'py>,
    bw: Arr<'py>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let plant = plant_of(&params)?;
    let xdot = plant.dynamics(
        &vector::<NX>("x", &x)?,
        &vector::<NU>("u", &u)?,
        &vector::<NU>("w", &w)?,
        &vector::<NU>("k", &k)?,
        &matrix::<NX, NU>("Bw", &bw)?,
    )?;
    Ok(state_to_py(py, &xdot))
}

/// One sample of RK4 with `substeps` steps, u and ω held.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn rk4_step<'py>(
    py: Python<'py>,
    x: Arr<'py>,
    u: Arr<'py>,
    w: Arr<'py>,
    params: PyRef<'py, PyParams>,
    k: Arr<'py>,
    bw: Arr<'py>,
    ts: f64,
    substeps: i64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let plant = plant_of(&params)?;
    let rk4 = Rk4::new(ts, usize_arg("substeps", substeps, ">= 1")?)?;
    let (x, u, w): (State, Input, Input) = (vector("x", &x)?, vector("u", &u)?, vector("w", &w)?);
    let (k, bw): (Stiffness, InputMatrix) = (vector("k", &k)?, matrix("Bw", &bw)?);
    let next = rk4.sample(&plant, &x, &u, &w, &k, &bw)?;
    Ok(state_to_py(py, &next))
}

type BatchArrays<'py> = (Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArray1<i64>>);

#[allow(clippy::too_many_arguments)]
fn run_batch<'py>(
    py: Python<'py>,
    policy_u: Option<&Arr<'py>>,
    gain: Option<Gain>,
    x0: &Arr<'py>,
    w_seq: &Arr<'py>,
    k_seq: &Arr<'py>,
    params: &PyParams,
    bw: &Arr<'py>,
    ts: f64,
    substeps: i64,
    threads: Option<i64>,
) -> PyResult<BatchArrays<'py>> {
    let plant = plant_of(params)?;
    let rk4 = Rk4::new(ts, usize_arg("substeps", substeps, ">= 1")?)?;
    let bw: InputMatrix = matrix("Bw", bw)?;
    check_shape("x0", x0, &[None, Some(NX)], "(B, 8)")?;
    let (b, s) = (x0.shape()[0], w_seq.shape().get(1).copied().unwrap_or(0));
    let seq_spec = format!("(B, S, 2) with B = {b}");
    check_shape("w_seq", w_seq, &[Some(b), None, Some(NU)], &seq_spec)?;
    let seq_spec = format!("(B, S, 2) with B = {b}, S = {s}");
    check_shape("k_seq", k_seq, &[Some(b), Some(s), Some(NU)], &seq_spec)?;
    if let Some(u) = policy_u {
        check_shape("u_seq", u, &[Some(b), Some(s), Some(NU)], &seq_spec)?;
    }
    let threads = match threads {
        None => None,
        Some(t) => Some(usize_arg("threads", t, ">= 1")?),
    };
    let (x0, w, k) = (flat(x0), flat(w_seq), flat(k_seq));
    let u = policy_u.map(flat);
    let policy = match (&u, gain) {
        (Some(u), _) => Policy::OpenLoop(u),
        (None, Some(g)) => Policy::FixedGain(g),
        (None, None) => return Err(PyRuntimeError::new_err("internal: no input policy")),
    };
    let cases = Cases { n_cases: b, n_steps: s, x0: &x0, w: &w, k: &k };
    let out = py.detach(|| batch::run(&plant, &rk4, &bw, &cases, &policy, threads))?;
    let states = PyArray1::from_vec(py, out.states).reshape(vec![b, s + 1, NX])?;
    let inputs = PyArray1::from_vec(py, out.inputs).reshape(vec![b, s, NU])?;
    Ok((states, inputs, out.diverged_at.into_pyarray(py)))
}

/// Open-loop batch: returns (states (B, S+1, 8), inputs (B, S, 2), diverged_at (B,)).
#[pyfunction]
#[pyo3(signature = (x0, u_seq, w_seq, k_seq, params, bw, ts, substeps, threads=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    x0: Arr<'py>,
    u_seq: Arr<'py>,
    w_seq: Arr<'py>,
    k_seq: Arr<'py>,
    params: PyRef<'py, PyParams>,
    bw: Arr<'py>,
    ts: f64,
    substeps: i64,
    threads: Option<i64>,
) -> PyResult<BatchArrays<'py>> {
    run_batch(py, Some(&u_seq), None, &x0, &w_seq, &k_seq, &params, &bw, ts, substeps, threads)
}

/// Fixed-gain closed-loop batch u(k) = K x(k): returns (states, inputs, diverged_at).
#[pyfunction]
#[pyo3(signature = (gain, x0, w_seq, k_seq, params, bw, ts, substeps, threads=None))]
#[allow(clippy::too_many_arguments)]
fn simulate_fixed_gain<'py>(
    py: Python<'py>,
    gain: Arr<'py>,
    x0: Arr<'py>,
    w_seq: Arr<'py>,
    k_seq: Arr<'py>,
    params: PyRef<'py, PyParams>,
    bw: Arr<'py>,
    ts: f64,
    substeps: i64,
    threads: Option<i64>,
) -> PyResult<BatchArrays<'py>> {
    let gain: Gain = matrix("K", &gain)?;
    run_batch(py, None, Some(gain), &x0, &w_seq, &k_seq, &params, &bw, ts, substeps, threads)
}

/// Matrix exponential (scaling and squaring, Padé).
#[pyfunction]
fn expm<'py>(py: Python<'py>, m: Arr<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let m = dmatrix("M", &m)?;
    let e = py.detach(|| discretize::expm(&m))?;
    to_py_matrix(py, &e)
}

type Pair<'py> = (Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>);

/// ZOH through the augmented exponential: (Ad, Bd).
#[pyfunction]
fn zoh<'py>(py: Python<'py>, a: Arr<'py>, b: Arr<'py>, ts: f64) -> PyResult<Pair<'py>> {
    let (a, b) = (dmatrix("A", &a)?, dmatrix("B", &b)?);
    let (ad, bd) = py.detach(|| discretize::zoh(&a, &b, ts))?;
    Ok((to_py_matrix(py, &ad)?, to_py_matrix(py, &bd)?))
}

/// The paper's A⁻¹(e^{A Ts} − I) B form: (Ad, Bd).
#[pyfunction]
fn paper_zoh<'py>(py: Python<'py>, a: Arr<'py>, b: Arr<'py>, ts: f64) -> PyResult<Pair<'py>> {
    let (a, b) = (dmatrix("A", &a)?, dmatrix("B", &b)?);
    let (ad, bd) = py.detach(|| discretize::paper_zoh(&a, &b, ts))?;
    Ok((to_py_matrix(py, &ad)?, to_py_matrix(py, &bd)?))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParams>()?;
    m.add_class::<conic::PyConicSolver>()?;
    m.add_class::<verify::PyLmiVerifier>()?;
    m.add_function(wrap_pyfunction!(verify::verify_tolerances, m)?)?;
    m.add_class::<certificate::PyCertificateGram>()?;
    m.add_function(wrap_pyfunction!(certificate::check_infeasibility_certificate, m)?)?;
    m.add_function(wrap_pyfunction!(certificate::certificate_tolerances, m)?)?;
    m.add_function(wrap_pyfunction!(conic::conic_default_settings, m)?)?;
    m.add_function(wrap_pyfunction!(conic::conic_check_settings, m)?)?;
    m.add_function(wrap_pyfunction!(dynamics, m)?)?;
    m.add_function(wrap_pyfunction!(rk4_step, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_fixed_gain, m)?)?;
    m.add_function(wrap_pyfunction!(expm, m)?)?;
    m.add_function(wrap_pyfunction!(zoh, m)?)?;
    m.add_function(wrap_pyfunction!(paper_zoh, m)?)?;
    m.add("MAX_THREADS", batch::MAX_THREADS)?;
    m.add("MAX_SUBSTEPS", crate::integrate::MAX_SUBSTEPS)?;
    m.add("PAPER_ZOH_MIN_RCOND", discretize::PAPER_ZOH_MIN_RCOND)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
