//! The check of a primal infeasibility (Farkas) certificate of conic data ([`check_certificate`])
//! and the projection of a kept certificate onto the null space of Aᵀ ([`CertificateGram`],
//! [`check_projected`]): `fjms.lmi.certificate` (python/fjms/lmi/certificate.py, the numpy
//! reference) in Rust, with its tolerances and its reasons. Like the rest of this module it
//! shares no code with the solver (`crate::conic`): its own sparse products and pivoted QR, the
//! eigenvalue and Cholesky kernels of [`super::eig`].
//!
//! For `min qᵀx s.t. A x + s = b, s ∈ K` (K: non-negative orthants and PSD triangles, self-dual),
//! a z with Aᵀz = 0, bᵀz < 0 and z ∈ K proves that no x exists: 0 = xᵀAᵀz = bᵀz − sᵀz < 0 for
//! every s ∈ K. With z normalised to bᵀz = −1 the check asks ‖Aᵀz‖∞ ≤ [`ATZ_TOL`]·max(1, ‖z‖∞)
//! and λ_min ≥ −[`CONE_TOL`]·‖z‖∞ in every PSD block (entries ≥ −[`CONE_TOL`]·‖z‖∞ in the
//! orthant).
//!
//! The candidate z is what is checked: z not finite or of the wrong length, bᵀz ≥ 0, an overflow
//! in the normalisation, cones that do not cover z and a cone of another kind fail the check
//! with the reference's reason; none of them is an error. Errors ([`FjmsError`]) are for
//! malformed data only: A's compressed arrays inconsistent with its shape, A or b not finite, b
//! not of A's rows, a cone of negative size, a Gram matrix of another shape.

use std::borrow::Cow;

use nalgebra::DMatrix;

use super::eig;
use super::pyfmt::repr_str;
use crate::error::{check_finite, FjmsError, Result};

/// ‖Aᵀz‖∞ ≤ ATZ_TOL · max(1, ‖z‖∞) for bᵀz = −1.
pub const ATZ_TOL: f64 = 1e-8;
/// Cone membership: λ_min ≥ −CONE_TOL · ‖z‖∞.
pub const CONE_TOL: f64 = 1e-9;

/// The reason of a z that is not finite or not of b's length.
pub const NOT_FINITE: &str = "z not finite or of the wrong length";
/// The reason of bᵀz ≥ 0 (or NaN).
pub const NOT_NEGATIVE: &str = "b'z >= 0";
/// The reason of a normalisation z/|bᵀz| that overflows (or bᵀz = −∞).
pub const OVERFLOW: &str = "b'z or z/|b'z| overflows";

/// How a sparse matrix is compressed: scipy's `csc_matrix` (columns) or `csr_matrix` (rows).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compressed {
    /// Compressed sparse columns (CSC): `indptr` over the columns, `indices` are rows.
    Columns,
    /// Compressed sparse rows (CSR): `indptr` over the rows, `indices` are columns.
    Rows,
}

/// The constraint matrix A (m, n) as scipy stores a compressed sparse matrix (`indptr`,
/// `indices`, `data`), checked; entries repeated at one position add up, as in scipy.
#[derive(Debug, Clone)]
pub struct SparseA<'a> {
    nrows: usize,
    ncols: usize,
    major: Compressed,
    indptr: Cow<'a, [usize]>,
    indices: Cow<'a, [usize]>,
    data: Cow<'a, [f64]>,
}

