//! The eigenvalue kernels of the verification: extreme eigenvalues of a symmetric matrix
//! (Householder tridiagonalisation, then Sturm-sequence bisection, which always terminates) and
//! the spectral radius of a general square matrix (real Schur form, bounded iterations).
//!
//! Both refuse nothing: a matrix that is not finite, or a Schur iteration that does not converge,
//! gives the value that fails the check (−∞ for λ_min/‖M‖₂, +∞ for a spectral radius).

use nalgebra::linalg::{Schur, SymmetricTridiagonal};
use nalgebra::DMatrix;

/// `λ_min(M) / ‖M‖₂` of the symmetric `M` (lower triangle read), with ‖M‖₂ = max |λ|; `0` for
/// `M = 0`; `−∞` if an entry is not finite.
///
/// The ratio does not depend on the scale of `M`, so `M` is divided by its largest |entry| first
/// (no overflow in the Householder reflections, for any finite `M`).
pub fn min_eig_ratio(m: &DMatrix<f64>) -> f64 {
    let n = m.nrows();
    if n == 0 {
        return 0.0;
    }
    if m.iter().any(|v| !v.is_finite()) {
        return f64::NEG_INFINITY;
    }
    let amax = m.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    if amax == 0.0 {
        return 0.0;
    }
    if n == 1 {
        return m[(0, 0)] / m[(0, 0)].abs();
    }
    let scaled = m / amax;
    let tri = SymmetricTridiagonal::new(scaled);
    let d: Vec<f64> = tri.diagonal().iter().copied().collect();
    let e: Vec<f64> = tri.off_diagonal().iter().copied().collect();
    if d.iter().chain(e.iter()).any(|v| !v.is_finite()) {
        return f64::NEG_INFINITY; // cannot happen for |entries| <= 1; never a pass
    }
    let (lo, hi) = extreme_eigenvalues(&d, &e);
    let nrm = lo.abs().max(hi.abs());
    if nrm > 0.0 {
        lo / nrm
    } else {
        0.0
    }
}

/// Number of eigenvalues of the symmetric tridiagonal `T(d, e)` that are `< x` (Sturm count by
/// the pivots of the LDLᵀ factorisation of `T − x I`; a zero pivot is replaced by `−pivmin`).
fn count_below(d: &[f64], e2: &[f64], x: f64, pivmin: f64) -> usize {
    let mut count = 0;
    let mut q = d[0] - x;
    if q.abs() < pivmin {
        q = -pivmin;
    }
    if q < 0.0 {
        count += 1;
    }
    for i in 1..d.len() {
        q = d[i] - x - e2[i - 1] / q;
        if q.abs() < pivmin {
            q = -pivmin;
        }
        if q < 0.0 {
            count += 1;
        }
    }
    count
}

/// (λ_min, λ_max) of the symmetric tridiagonal matrix with diagonal `d` (n ≥ 1) and off-diagonal
/// `e` (n − 1), by bisection on Gershgorin's interval to an absolute width of ≈ 2 ε ‖T‖.
pub(crate) fn extreme_eigenvalues(d: &[f64], e: &[f64]) -> (f64, f64) {
    let n = d.len();
    let e2: Vec<f64> = e.iter().map(|v| v * v).collect();
    let mut glo = f64::INFINITY;
    let mut ghi = f64::NEG_INFINITY;
    for i in 0..n {
        let r = if i > 0 { e[i - 1].abs() } else { 0.0 } + if i + 1 < n { e[i].abs() } else { 0.0 };
        glo = glo.min(d[i] - r);
        ghi = ghi.max(d[i] + r);
    }
    let tnorm = glo.abs().max(ghi.abs());
    let pivmin = f64::MIN_POSITIVE * e2.iter().fold(1.0_f64, |a, v| a.max(*v));
    let width = 2.0 * f64::EPSILON * tnorm + pivmin;
    let glo = glo - width;
    let ghi = ghi + width;
    // the k-th smallest eigenvalue (k = 1 or n): smallest x with count_below(x) >= k
    let kth = |k: usize| {
        let (mut lo, mut hi) = (glo, ghi);
        for _ in 0..200 {
            if hi - lo <= width {
                break;
            }
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if count_below(d, &e2, mid, pivmin) >= k {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        0.5 * (lo + hi)
    };
    (kth(1), kth(n))
}

/// max |λ| of the square matrix `a`; `+∞` if an entry is not finite or the real Schur iteration
/// does not converge within `100·n` iterations (never stable).
pub fn spectral_radius(a: DMatrix<f64>) -> f64 {
    let n = a.nrows();
    if n == 0 {
        return 0.0;
    }
    if a.iter().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    match Schur::try_new(a, f64::EPSILON, 100 * n.max(1)) {
        None => f64::INFINITY,
        Some(s) => {
            let r = s.complex_eigenvalues().iter().fold(0.0_f64, |acc, z| acc.max(z.norm()));
            if r.is_nan() {
                f64::INFINITY
            } else {
                r
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_eig_ratio_of_diagonal_and_rotated_matrices() {
        let m = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![3.0, -0.5, 2.0, 7.0]));
        assert!((min_eig_ratio(&m) - (-0.5 / 7.0)).abs() < 1e-15);
        // Q diag Qᵀ with a Householder Q: same eigenvalues
        let v = nalgebra::DVector::from_vec(vec![1.0, 2.0, -1.0, 0.5]);
        let q: DMatrix<f64> = DMatrix::identity(4, 4) - (&v * v.transpose()) * (2.0 / v.norm_squared());
        let r = &q * &m * q.transpose();
        assert!((min_eig_ratio(&r) - (-0.5 / 7.0)).abs() < 1e-14);
        let big = &r * 1e300;
        assert!((min_eig_ratio(&big) - (-0.5 / 7.0)).abs() < 1e-14);
        assert_eq!(min_eig_ratio(&DMatrix::zeros(3, 3)), 0.0);
        let mut bad = r.clone();
        bad[(1, 1)] = f64::NAN;
        assert_eq!(min_eig_ratio(&bad), f64::NEG_INFINITY);
        assert_eq!(min_eig_ratio(&DMatrix::from_element(1, 1, -2.0)), -1.0);
    }

    #[test]
    fn extreme_eigenvalues_of_a_known_tridiagonal() {
        // tridiag(-1, 2, -1) of order n: 2 - 2 cos(kπ/(n+1))
        let n = 24;
        let d = vec![2.0; n];
        let e = vec![-1.0; n - 1];
        let (lo, hi) = extreme_eigenvalues(&d, &e);
        let pi = std::f64::consts::PI;
        assert!((lo - (2.0 - 2.0 * (pi / (n as f64 + 1.0)).cos())).abs() < 1e-14);
        assert!((hi - (2.0 - 2.0 * (n as f64 * pi / (n as f64 + 1.0)).cos())).abs() < 1e-14);
    }

    #[test]
    fn spectral_radius_of_rotations_and_bad_input() {
        let c = 0.3_f64.cos() * 0.9;
        let s = 0.3_f64.sin() * 0.9;
        let a = DMatrix::from_row_slice(3, 3, &[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 0.5]);
        assert!((spectral_radius(a) - 0.9).abs() < 1e-15);
        let mut b = DMatrix::<f64>::identity(2, 2);
        b[(0, 1)] = f64::INFINITY;
        assert_eq!(spectral_radius(b), f64::INFINITY);
        assert_eq!(spectral_radius(DMatrix::zeros(0, 0)), 0.0);
    }
}
