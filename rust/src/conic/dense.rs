//! Small dense kernels on row-major square buffers (`n × n`, `a[i * n + j]`): products,
//! Cholesky with regularisation, triangular solves, and the two spectral decompositions the PSD
//! cone needs (SVD for the Nesterov–Todd scaling, symmetric eigenvalues for the step length).
//!
//! The products and the factorisations work in caller-owned buffers; the decompositions go
//! through nalgebra's Golub–Kahan SVD and symmetric QR (they allocate their own work space).

use nalgebra::DMatrix;

/// `c = a · b` for `n × n` row-major buffers.
pub fn matmul(n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    c[..n * n].fill(0.0);
    for i in 0..n {
        let ci = &mut c[i * n..(i + 1) * n];
        for l in 0..n {
            let ail = a[i * n + l];
            if ail == 0.0 {
                continue;
            }
            let bl = &b[l * n..(l + 1) * n];
            for (cij, blj) in ci.iter_mut().zip(bl) {
                *cij += ail * blj;
            }
        }
    }
}

/// `t = aᵀ` for an `n × n` row-major buffer.
pub fn transpose(n: usize, a: &[f64], t: &mut [f64]) {
    for i in 0..n {
        for j in 0..n {
            t[j * n + i] = a[i * n + j];
        }
    }
}

/// Symmetrises `a` in place: `a ← (a + aᵀ)/2`.
pub fn symmetrize(n: usize, a: &mut [f64]) {
    for i in 0..n {
        for j in (i + 1)..n {
            let v = 0.5 * (a[i * n + j] + a[j * n + i]);
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
    }
}

/// In-place Cholesky `a = L Lᵀ` (lower triangle of `a` becomes `L`, the upper is zeroed).
/// Returns false if a pivot is not positive and finite (the buffer is then garbage).
pub fn cholesky(n: usize, a: &mut [f64]) -> bool {
    cholesky_regularized(n, a, 0.0, 0.0).is_some()
}

/// Cholesky with dynamic regularisation: a pivot `d ≤ eps` is replaced by `delta`.
/// Returns the number of replaced pivots, or `None` if a pivot is not finite (or `≤ 0` with
/// `delta == 0`).
pub fn cholesky_regularized(n: usize, a: &mut [f64], eps: f64, delta: f64) -> Option<usize> {
    let mut bumped = 0;
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !d.is_finite() {
            return None;
        }
        if d <= eps {
            if delta > 0.0 {
                d = delta;
                bumped += 1;
            } else {
                return None;
            }
        }
        let ljj = d.sqrt();
        a[j * n + j] = ljj;
        let inv = 1.0 / ljj;
        for i in (j + 1)..n {
            let mut v = a[i * n + j];
            let (ri, rj) = (&a[i * n..i * n + j], &a[j * n..j * n + j]);
            for (x, y) in ri.iter().zip(rj) {
                v -= x * y;
            }
            a[i * n + j] = v * inv;
        }
        for k in (j + 1)..n {
            a[j * n + k] = 0.0;
        }
    }
    Some(bumped)
}

/// Solves `L Lᵀ x = b` in place (`l` from [`cholesky`]).
pub fn cholesky_solve(n: usize, l: &[f64], x: &mut [f64]) {
    for i in 0..n {
        let mut v = x[i];
        for k in 0..i {
            v -= l[i * n + k] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = x[i];
        for k in (i + 1)..n {
            v -= l[k * n + i] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
}

fn to_dmatrix(n: usize, a: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(n, n, &a[..n * n])
}

/// SVD `a = U diag(σ) Vᵀ`; `u`, `v` row-major. Returns false if it did not converge or is not finite.
pub fn svd(n: usize, a: &[f64], u: &mut [f64], sigma: &mut [f64], v: &mut [f64]) -> bool {
    let m = to_dmatrix(n, a);
    let Some(d) = nalgebra::linalg::SVD::try_new(m, true, true, f64::EPSILON, 1000) else {
        return false;
    };
    let (Some(uu), Some(vt)) = (d.u, d.v_t) else {
        return false;
    };
    for i in 0..n {
        sigma[i] = d.singular_values[i];
        for j in 0..n {
            u[i * n + j] = uu[(i, j)];
            v[i * n + j] = vt[(j, i)];
        }
    }
    sigma[..n].iter().all(|s| s.is_finite())
}

/// Smallest eigenvalue of the symmetric matrix `a` (NaN if not finite).
pub fn min_eigenvalue(n: usize, a: &[f64]) -> f64 {
    if n == 0 {
        return f64::INFINITY;
    }
    if n == 1 {
        return a[0];
    }
    if a[..n * n].iter().any(|x| !x.is_finite()) {
        return f64::NAN;
    }
    let m = to_dmatrix(n, a);
    match nalgebra::linalg::SymmetricEigen::try_new(m, f64::EPSILON, 1000) {
        Some(e) => e.eigenvalues.iter().copied().fold(f64::INFINITY, f64::min),
        None => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(n: usize) -> Vec<f64> {
        let mut b = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                b[i * n + j] = ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4;
            }
        }
        let mut bt = vec![0.0; n * n];
        transpose(n, &b, &mut bt);
        let mut a = vec![0.0; n * n];
        matmul(n, &b, &bt, &mut a);
        for i in 0..n {
            a[i * n + i] += 0.5;
        }
        a
    }

    #[test]
    fn cholesky_solves() {
        let n = 7;
        let a = spd(n);
        let mut l = a.clone();
        assert!(cholesky(n, &mut l));
        let xs: Vec<f64> = (0..n).map(|i| i as f64 - 2.0).collect();
        let mut b = vec![0.0; n];
        for i in 0..n {
            b[i] = (0..n).map(|j| a[i * n + j] * xs[j]).sum();
        }
        cholesky_solve(n, &l, &mut b);
        for i in 0..n {
            assert!((b[i] - xs[i]).abs() < 1e-12);
        }
        let mut neg = a.clone();
        neg[0] = -1.0;
        assert!(!cholesky(n, &mut neg));
        let mut neg = a;
        neg[0] = -1.0;
        assert_eq!(cholesky_regularized(n, &mut neg, 1e-13, 1.0), Some(1));
    }

    #[test]
    fn svd_reconstructs() {
        let n = 5;
        let a: Vec<f64> = (0..n * n).map(|k| ((k * 13) % 7) as f64 - 3.0).collect();
        let (mut u, mut s, mut v) = (vec![0.0; n * n], vec![0.0; n], vec![0.0; n * n]);
        assert!(svd(n, &a, &mut u, &mut s, &mut v));
        for i in 0..n {
            for j in 0..n {
                let r: f64 = (0..n).map(|k| u[i * n + k] * s[k] * v[j * n + k]).sum();
                assert!((r - a[i * n + j]).abs() < 1e-12);
            }
        }
        let e = min_eigenvalue(n, &spd(n));
        assert!(e > 0.0);
    }
}