impl<'a> SparseA<'a> {
    /// A of `shape` (m, n) compressed by `major`: `indptr` (n + 1 for columns, m + 1 for rows)
    /// starting at 0, non-decreasing, ending at the number of entries; `indices` (one per entry)
    /// below m (columns) or n (rows); `data` (one per entry) finite. Errors name `A.indptr`,
    /// `A.indices`, `A.data`.
    pub fn new(
        shape: (usize, usize),
        major: Compressed,
        indptr: impl Into<Cow<'a, [usize]>>,
        indices: impl Into<Cow<'a, [usize]>>,
        data: impl Into<Cow<'a, [f64]>>,
    ) -> Result<SparseA<'a>> {
        let (nrows, ncols) = shape;
        let (indptr, indices, data) = (indptr.into(), indices.into(), data.into());
        let (outer, inner) = match major {
            Compressed::Columns => (ncols, nrows),
            Compressed::Rows => (nrows, ncols),
        };
        if indptr.len() != outer + 1 {
            return Err(FjmsError::shape("A.indptr", format!("({},)", outer + 1), format!("({},)", indptr.len())));
        }
        if indptr[0] != 0 {
            return Err(FjmsError::param("A.indptr[0]", "0", indptr[0] as f64));
        }
        if let Some(i) = indptr.windows(2).position(|w| w[1] < w[0]) {
            return Err(FjmsError::param(format!("A.indptr[{}]", i + 1), "non-decreasing", indptr[i + 1] as f64));
        }
        let nnz = indptr[outer];
        if indices.len() != nnz {
            return Err(FjmsError::shape("A.indices", format!("({nnz},) (A.indptr[-1])"), format!("({},)", indices.len())));
        }
        if data.len() != nnz {
            return Err(FjmsError::shape("A.data", format!("({nnz},) (A.indptr[-1])"), format!("({},)", data.len())));
        }
        if let Some(k) = indices.iter().position(|&i| i >= inner) {
            return Err(FjmsError::param(format!("A.indices[{k}]"), format!("< {inner}"), indices[k] as f64));
        }
        check_finite("A.data", &data)?;
        Ok(SparseA { nrows, ncols, major, indptr, indices, data })
    }

    /// (m, n).
    pub fn shape(&self) -> (usize, usize) {
        (self.nrows, self.ncols)
    }

    /// The same matrix owning its arrays.
    pub fn into_owned(self) -> SparseA<'static> {
        SparseA {
            nrows: self.nrows,
            ncols: self.ncols,
            major: self.major,
            indptr: Cow::Owned(self.indptr.into_owned()),
            indices: Cow::Owned(self.indices.into_owned()),
            data: Cow::Owned(self.data.into_owned()),
        }
    }

    /// The entries of outer index `o` (a column of CSC, a row of CSR): (inner index, value).
    fn outer(&self, o: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let r = self.indptr[o]..self.indptr[o + 1];
        self.indices[r.clone()].iter().copied().zip(self.data[r].iter().copied())
    }

    fn n_outer(&self) -> usize {
        self.indptr.len() - 1
    }

    /// Aᵀ z (n,) of z (m,).
    fn t_mul(&self, z: &[f64]) -> Vec<f64> {
        match self.major {
            Compressed::Columns => self.outer_dots(z),
            Compressed::Rows => self.inner_sums(z, self.ncols),
        }
    }

    /// A y (m,) of y (n,).
    fn mul(&self, y: &[f64]) -> Vec<f64> {
        match self.major {
            Compressed::Rows => self.outer_dots(y),
            Compressed::Columns => self.inner_sums(y, self.nrows),
        }
    }

    /// For each outer index o, Σ a v[inner] over its entries (the product whose sums run along
    /// the compressed direction).
    fn outer_dots(&self, v: &[f64]) -> Vec<f64> {
        (0..self.n_outer()).map(|o| self.outer(o).map(|(i, a)| a * v[i]).sum()).collect()
    }

    /// out[inner] += a v[o] over every entry (the product across the compressed direction),
    /// out of length `len`.
    fn inner_sums(&self, v: &[f64], len: usize) -> Vec<f64> {
        let mut out = vec![0.0; len];
        for (o, vo) in v.iter().enumerate() {
            for (i, a) in self.outer(o) {
                out[i] += a * vo;
            }
        }
        out
    }

    /// The entries row by row, each row in column order with the entries of one position added
    /// up: (start of each row (m + 1), (column, value) of each entry).
    fn by_rows(&self) -> (Vec<usize>, Vec<(usize, f64)>) {
        let mut start = vec![0usize; self.nrows + 1];
        let mut entries = vec![(0, 0.0); self.data.len()];
        match self.major {
            Compressed::Rows => {
                start.copy_from_slice(&self.indptr);
                for (e, (j, a)) in entries.iter_mut().zip(self.indices.iter().zip(self.data.iter())) {
                    *e = (*j, *a);
                }
                for i in 0..self.nrows {
                    entries[start[i]..start[i + 1]].sort_by_key(|e| e.0);
                }
            }
            Compressed::Columns => {
                // a counting sort by row: the columns are visited in order, so each row is sorted
                for &i in self.indices.iter() {
                    start[i + 1] += 1;
                }
                for i in 0..self.nrows {
                    start[i + 1] += start[i];
                }
                let mut next = start[..self.nrows].to_vec();
                for j in 0..self.ncols {
                    let r = self.indptr[j]..self.indptr[j + 1];
                    for (&i, &a) in self.indices[r.clone()].iter().zip(&self.data[r]) {
                        let slot = &mut next[i];
                        entries[*slot] = (j, a);
                        *slot += 1;
                    }
                }
            }
        }
        if !entries.windows(2).any(|w| w[0].0 == w[1].0) {
            return (start, entries); // no position repeated (a column met again across a row's end
                                     // only sends the rows through the pass below, unchanged)
        }
        // entries of one position (adjacent now) added up, rows compacted in place
        let mut out = 0;
        for i in 0..self.nrows {
            let (lo, hi) = (start[i], start[i + 1]);
            start[i] = out;
            for e in lo..hi {
                if out > start[i] && entries[out - 1].0 == entries[e].0 {
                    entries[out - 1].1 += entries[e].1;
                } else {
                    entries[out] = entries[e];
                    out += 1;
                }
            }
        }
        start[self.nrows] = out;
        entries.truncate(out);
        (start, entries)
    }

    /// AᵀA (n, n), summed row by row of A (the products of the entries of one row).
    fn gram(&self) -> DMatrix<f64> {
        let n = self.ncols;
        let mut g = vec![0.0; n * n]; // column-major: (j, k) at k n + j, the lower triangle k <= j
        let (start, entries) = self.by_rows();
        for i in 0..self.nrows {
            let row = &entries[start[i]..start[i + 1]];
            for (p, &(j, a)) in row.iter().enumerate() {
                for &(k, c) in &row[..=p] {
                    g[k * n + j] += a * c;
                }
            }
        }
        for k in 0..n {
            for j in k + 1..n {
                g[j * n + k] = g[k * n + j];
            }
        }
        DMatrix::from_vec(n, n, g)
    }

    /// A as a dense (m, n) matrix.
    fn dense(&self) -> DMatrix<f64> {
        let mut d = DMatrix::zeros(self.nrows, self.ncols);
        for o in 0..self.n_outer() {
            for (i, a) in self.outer(o) {
                match self.major {
                    Compressed::Columns => d[(i, o)] += a,
                    Compressed::Rows => d[(o, i)] += a,
                }
            }
        }
        d
    }
}

