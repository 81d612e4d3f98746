//! Bindings of the infeasibility-certificate check (`fjms._core.CertificateGram`,
//! `check_infeasibility_certificate`, with a gram: of the projected z); the public face is
//! `fjms.lmi.certificate`. A arrives as one tuple of scipy's compressed arrays, `(shape, format,
//! indptr, indices, data)` (`format` "csc" or "csr", the index arrays int32 or int64), b and z as
//! float64 vectors (borrowed where contiguous).

use std::borrow::Cow;

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use crate::error::FjmsError;
use crate::verify::certificate::{
    check_certificate, check_projected, CertificateCheck, CertificateGram, Compressed, Cone, SparseA, ATZ_TOL,
    CONE_TOL,
};

/// scipy's index arrays: int32 (its default) or int64.
#[derive(FromPyObject)]
pub enum IndexArray<'py> {
    I32(PyReadonlyArray1<'py, i32>),
    I64(PyReadonlyArray1<'py, i64>),
}

fn index_vec(name: &str, a: &IndexArray<'_>) -> Result<Vec<usize>, FjmsError> {
    fn conv<T: Copy + Into<i64> + numpy::Element>(name: &str, a: &PyReadonlyArray1<'_, T>) -> Result<Vec<usize>, FjmsError> {
        let one = |(i, x): (usize, T)| {
            let x: i64 = x.into();
            usize::try_from(x).map_err(|_| FjmsError::param(format!("{name}[{i}]"), ">= 0", x as f64))
        };
        match a.as_slice() {
            Ok(s) => s.iter().copied().enumerate().map(one).collect(),
            Err(_) => a.as_array().iter().copied().enumerate().map(one).collect(),
        }
    }
    match a {
        IndexArray::I32(a) => conv(name, a),
        IndexArray::I64(a) => conv(name, a),
    }
}

/// The entries of a float64 vector, borrowed when contiguous.
fn floats<'a>(a: &'a PyReadonlyArray1<'_, f64>) -> Cow<'a, [f64]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().to_vec()),
    }
}

/// A as Python passes it: `(shape (m, n), format, indptr, indices, data)`.
type CompressedA<'py> = ((i64, i64), String, IndexArray<'py>, IndexArray<'py>, PyReadonlyArray1<'py, f64>);

/// The compressed arrays of A as a checked [`SparseA`] (errors name `A.shape`, `A.format`,
/// `A.indptr`, `A.indices`, `A.data`).
fn sparse<'a>(a: &'a CompressedA<'_>) -> Result<SparseA<'a>, FjmsError> {
    let (shape, format, indptr, indices, data) = a;
    let dim = |v: i64| usize::try_from(v).map_err(|_| FjmsError::param("A.shape", "(m, n) with m, n >= 0", v as f64));
    let (m, n) = (dim(shape.0)?, dim(shape.1)?);
    let major = match format.as_str() {
        "csc" => Compressed::Columns,
        "csr" => Compressed::Rows,
        _ => {
            return Err(FjmsError::Parameter {
                name: "A.format".into(),
                bound: "'csc' or 'csr'".into(),
                value: format!("{format:?}"),
            })
        }
    };
    SparseA::new((m, n), major, index_vec("A.indptr", indptr)?, index_vec("A.indices", indices)?, floats(data))
}

/// (passed, bz, atz, z_norm, min_eig, reason): the fields of `fjms.lmi.certificate.CertificateCheck`.
type CheckTuple = (bool, f64, f64, f64, f64, String);

fn tuple(c: CertificateCheck) -> CheckTuple {
    (c.passed, c.bz, c.atz, c.z_norm, c.min_eig, c.reason)
}

/// The projection onto the null space of Aᵀ of one A: the Cholesky factor of AᵀA (the pivoted QR
/// of A where that fails), with its own copy of A.
#[pyclass(name = "CertificateGram", module = "fjms._core", frozen)]
pub struct PyCertificateGram {
    inner: CertificateGram,
}

#[pymethods]
impl PyCertificateGram {
    /// `a`: A as `(shape (m, n), format "csc" | "csr", indptr, indices, data)`.
    #[new]
    fn new(py: Python<'_>, a: CompressedA<'_>) -> PyResult<Self> {
        let a = sparse(&a)?;
        Ok(PyCertificateGram { inner: py.detach(|| CertificateGram::new(a)) })
    }

    /// (m, n) of A.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        self.inner.shape()
    }

    /// The Cholesky factorisation of AᵀA succeeded (else the pivoted QR of A is used).
    #[getter]
    fn factored(&self) -> bool {
        self.inner.factored()
    }

    /// The rank of A the projection uses.
    #[getter]
    fn rank(&self) -> usize {
        self.inner.rank()
    }

    /// z (m,) projected onto the null space of Aᵀ (a new array).
    fn project<'py>(&self, py: Python<'py>, z: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let z = floats(&z);
        let inner = &self.inner;
        Ok(py.detach(|| inner.project(&z))?.into_pyarray(py))
    }
}

/// The check of `fjms.lmi.certificate.check_infeasibility_certificate` on A, b, z (m,) and
/// `cones` ((kind, size) in row order); of z projected by `gram` (a `CertificateGram` of this A)
/// where given.
#[pyfunction]
#[pyo3(signature = (a, b, z, cones, gram=None))]
pub fn check_infeasibility_certificate(
    py: Python<'_>,
    a: CompressedA<'_>,
    b: PyReadonlyArray1<'_, f64>,
    z: PyReadonlyArray1<'_, f64>,
    cones: Vec<(String, i64)>,
    gram: Option<PyRef<'_, PyCertificateGram>>,
) -> PyResult<CheckTuple> {
    let (a, cones) = (sparse(&a)?, Cone::from_names(&cones)?);
    let (b, z) = (floats(&b), floats(&z));
    let g = gram.as_ref().map(|g| &g.inner);
    Ok(tuple(py.detach(|| match g {
        None => check_certificate(&a, &b, &z, &cones),
        Some(g) => check_projected(g, &a, &b, &z, &cones),
    })?))
}

/// (ATZ_TOL, CONE_TOL) of the Rust check, for the Python side to assert they are its own.
#[pyfunction]
pub fn certificate_tolerances() -> (f64, f64) {
    (ATZ_TOL, CONE_TOL)
}
