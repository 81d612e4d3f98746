//! Early infeasibility certificates: the dual iterate `z` projected onto the null space of `Aᵀ`.
//!
//! For `A x + s = b, s ∈ K` a `y ∈ K` with `Aᵀy = 0` and `bᵀy < 0` proves that no `x` exists. On
//! an infeasible problem the embedding's `z` turns towards such a `y` long before `‖Aᵀz‖/(−bᵀz)`
//! reaches the tolerance: `z − A (AᵀA)⁻¹ Aᵀz` removes the residual exactly (to rounding), and if
//! that point is still in `K` with `bᵀy < 0` it is a certificate several iterations early. The
//! Gram matrix `AᵀA` depends on the data only, so it is built and factored once per solve, and
//! only when a projection is first tried.

use super::cones::Cone;
use super::dense;
use super::kkt::{self, Data};

/// Work space of the projection (sized for one pattern).
#[derive(Debug, Clone)]
pub struct Projector {
    n: usize,
    /// Cholesky factor of `AᵀA` (row-major, lower), valid when `state == Some(true)`.
    gram: Vec<f64>,
    /// None: not built for this solve; Some(false): `AᵀA` is singular (no projection).
    state: Option<bool>,
    col: Vec<f64>,
    tx: Vec<f64>,
    tm: Vec<f64>,
    /// The last projected point, normalised to `bᵀy = −1` when [`Projector::certificate`] succeeded.
    pub y: Vec<f64>,
}

impl Projector {
    pub fn new(n: usize, m: usize) -> Self {
        let v = |k: usize| vec![0.0; k];
        Projector { n, gram: v(n * n), state: None, col: v(m), tx: v(n), tm: v(m), y: v(m) }
    }

    /// Forget the factor (new data).
    pub fn reset(&mut self) {
        self.state = None;
    }

    fn factor(&mut self, d: &Data<'_>) -> bool {
        let (n, p) = (self.n, d.pattern);
        for j in 0..n {
            self.col.fill(0.0);
            for k in p.indptr[j]..p.indptr[j + 1] {
                self.col[p.indices[k]] = d.a[k];
            }
            for i in 0..=j {
                let mut s = 0.0;
                for k in p.indptr[i]..p.indptr[i + 1] {
                    s += d.a[k] * self.col[p.indices[k]];
                }
                self.gram[i * n + j] = s;
                self.gram[j * n + i] = s;
            }
        }
        dense::cholesky(n, &mut self.gram)
    }

    /// `z` projected onto `Aᵀy = 0` (two passes) and normalised to `bᵀy = −1` in [`Projector::y`];
    /// true if that is a certificate with margin: `‖Aᵀy‖∞ ≤ atz_tol·max(1, ‖y‖∞)` and every block's
    /// cone violation (`−λ_min`) at most `cone_tol·‖y‖∞`.
    pub fn certificate(&mut self, d: &Data<'_>, cones: &mut [Cone], z: &[f64], atz_tol: f64, cone_tol: f64) -> bool {
        if self.state.is_none() {
            let ok = self.factor(d);
            self.state = Some(ok);
        }
        if self.state != Some(true) {
            return false;
        }
        self.y.copy_from_slice(z);
        for _ in 0..2 {
            kkt::at_mul(d.pattern, d.a, &self.y, &mut self.tx);
            dense::cholesky_solve(self.n, &self.gram, &mut self.tx);
            kkt::a_mul(d.pattern, d.a, &self.tx, &mut self.tm);
            for (y, t) in self.y.iter_mut().zip(&self.tm) {
                *y -= t;
            }
        }
        let by = kkt::dot(d.b, &self.y);
        // every test below refuses NaN explicitly
        if !by.is_finite() || by >= 0.0 {
            return false;
        }
        for y in self.y.iter_mut() {
            *y /= -by;
        }
        let ny = kkt::norm_inf(&self.y);
        kkt::at_mul(d.pattern, d.a, &self.y, &mut self.tx);
        let atz = kkt::norm_inf(&self.tx);
        if atz.is_nan() || atz > atz_tol * ny.max(1.0) {
            return false;
        }
        for c in cones.iter_mut() {
            let (o, dim) = (c.offset(), c.dim());
            let t = c.max_shift(&self.y[o..o + dim]);
            if t.is_nan() || t > cone_tol * ny {
                return false;
            }
        }
        true
    }
}