/// A cone of K in row order, as Python names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Cone {
    /// `("l", n)`: the non-negative orthant of n rows.
    Nonneg(usize),
    /// `("s", k)`: the PSD cone of order k, k(k+1)/2 rows (Clarabel's triangle: the upper
    /// triangle column by column, off-diagonal entries × √2).
    Psd(usize),
    /// Any other kind (its name): the check fails on it (its dual cone is not tested here).
    Other(String),
}

impl Cone {
    /// The cones of Python's `(kind, size)` list: `"l"`, `"s"` or another kind (kept by its name);
    /// a negative size is an error naming `cones[i]`.
    pub fn from_names(cones: &[(String, i64)]) -> Result<Vec<Cone>> {
        cones
            .iter()
            .enumerate()
            .map(|(i, (kind, size))| {
                let size = usize::try_from(*size).map_err(|_| FjmsError::param(format!("cones[{i}]"), "of size >= 0", *size as f64))?;
                Ok(match kind.as_str() {
                    "l" => Cone::Nonneg(size),
                    "s" => Cone::Psd(size),
                    _ => Cone::Other(kind.clone()),
                })
            })
            .collect()
    }
}

/// The outcome of [`check_certificate`]; the fields of `fjms.lmi.certificate.CertificateCheck`,
/// all on z normalised to bᵀz = −1.
#[derive(Debug, Clone, PartialEq)]
pub struct CertificateCheck {
    /// z certifies the data infeasible.
    pub passed: bool,
    /// bᵀz before the normalisation where the check stopped before it (z not finite, bᵀz ≥ 0,
    /// overflow; NaN for a z of the wrong length), −1 after it.
    pub bz: f64,
    /// ‖Aᵀz‖∞ (NaN where not reached).
    pub atz: f64,
    /// ‖z‖∞ (NaN where not reached).
    pub z_norm: f64,
    /// The smallest orthant entry or PSD block eigenvalue (+∞ for no cone row; NaN where not
    /// reached).
    pub min_eig: f64,
    /// Why it failed, in the reference's words (empty when it passed).
    pub reason: String,
}

