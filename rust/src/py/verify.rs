//! Bindings of the verification (`fjms._core.LmiVerifier`); the public face is `fjms.lmi.verify`.

use nalgebra::{DMatrix, DVector};
use numpy::{PyArray1, PyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::{shape_str, to_py_matrix, Arr};
use crate::error::FjmsError;
use crate::verify::{Candidate, Dims, Mats, Problem, StepData, Verifier, MIN_EIG_REL_TOL, SCHUR_TOL};

/// `a` as an (r, c) matrix; the error names `name` and the shape the model asks for.
fn mat(name: &str, a: &Arr<'_>, r: usize, c: usize) -> Result<DMatrix<f64>, FjmsError> {
    if a.shape() != [r, c] {
        return Err(FjmsError::shape(name, format!("({r}, {c})"), shape_str(a.shape())));
    }
    Ok(DMatrix::from_row_iterator(r, c, a.as_array().iter().copied()))
}

/// `a` as a vector of `n` entries.
fn vec_of(name: &str, a: &Arr<'_>, n: usize) -> Result<DVector<f64>, FjmsError> {
    if a.shape() != [n] {
        return Err(FjmsError::shape(name, format!("({n},)"), shape_str(a.shape())));
    }
    Ok(DVector::from_iterator(n, a.as_array().iter().copied()))
}

/// A 2-D array of any shape (the model's matrices: their shapes are checked together in Rust).
fn any_mat(name: &str, a: &Arr<'_>) -> Result<DMatrix<f64>, FjmsError> {
    match a.shape() {
        [r, c] => Ok(DMatrix::from_row_iterator(*r, *c, a.as_array().iter().copied())),
        s => Err(FjmsError::shape(name, "(rows, cols)", shape_str(s))),
    }
}

fn stack(name: &str, a: &Arr<'_>, r: usize, c: usize) -> Result<Vec<DMatrix<f64>>, FjmsError> {
    let s = a.shape();
    if s.len() != 3 || s[1] != r || s[2] != c {
        return Err(FjmsError::shape(name, format!("(P, {r}, {c})"), shape_str(s)));
    }
    let v = a.as_array();
    Ok((0..s[0]).map(|p| DMatrix::from_fn(r, c, |i, j| v[[p, i, j]])).collect())
}

const NAMES: [&str; 12] = ["Ad", "Bud", "Bwd", "E1d", "F1d", "F2d", "C2d", "D2d", "D2wd", "E2d", "Cinfd", "Dinfd"];

/// The checks of `fjms.lmi.verify` for one discrete LFT model (its twelve matrices and the
/// exact-ZOH closed-loop data on the δ grid), block sizes read from the matrices.
#[pyclass(name = "LmiVerifier", module = "fjms._core", frozen)]
pub struct PyLmiVerifier {
    inner: Verifier,
}

type Args<'py> = (Option<Arr<'py>>, Option<f64>, Option<Arr<'py>>, Option<f64>, Option<f64>, Option<f64>);

impl PyLmiVerifier {
    #[allow(clippy::too_many_arguments)]
    fn parse(
        &self,
        kind: &str,
        form: &str,
        with_56: bool,
        n: &Arr<'_>,
        r: &Arr<'_>,
        lam2: f64,
        tc: &Arr<'_>,
        inv_rho54: f64,
        opt: &Args<'_>,
        vc: Option<&Arr<'_>>,
    ) -> Result<(Problem, Candidate, StepData), FjmsError> {
        let (k, rho, x, rho_bound, ck, rho_f) = opt;
        let Dims { n: nx, nu, nq, ni, .. } = self.inner.dims();
        let p = Problem::from_names(kind, form, with_56)?;
        let c = Candidate {
            n: mat("values['N']", n, nx, nx)?,
            r: mat("values['R']", r, nu, nx)?,
            lam2,
            tc: vec_of("values['tc']", tc, nq)?,
            vc: vc.map(|a| mat("values['vc']", a, ni, nq)).transpose()?,
            rho: *rho,
            k: k.as_ref().map(|a| mat("values['K']", a, nu, nx)).transpose()?,
        };
        let d = StepData {
            inv_rho54,
            x: x.as_ref().map(|a| vec_of("data['x']", a, nx)).transpose()?,
            rho_bound: *rho_bound,
            ck: *ck,
            rho_f: *rho_f,
        };
        Ok((p, c, d))
    }
}

type ReportTuple<'py> =
    (bool, f64, f64, Vec<String>, Vec<f64>, f64, f64, Option<Bound<'py, PyArray1<f64>>>, Vec<String>);

#[pymethods]
impl PyLmiVerifier {
    /// `matrices`: mapping name → 2-D float64 array (Ad, Bud, …, Dinfd); `exact_ad` (P, n, n),
    /// `exact_bud` (P, n, nu): the exact-ZOH pairs of the grid; `x_abs_max`: largest |x_i|.
    #[new]
    fn new(matrices: &Bound<'_, PyDict>, exact_ad: Arr<'_>, exact_bud: Arr<'_>, x_abs_max: f64) -> PyResult<Self> {
        let mut ms = Vec::with_capacity(12);
        for k in NAMES {
            let name = format!("dmodel.{k}");
            let item = matrices
                .get_item(k)?
                .ok_or_else(|| FjmsError::param(name.clone(), "given (one of the twelve matrices of eq. 27)", f64::NAN))?;
            let a: Arr<'_> = item.extract().map_err(|_| FjmsError::shape(name.clone(), "a float64 array", "another object"))?;
            ms.push(any_mat(&name, &a)?);
        }
        let mut it = ms.into_iter();
        let mut next = || it.next().unwrap_or_else(|| DMatrix::zeros(0, 0));
        let m = Mats {
            ad: next(),
            bud: next(),
            bwd: next(),
            e1d: next(),
            f1d: next(),
            f2d: next(),
            c2d: next(),
            d2d: next(),
            d2wd: next(),
            e2d: next(),
            cinfd: next(),
            dinfd: next(),
        };
        let dims = m.dims("dmodel.")?;
        let ea = stack("exact_ad", &exact_ad, dims.n, dims.n)?;
        let eb = stack("exact_bud", &exact_bud, dims.n, dims.nu)?;
        if ea.len() != eb.len() {
            return Err(FjmsError::shape("exact_bud", format!("(P, {}, {}) with P = {}", dims.n, dims.nu, ea.len()),
                                        shape_str(exact_bud.shape())).into());
        }
        Ok(PyLmiVerifier { inner: Verifier::new(m, ea.into_iter().zip(eb).collect(), x_abs_max)? })
    }

    /// (n, nu, nw, nq, nz, ni): states, inputs, disturbances, uncertainty channels, z₂, z∞.
    #[getter]
    fn dims(&self) -> (usize, usize, usize, usize, usize, usize) {
        let d = self.inner.dims();
        (d.n, d.nu, d.nw, d.nq, d.nz, d.ni)
    }

    /// Number of exact-ZOH closed loops checked.
    #[getter]
    fn n_exact(&self) -> usize {
        self.inner.n_exact()
    }

    /// Runs every check; returns (passed, min_eig, min_eig_scaled, LMI names, their λ_min/‖M‖₂,
    /// rho_lft, rho_exact, zinf_bound or None, reasons).
    #[pyo3(signature = (kind, form, with_56, n, r, lam2, tc, inv_rho54, *, vc=None, rho=None, k=None, x=None,
                        rho_bound=None, ck=None, rho_f=None))]
    #[allow(clippy::too_many_arguments)]
    fn check<'py>(
        &self,
        py: Python<'py>,
        kind: &str,
        form: &str,
        with_56: bool,
        n: Arr<'py>,
        r: Arr<'py>,
        lam2: f64,
        tc: Arr<'py>,
        inv_rho54: f64,
        vc: Option<Arr<'py>>,
        rho: Option<f64>,
        k: Option<Arr<'py>>,
        x: Option<Arr<'py>>,
        rho_bound: Option<f64>,
        ck: Option<f64>,
        rho_f: Option<f64>,
    ) -> PyResult<ReportTuple<'py>> {
        let opt = (k, rho, x, rho_bound, ck, rho_f);
        let (p, c, d) = self.parse(kind, form, with_56, &n, &r, lam2, &tc, inv_rho54, &opt, vc.as_ref())?;
        let inner = &self.inner;
        let rep = py.detach(|| inner.check(&p, &c, &d))?;
        let (keys, vals): (Vec<String>, Vec<f64>) = rep.lmi_min_eig.into_iter().unzip();
        let zinf = rep.zinf_bound.map(|z| PyArray1::from_vec(py, z));
        Ok((rep.passed, rep.min_eig, rep.min_eig_scaled, keys, vals, rep.rho_lft, rep.rho_exact, zinf, rep.reasons))
    }

    /// The LMIs at the candidate (physical coordinates) as [(name, matrix)], for comparison with
    /// `fjms.lmi.lmi_blocks`; the same arguments and checks as :meth:`check`.
    #[pyo3(signature = (kind, form, with_56, n, r, lam2, tc, inv_rho54, *, vc=None, rho=None, k=None, x=None,
                        rho_bound=None, ck=None, rho_f=None))]
    #[allow(clippy::too_many_arguments)]
    fn blocks<'py>(
        &self,
        py: Python<'py>,
        kind: &str,
        form: &str,
        with_56: bool,
        n: Arr<'py>,
        r: Arr<'py>,
        lam2: f64,
        tc: Arr<'py>,
        inv_rho54: f64,
        vc: Option<Arr<'py>>,
        rho: Option<f64>,
        k: Option<Arr<'py>>,
        x: Option<Arr<'py>>,
        rho_bound: Option<f64>,
        ck: Option<f64>,
        rho_f: Option<f64>,
    ) -> PyResult<Vec<(String, Bound<'py, PyArrayDyn<f64>>)>> {
        let opt = (k, rho, x, rho_bound, ck, rho_f);
        let (p, c, d) = self.parse(kind, form, with_56, &n, &r, lam2, &tc, inv_rho54, &opt, vc.as_ref())?;
        let out = self.inner.blocks(&p, &c, &d)?;
        out.into_iter().map(|(k, m)| Ok((k, to_py_matrix(py, &m)?))).collect()
    }
}

/// (MIN_EIG_REL_TOL, SCHUR_TOL) of the Rust check, for the Python side to assert they are its own.
#[pyfunction]
pub fn verify_tolerances() -> (f64, f64) {
    (MIN_EIG_REL_TOL, SCHUR_TOL)
}