impl CertificateCheck {
    fn failed(bz: f64, reason: &str) -> CertificateCheck {
        CertificateCheck { passed: false, bz, atz: f64::NAN, z_norm: f64::NAN, min_eig: f64::NAN, reason: reason.into() }
    }
}

/// Checks that b fits A (its rows) and is finite.
fn check_data(a: &SparseA<'_>, b: &[f64]) -> Result<()> {
    if b.len() != a.nrows {
        return Err(FjmsError::shape("b", format!("({},) (the rows of A)", a.nrows), format!("({},)", b.len())));
    }
    check_finite("b", b)
}

/// max |v_i| (0 for no entry), NaN if one is NaN (as numpy's `max(abs(v))`).
fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| if x.is_nan() || m.is_nan() { f64::NAN } else { m.max(x.abs()) })
}

/// The symmetric k×k matrix of Clarabel's triangle `v` (k(k+1)/2): entry (r, c), r ≥ c, is
/// `v[r(r+1)/2 + c]`, divided by √2 off the diagonal.
fn smat(v: &[f64], k: usize) -> DMatrix<f64> {
    let scale = 1.0 / 2f64.sqrt(); // as numpy's 1.0 / np.sqrt(2.0)
    let mut m = DMatrix::zeros(k, k);
    for r in 0..k {
        let row = r * (r + 1) / 2;
        for c in 0..r {
            let x = v[row + c] * scale;
            m[(r, c)] = x;
            m[(c, r)] = x;
        }
        m[(r, r)] = v[row + r];
    }
    m
}

/// Checks that z certifies `{x : b − A x ∈ K}` empty (see the module documentation), K the
/// `cones` in row order.
///
/// # Errors
/// [`FjmsError::Shape`] for b not of A's rows, [`FjmsError::Parameter`] for b not finite. Never
/// for z: a z that is not finite or not of b's length fails the check.
pub fn check_certificate(a: &SparseA<'_>, b: &[f64], z: &[f64], cones: &[Cone]) -> Result<CertificateCheck> {
    check_data(a, b)?;
    Ok(check_checked(a, b, z, cones))
}

/// [`check_certificate`] after [`check_data`].
fn check_checked(a: &SparseA<'_>, b: &[f64], z: &[f64], cones: &[Cone]) -> CertificateCheck {
    let m = b.len();
    if z.len() != m {
        return CertificateCheck::failed(f64::NAN, NOT_FINITE);
    }
    let bz: f64 = b.iter().zip(z).map(|(p, q)| p * q).sum();
    if z.iter().any(|v| !v.is_finite()) {
        return CertificateCheck::failed(bz, NOT_FINITE);
    }
    if !(bz < 0.0) {
        return CertificateCheck::failed(bz, NOT_NEGATIVE);
    }
    let zc: Vec<f64> = z.iter().map(|v| v / -bz).collect();
    if !bz.is_finite() || zc.iter().any(|v| !v.is_finite()) {
        return CertificateCheck::failed(bz, OVERFLOW);
    }
    let atz = max_abs(&a.t_mul(&zc));
    let zn = max_abs(&zc);
    let mut min_eig = f64::INFINITY;
    let mut off = 0usize;
    let mut blocks = Vec::new();
    for cone in cones {
        match cone {
            Cone::Nonneg(size) => {
                let end = off.saturating_add(*size);
                let seg = &zc[off.min(m)..end.min(m)];
                if let Some(lo) = seg.iter().copied().reduce(f64::min) {
                    min_eig = min_eig.min(lo);
                }
                off = end;
            }
            Cone::Psd(k) => {
                let end = off.saturating_add(k.saturating_mul(k.saturating_add(1)) / 2);
                if *k > 0 && end <= m {
                    blocks.push(smat(&zc[off..end], *k));
                }
                off = end;
            }
            Cone::Other(kind) => {
                return CertificateCheck {
                    passed: false,
                    bz: -1.0,
                    atz,
                    z_norm: zn,
                    min_eig: f64::NAN,
                    reason: format!("unsupported cone {}", repr_str(kind)),
                }
            }
        }
    }
    let refs: Vec<&DMatrix<f64>> = blocks.iter().collect();
    for lo in eig::min_eigenvalues(&refs) {
        min_eig = min_eig.min(lo);
    }
    if off != m {
        return CertificateCheck { passed: false, bz: -1.0, atz, z_norm: zn, min_eig, reason: "cones do not cover z".into() };
    }
    let ok_atz = atz <= ATZ_TOL * zn.max(1.0);
    let ok_cone = min_eig >= -CONE_TOL * zn;
    let reason = match (ok_atz, ok_cone) {
        (true, true) => "",
        (false, _) => "A'z too large",
        (true, false) => "z outside the cone",
    };
    CertificateCheck { passed: ok_atz && ok_cone, bz: -1.0, atz, z_norm: zn, min_eig, reason: reason.into() }
}

/// The Euclidean norm of `x`, scaled by its largest |entry| (no overflow for finite entries).
fn norm(x: impl Iterator<Item = f64> + Clone) -> f64 {
    let s = x.clone().fold(0.0_f64, |m, v| m.max(v.abs()));
    if s == 0.0 {
        return 0.0;
    }
    s * x.map(|v| (v / s) * (v / s)).sum::<f64>().sqrt()
}

/// Householder QR with column pivoting (the remaining column of largest norm first) of a dense
/// A (m, n), stopped at its numerical rank: a remaining column norm ≤ ε·max(m, n)·|R₁₁| counts
/// as zero (numpy's `lstsq` default `rcond` on the singular values).
#[derive(Debug, Clone)]
struct PivotedQr {
    /// The reflections I − β v vᵀ of the steps, v acting on rows k.. of step k.
    reflectors: Vec<(Vec<f64>, f64)>,
}

impl PivotedQr {
    fn new(mut a: DMatrix<f64>) -> PivotedQr {
        let (m, n) = a.shape();
        let mut reflectors = Vec::new();
        let mut r11 = 0.0;
        for k in 0..m.min(n) {
            let col_norm = |a: &DMatrix<f64>, j: usize| norm(a.column(j).rows_range(k..).iter().copied());
            let (p, nrm) = (k..n).map(|j| (j, col_norm(&a, j))).fold((k, -1.0), |b, c| if c.1 > b.1 { c } else { b });
            if k == 0 {
                r11 = nrm;
            }
            if !(nrm > f64::EPSILON * m.max(n) as f64 * r11) {
                break;
            }
            a.swap_columns(k, p);
            let mut v: Vec<f64> = a.column(k).rows_range(k..).iter().copied().collect();
            let alpha = if v[0] >= 0.0 { -nrm } else { nrm };
            v[0] -= alpha;
            let vnorm = norm(v.iter().copied());
            let beta = 2.0 / (vnorm * vnorm);
            for j in k..n {
                let mut col = a.column_mut(j);
                let s: f64 = v.iter().enumerate().map(|(i, vi)| vi * col[k + i]).sum::<f64>() * beta;
                for (i, vi) in v.iter().enumerate() {
                    col[k + i] -= s * vi;
                }
            }
            reflectors.push((v, beta));
        }
        PivotedQr { reflectors }
    }

    fn rank(&self) -> usize {
        self.reflectors.len()
    }

    /// z − Q₁Q₁ᵀz, Q₁ the first rank columns of Q: z minus its projection onto the range of A.
    fn project(&self, z: &[f64]) -> Vec<f64> {
        let mut w = z.to_vec();
        let reflect = |w: &mut [f64], k: usize, (v, beta): &(Vec<f64>, f64)| {
            let s = v.iter().zip(&w[k..]).map(|(p, q)| p * q).sum::<f64>() * beta;
            for (wi, vi) in w[k..].iter_mut().zip(v) {
                *wi -= s * vi;
            }
        };
        for (k, r) in self.reflectors.iter().enumerate() {
            reflect(&mut w, k, r);
        }
        w[..self.rank()].fill(0.0);
        for (k, r) in self.reflectors.iter().enumerate().rev() {
            reflect(&mut w, k, r);
        }
        w
    }
}

#[derive(Debug, Clone)]
enum GramSolve {
    /// The lower Cholesky factor of AᵀA.
    Cholesky(DMatrix<f64>),
    /// Where that Cholesky factorisation fails: the pivoted QR of A.
    Qr(PivotedQr),
}

/// The projection onto the null space of Aᵀ of one A (its own copy of A): z − A y with
/// AᵀA y = Aᵀz by the Cholesky factor of the Gram matrix AᵀA (n, n), two passes (the second
/// corrects the rounding of the first), as `_repaired` of the interior-point backend did in
/// numpy; where that factorisation fails (a pivot ≤ 0: A without full column rank), z minus its
/// least-squares projection onto the range of A, by Householder QR with column pivoting.
#[derive(Debug, Clone)]
pub struct CertificateGram {
    a: SparseA<'static>,
    solve: GramSolve,
}

impl CertificateGram {
    /// Forms and factors AᵀA (or, where its Cholesky factorisation fails, the pivoted QR of A).
    pub fn new(a: SparseA<'_>) -> CertificateGram {
        let a = a.into_owned();
        let solve = match eig::cholesky(&a.gram()) {
            Some(l) => GramSolve::Cholesky(l),
            None => GramSolve::Qr(PivotedQr::new(a.dense())),
        };
        CertificateGram { a, solve }
    }

    /// (m, n) of its A.
    pub fn shape(&self) -> (usize, usize) {
        self.a.shape()
    }

    /// The Cholesky factorisation of AᵀA succeeded (else the pivoted QR is used).
    pub fn factored(&self) -> bool {
        matches!(self.solve, GramSolve::Cholesky(_))
    }

    /// The rank of A the projection uses: n where AᵀA was factored, the numerical rank of the
    /// pivoted QR otherwise.
    pub fn rank(&self) -> usize {
        match &self.solve {
            GramSolve::Cholesky(_) => self.a.ncols,
            GramSolve::Qr(qr) => qr.rank(),
        }
    }

    /// z projected onto the null space of Aᵀ (m,); entries that are not finite spread, they are
    /// never an error.
    ///
    /// # Errors
    /// [`FjmsError::Shape`] for z not of A's rows.
    pub fn project(&self, z: &[f64]) -> Result<Vec<f64>> {
        if z.len() != self.a.nrows {
            return Err(FjmsError::shape("z", format!("({},) (the rows of A)", self.a.nrows), format!("({},)", z.len())));
        }
        Ok(self.project_checked(z))
    }

    fn project_checked(&self, z: &[f64]) -> Vec<f64> {
        match &self.solve {
            GramSolve::Qr(qr) => qr.project(z),
            GramSolve::Cholesky(l) => {
                let n = self.a.ncols;
                let mut zr = z.to_vec();
                for _ in 0..2 {
                    let g = DMatrix::from_vec(n, 1, self.a.t_mul(&zr));
                    let y = eig::cholesky_solve(l, &g);
                    for (zi, ayi) in zr.iter_mut().zip(self.a.mul(y.as_slice())) {
                        *zi -= ayi;
                    }
                }
                zr
            }
        }
    }
}

/// [`check_certificate`] of z projected by `gram` (a [`CertificateGram`] of this A): the kept
/// certificate of the previous step's data on the new data. The check uses `a` itself, so a
/// `gram` of another matrix of A's shape can only fail it.
///
/// # Errors
/// [`FjmsError::Shape`] for a `gram` of another shape than A, b not of A's rows;
/// [`FjmsError::Parameter`] for b not finite. Never for z (as [`check_certificate`]).
pub fn check_projected(gram: &CertificateGram, a: &SparseA<'_>, b: &[f64], z: &[f64], cones: &[Cone]) -> Result<CertificateCheck> {
    if gram.shape() != a.shape() {
        let (m, n) = gram.shape();
        return Err(FjmsError::shape("gram", format!("of A's shape {:?}", a.shape()), format!("({m}, {n})")));
    }
    check_data(a, b)?;
    if z.len() != b.len() {
        return Ok(CertificateCheck::failed(f64::NAN, NOT_FINITE));
    }
    Ok(check_checked(a, b, &gram.project_checked(z), cones))
}

#[cfg(test)]
mod tests;
