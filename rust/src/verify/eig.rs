//! The eigenvalue kernels of the verification: extreme eigenvalues of a symmetric matrix
//! (Householder tridiagonalisation, then Sturm-sequence trisection, which always terminates) and
//! the spectral radius of a general square matrix (real Schur form, bounded iterations).
//!
//! Both refuse nothing: a matrix that is not finite, or a Schur iteration that does not converge,
//! gives the value that fails the check (−∞ for λ_min/‖M‖₂, +∞ for a spectral radius).

use nalgebra::linalg::Schur;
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
    // the lower triangle, scaled, mirrored into a column-major work array
    let mut a = vec![0.0; n * n];
    for j in 0..n {
        for i in j..n {
            let v = m[(i, j)] / amax;
            a[j * n + i] = v;
            a[i * n + j] = v;
        }
    }
    let (d, e) = tridiagonalize(&mut a, n);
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

/// (diagonal, off-diagonal) of a tridiagonal matrix orthogonally similar to the symmetric `a`
/// (n × n, column-major, both triangles; destroyed) by Householder reflections, eigenvalues only
/// (the reflections are not kept): for column k, v = x + sign(x₀)‖x‖e₁ of its part x below the
/// diagonal (scaled by max |x_i|), p = β A₂₂ v, w = p − (β/2)(pᵀv) v, A₂₂ ← A₂₂ − v wᵀ − w vᵀ on
/// the whole square (the updates run down contiguous columns).
fn tridiagonalize(a: &mut [f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut d = vec![0.0; n];
    let mut e = vec![0.0; n.saturating_sub(1)];
    let mut v = vec![0.0; n];
    let mut w = vec![0.0; n];
    for k in 0..n.saturating_sub(2) {
        let m = n - k - 1;
        let (o, c) = (k + 1, k * n + k + 1); // A₂₂ = a[o.., o..]; x = a[c..c + m]
        d[k] = a[k * n + k];
        let x = &a[c..c + m];
        let tmax = x[1..].iter().fold(0.0_f64, |a, t| a.max(t.abs()));
        if tmax == 0.0 {
            e[k] = x[0]; // already tridiagonal in this column
            continue;
        }
        // the reflector of x / s, s = max |x_i| (the same reflection; no under- or overflow in
        // the squares: vᵀv >= 1, so β <= 2)
        let sc = x[0].abs().max(tmax);
        let v = &mut v[..m];
        for (vi, xi) in v.iter_mut().zip(x) {
            *vi = xi / sc;
        }
        let tail: f64 = v[1..].iter().map(|t| t * t).sum();
        let norm = (v[0] * v[0] + tail).sqrt();
        let alpha = if v[0] >= 0.0 { -norm } else { norm };
        e[k] = alpha * sc;
        v[0] -= alpha;
        let beta = 2.0 / (v[0] * v[0] + tail);
        let w = &mut w[..m];
        w.fill(0.0);
        for j in 0..m {
            let vj = beta * v[j];
            let col = &a[(o + j) * n + o..(o + j) * n + n];
            for (wi, aij) in w.iter_mut().zip(col) {
                *wi += aij * vj;
            }
        }
        let kk = 0.5 * beta * w.iter().zip(v.iter()).map(|(p, q)| p * q).sum::<f64>();
        for (wi, vi) in w.iter_mut().zip(v.iter()) {
            *wi -= kk * vi;
        }
        for j in 0..m {
            let (vj, wj) = (v[j], w[j]);
            let col = &mut a[(o + j) * n + o..(o + j) * n + n];
            for ((aij, vi), wi) in col.iter_mut().zip(v.iter()).zip(w.iter()) {
                *aij -= vi * wj + wi * vj;
            }
        }
    }
    if n >= 2 {
        d[n - 2] = a[(n - 2) * n + n - 2];
        e[n - 2] = a[(n - 2) * n + n - 1];
    }
    d[n - 1] = a[(n - 1) * n + n - 1];
    (d, e)
}

/// Number of eigenvalues of the symmetric tridiagonal `T(d, e)` that are `< x` (Sturm count by
/// the pivots of the LDLᵀ factorisation of `T − x I`; a zero pivot is replaced by `−pivmin`): the
/// one-point form of [`count_below4`], kept for the tests' reference bisection.
#[cfg(test)]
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

/// Sturm counts of `T(d, e) − x I` at the four points `x` at once (four independent recurrences in
/// one loop: the divisions of one do not wait for those of the others); each as [`count_below`].
fn count_below4(d: &[f64], e2: &[f64], x: [f64; 4], pivmin: f64) -> [usize; 4] {
    let mut count = [0usize; 4];
    let mut q = [0.0_f64; 4];
    for i in 0..d.len() {
        for j in 0..4 {
            let mut qj = if i == 0 { d[0] - x[j] } else { d[i] - x[j] - e2[i - 1] / q[j] };
            if qj.abs() < pivmin {
                qj = -pivmin;
            }
            count[j] += usize::from(qj < 0.0);
            q[j] = qj;
        }
    }
    count
}

/// (λ_min, λ_max) of the symmetric tridiagonal matrix with diagonal `d` (n ≥ 1) and off-diagonal
/// `e` (n − 1), by trisection on Gershgorin's interval to an absolute width of ≈ 2 ε ‖T‖: per
/// step both intervals are cut in three by two Sturm counts each, the four counts run together
/// ([`count_below4`]); the same bracketing as bisection (the smallest x with count_below(x) ≥ k,
/// k = 1 and n), in log₃ instead of log₂ steps.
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
    // bracket [lo, hi] of the k-th smallest eigenvalue (k = 1 and n): count_below(lo) < k <= count_below(hi)
    let k = [1, n];
    let mut br = [(glo, ghi), (glo, ghi)];
    let mut open = [true, true];
    for _ in 0..200 {
        let mut x = [0.0; 4];
        for (j, (lo, hi)) in br.iter().enumerate() {
            let t = (hi - lo) / 3.0;
            x[2 * j] = lo + t;
            x[2 * j + 1] = hi - t;
        }
        for j in 0..2 {
            let (lo, hi) = br[j];
            // a cut not strictly inside (lo < a <= b < hi): the bracket is as narrow as it gets
            if open[j] && (hi - lo <= width || !(lo < x[2 * j] && x[2 * j] <= x[2 * j + 1] && x[2 * j + 1] < hi)) {
                open[j] = false;
            }
        }
        if !open[0] && !open[1] {
            break;
        }
        let c = count_below4(d, &e2, x, pivmin);
        for j in 0..2 {
            if !open[j] {
                continue;
            }
            let (a, b) = (x[2 * j], x[2 * j + 1]);
            br[j] = if c[2 * j] >= k[j] {
                (br[j].0, a)
            } else if c[2 * j + 1] >= k[j] {
                (a, b)
            } else {
                (b, br[j].1)
            };
        }
    }
    (0.5 * (br[0].0 + br[0].1), 0.5 * (br[1].0 + br[1].1))
}

/// max |λ| of the square matrix `a`; `+∞` if an entry is not finite or neither the QR iteration
/// below (30·max(10, n) iterations per eigenvalue, exceptional shifts every 10) nor nalgebra's
/// real Schur decomposition (1000·n iterations) converges: never stable.
///
/// Eigenvalues only, on one row-major work array: balancing (EISPACK `balanc`), reduction to upper
/// Hessenberg form by stabilised elementary similarity transformations (`elmhes`), then the
/// Francis double-shift QR iteration without accumulating transformations (`hqr`).
pub fn spectral_radius(a: DMatrix<f64>) -> f64 {
    let n = a.nrows();
    if n == 0 {
        return 0.0;
    }
    if a.iter().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    // divided by its largest |entry| (the iteration's squares stay in range for any finite a), the
    // radius scaled back
    let amax = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if amax == 0.0 {
        return 0.0;
    }
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = a[(i, j)] / amax;
        }
    }
    balance(&mut h, n);
    hessenberg(&mut h, n);
    match hqr(&mut h, n) {
        Some(r) if r.is_finite() => r * amax,
        // rare slow convergence (one LFT closed loop of the benches' 350 steps): nalgebra's real
        // Schur decomposition, itself bounded
        _ => match Schur::try_new(a / amax, f64::EPSILON, 1000 * n) {
            Some(sch) => {
                let r = sch.complex_eigenvalues().iter().fold(0.0_f64, |m, z| m.max(z.norm()));
                if r.is_finite() {
                    r * amax
                } else {
                    f64::INFINITY
                }
            }
            None => f64::INFINITY,
        },
    }
}

/// The lower Cholesky factor of the symmetric `a` (lower triangle read), as LAPACK's unblocked
/// `potrf` decides it: refused only where a pivot is `<= 0`, so a NaN pivot is not refused (numpy's
/// `cholesky` on OpenBLAS behaves so, and the numpy reference's reasons follow it; the NaN then
/// fails every later check).
pub fn cholesky(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let mut l = DMatrix::zeros(n, n);
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d <= 0.0 {
            return None;
        }
        let ljj = d.sqrt();
        l[(j, j)] = ljj;
        for i in (j + 1)..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / ljj;
        }
    }
    Some(l)
}

/// Solves `L Lᵀ y = b` for the factor `l` of [`cholesky`].
pub fn cholesky_solve(l: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let n = l.nrows();
    let mut y = b.clone();
    for c in 0..y.ncols() {
        for i in 0..n {
            let mut s = y[(i, c)];
            for k in 0..i {
                s -= l[(i, k)] * y[(k, c)];
            }
            y[(i, c)] = s / l[(i, i)];
        }
        for i in (0..n).rev() {
            let mut s = y[(i, c)];
            for k in (i + 1)..n {
                s -= l[(k, i)] * y[(k, c)];
            }
            y[(i, c)] = s / l[(i, i)];
        }
    }
    y
}

/// Diagonal similarity scaling by powers of 2 that balances row and column norms (EISPACK balanc).
fn balance(a: &mut [f64], n: usize) {
    const RADIX: f64 = 2.0;
    let sqrdx = RADIX * RADIX;
    let mut done = false;
    let mut sweeps = 0;
    while !done && sweeps < 100 {
        sweeps += 1;
        done = true;
        for i in 0..n {
            let (mut r, mut c) = (0.0_f64, 0.0_f64);
            for j in 0..n {
                if j != i {
                    c += a[j * n + i].abs();
                    r += a[i * n + j].abs();
                }
            }
            if c != 0.0 && r != 0.0 {
                let mut g = r / RADIX;
                let mut f = 1.0;
                let s = c + r;
                while c < g {
                    f *= RADIX;
                    c *= sqrdx;
                }
                g = r * RADIX;
                while c > g {
                    f /= RADIX;
                    c /= sqrdx;
                }
                if (c + r) / f < 0.95 * s {
                    done = false;
                    let g = 1.0 / f;
                    for j in 0..n {
                        a[i * n + j] *= g;
                    }
                    for j in 0..n {
                        a[j * n + i] *= f;
                    }
                }
            }
        }
    }
}

/// Upper Hessenberg form by Gaussian elimination with partial pivoting (EISPACK elmhes); the
/// entries below the subdiagonal are set to zero.
fn hessenberg(a: &mut [f64], n: usize) {
    for m in 1..n.saturating_sub(1) {
        let mut x = 0.0_f64;
        let mut i = m;
        for j in m..n {
            if a[j * n + m - 1].abs() > x.abs() {
                x = a[j * n + m - 1];
                i = j;
            }
        }
        if i != m {
            for j in (m - 1)..n {
                a.swap(i * n + j, m * n + j);
            }
            for j in 0..n {
                a.swap(j * n + i, j * n + m);
            }
        }
        if x != 0.0 {
            for i in (m + 1)..n {
                let mut y = a[i * n + m - 1];
                if y != 0.0 {
                    y /= x;
                    a[i * n + m - 1] = y;
                    for j in m..n {
                        a[i * n + j] -= y * a[m * n + j];
                    }
                    for j in 0..n {
                        a[j * n + m] += y * a[j * n + i];
                    }
                }
            }
        }
    }
    for i in 2..n {
        for j in 0..(i - 1) {
            a[i * n + j] = 0.0;
        }
    }
}

/// max |λ| of the upper Hessenberg `a` (destroyed) by EISPACK's hqr; None if an eigenvalue needs
/// more than 30·max(10, n) iterations.
fn hqr(a: &mut [f64], n: usize) -> Option<f64> {
    // 1-based indexing as in the original, a(i, j) = a[(i-1) n + j-1]
    let ix = |i: usize, j: usize| (i - 1) * n + (j - 1);
    let mut anorm = 0.0_f64;
    for i in 1..=n {
        for j in i.saturating_sub(1).max(1)..=n {
            anorm += a[ix(i, j)].abs();
        }
    }
    let mut radius = 0.0_f64;
    let mut nn = n;
    let mut t = 0.0_f64;
    let sign = |a: f64, b: f64| if b >= 0.0 { a.abs() } else { -a.abs() };
    while nn >= 1 {
        let mut its = 0;
        loop {
            let mut l = nn;
            while l >= 2 {
                let mut s = a[ix(l - 1, l - 1)].abs() + a[ix(l, l)].abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a[ix(l, l - 1)].abs() + s == s {
                    a[ix(l, l - 1)] = 0.0;
                    break;
                }
                l -= 1;
            }
            let mut x = a[ix(nn, nn)];
            if l == nn {
                radius = radius.max((x + t).abs());
                nn -= 1;
                break;
            }
            let mut y = a[ix(nn - 1, nn - 1)];
            let mut w = a[ix(nn, nn - 1)] * a[ix(nn - 1, nn)];
            if l == nn - 1 {
                let p = 0.5 * (y - x);
                let q = p * p + w;
                let z = q.abs().sqrt();
                x += t;
                if q >= 0.0 {
                    let z = p + sign(z, p);
                    let w1 = x + z;
                    let w2 = if z != 0.0 { x - w / z } else { w1 };
                    radius = radius.max(w1.abs()).max(w2.abs());
                } else {
                    radius = radius.max((x + p).hypot(z));
                }
                nn -= 2;
                break;
            }
            if its == 30 * n.max(10) {
                return None;
            }
            if its > 0 && its % 10 == 0 {
                t += x;
                for i in 1..=nn {
                    a[ix(i, i)] -= x;
                }
                let s = a[ix(nn, nn - 1)].abs() + a[ix(nn - 1, nn - 2)].abs();
                x = 0.75 * s;
                y = x;
                w = -0.4375 * s * s;
            }
            its += 1;
            let mut m = nn - 2;
            let (mut p, mut q, mut r);
            loop {
                let z = a[ix(m, m)];
                let r0 = x - z;
                let s0 = y - z;
                p = (r0 * s0 - w) / a[ix(m + 1, m)] + a[ix(m, m + 1)];
                q = a[ix(m + 1, m + 1)] - z - r0 - s0;
                r = a[ix(m + 2, m + 1)];
                let s = p.abs() + q.abs() + r.abs();
                p /= s;
                q /= s;
                r /= s;
                if m == l {
                    break;
                }
                let u = a[ix(m, m - 1)].abs() * (q.abs() + r.abs());
                let v = p.abs() * (a[ix(m - 1, m - 1)].abs() + z.abs() + a[ix(m + 1, m + 1)].abs());
                if u + v == v {
                    break;
                }
                m -= 1;
            }
            for i in (m + 2)..=nn {
                a[ix(i, i - 2)] = 0.0;
                if i != m + 2 {
                    a[ix(i, i - 3)] = 0.0;
                }
            }
            let mut k = m;
            while k < nn {
                if k != m {
                    p = a[ix(k, k - 1)];
                    q = a[ix(k + 1, k - 1)];
                    r = if k != nn - 1 { a[ix(k + 2, k - 1)] } else { 0.0 };
                    x = p.abs() + q.abs() + r.abs();
                    if x != 0.0 {
                        p /= x;
                        q /= x;
                        r /= x;
                    }
                }
                let s = sign((p * p + q * q + r * r).sqrt(), p);
                if s != 0.0 {
                    if k == m {
                        if l != m {
                            a[ix(k, k - 1)] = -a[ix(k, k - 1)];
                        }
                    } else {
                        a[ix(k, k - 1)] = -s * x;
                    }
                    p += s;
                    x = p / s;
                    y = q / s;
                    let z = r / s;
                    q /= p;
                    r /= p;
                    // rows k, k + 1 (, k + 2), columns k..=nn: three slices, one pass
                    let (head, rest) = a.split_at_mut(k * n);
                    let r0 = &mut head[(k - 1) * n + k - 1..(k - 1) * n + nn];
                    let (r1, r2) = rest.split_at_mut(n);
                    let r1 = &mut r1[k - 1..nn];
                    if k != nn - 1 {
                        let r2 = &mut r2[k - 1..nn];
                        for ((a0, a1), a2) in r0.iter_mut().zip(r1.iter_mut()).zip(r2.iter_mut()) {
                            let pp = *a0 + q * *a1 + r * *a2;
                            *a2 -= pp * z;
                            *a1 -= pp * y;
                            *a0 -= pp * x;
                        }
                    } else {
                        for (a0, a1) in r0.iter_mut().zip(r1.iter_mut()) {
                            let pp = *a0 + q * *a1;
                            *a1 -= pp * y;
                            *a0 -= pp * x;
                        }
                    }
                    // columns k, k + 1 (, k + 2), rows l..=min(nn, k + 3)
                    let mmin = if nn < k + 3 { nn } else { k + 3 };
                    let rows = a.chunks_exact_mut(n).skip(l - 1).take(mmin + 1 - l);
                    if k != nn - 1 {
                        for row in rows {
                            let c = &mut row[k - 1..k + 2];
                            let pp = x * c[0] + y * c[1] + z * c[2];
                            c[2] -= pp * r;
                            c[1] -= pp * q;
                            c[0] -= pp;
                        }
                    } else {
                        for row in rows {
                            let c = &mut row[k - 1..k + 1];
                            let pp = x * c[0] + y * c[1];
                            c[1] -= pp * q;
                            c[0] -= pp;
                        }
                    }
                }
                k += 1;
            }
            if l >= nn - 1 {
                break; // cannot happen: l < nn - 1 here; kept as the original's loop condition
            }
        }
    }
    Some(radius)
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
        // a column whose part below the diagonal squares to a subnormal: finite, the diagonal's ratio
        let mut tiny = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, -0.5, 2.0]));
        tiny[(2, 0)] = 1e-160;
        tiny[(0, 2)] = 1e-160;
        assert!((min_eig_ratio(&tiny) - (-0.25)).abs() < 1e-15);
    }

    /// The bisection `extreme_eigenvalues` did before the trisection: the k-th smallest eigenvalue
    /// to the same width.
    fn bisection(d: &[f64], e: &[f64], k: usize) -> f64 {
        let n = d.len();
        let e2: Vec<f64> = e.iter().map(|v| v * v).collect();
        let (mut glo, mut ghi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..n {
            let r = if i > 0 { e[i - 1].abs() } else { 0.0 } + if i + 1 < n { e[i].abs() } else { 0.0 };
            glo = glo.min(d[i] - r);
            ghi = ghi.max(d[i] + r);
        }
        let tnorm = glo.abs().max(ghi.abs());
        let pivmin = f64::MIN_POSITIVE * e2.iter().fold(1.0_f64, |a, v| a.max(*v));
        let width = 2.0 * f64::EPSILON * tnorm + pivmin;
        let (mut lo, mut hi) = (glo - width, ghi + width);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if hi - lo <= width || mid <= lo || mid >= hi {
                break;
            }
            if count_below(d, &e2, mid, pivmin) >= k {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn min_eig_ratio_agrees_with_nalgebra_eigenvalues() {
        let mut seed = 4242u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for n in 2..=26 {
            for scale in [1e-5, 1.0, 1e5] {
                let b = DMatrix::from_fn(n, n, |_, _| rnd() * scale);
                let mut s = &b + b.transpose();
                if n > 4 {
                    // a block already tridiagonal in its first columns, and a near-singular direction
                    for i in 3..n {
                        s[(i, 0)] = 0.0;
                        s[(0, i)] = 0.0;
                    }
                }
                let ev = s.clone().symmetric_eigenvalues();
                let lo = ev.iter().fold(f64::INFINITY, |a, v| a.min(*v));
                let nrm = ev.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
                let got = min_eig_ratio(&s);
                assert!((got - lo / nrm).abs() < 1e-13, "{n} {scale}: {got} {}", lo / nrm);
            }
        }
    }

    #[test]
    fn trisection_agrees_with_bisection() {
        let mut seed = 777u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for n in 1..=30 {
            for scale in [1e-6, 1.0, 1e6] {
                let d: Vec<f64> = (0..n).map(|_| rnd() * scale).collect();
                let mut e: Vec<f64> = (0..n - 1).map(|_| rnd() * scale).collect();
                if n > 3 {
                    e[n / 2] = 0.0; // a split: repeated and clustered eigenvalues
                }
                let (lo, hi) = extreme_eigenvalues(&d, &e);
                let tn = d.iter().chain(&e).fold(0.0_f64, |a, v| a.max(v.abs())) * 3.0;
                assert!((lo - bisection(&d, &e, 1)).abs() <= 4.0 * f64::EPSILON * tn, "{n} {scale}");
                assert!((hi - bisection(&d, &e, n)).abs() <= 4.0 * f64::EPSILON * tn, "{n} {scale}");
            }
        }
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
        assert_eq!(spectral_radius(DMatrix::from_element(1, 1, -0.7)), 0.7);
    }

    #[test]
    fn spectral_radius_agrees_with_nalgebra_schur_on_many_matrices() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for n in 1..=12 {
            for scale in [1e-3, 1.0, 1e3] {
                let a = DMatrix::from_fn(n, n, |_, _| rnd() * scale);
                let want = nalgebra::linalg::Schur::new(a.clone())
                    .complex_eigenvalues()
                    .iter()
                    .fold(0.0_f64, |m, z| m.max(z.norm()));
                let got = spectral_radius(a);
                assert!((got - want).abs() <= 1e-12 * want.max(1e-300), "{n} {scale}: {got} {want}");
            }
        }
        // a Jordan-like block and a rotation with a zero diagonal
        let mut j = DMatrix::<f64>::identity(4, 4) * 0.5;
        for i in 0..3 {
            j[(i, i + 1)] = 1.0;
        }
        assert!((spectral_radius(j) - 0.5).abs() < 1e-3);
        let r = DMatrix::from_row_slice(2, 2, &[0.0, -2.0, 2.0, 0.0]);
        assert!((spectral_radius(r) - 2.0).abs() < 1e-15);
        // a huge finite matrix: finite radius, scaled back
        let big = DMatrix::from_row_slice(2, 2, &[3e306, 0.0, 0.0, -5e306]);
        assert!((spectral_radius(big) / 5e306 - 1.0).abs() < 1e-15);
    }

    #[test]
    fn cholesky_refuses_non_positive_pivots_only() {
        let a = DMatrix::from_row_slice(3, 3, &[4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0]);
        let l = cholesky(&a).unwrap();
        assert!((&l * l.transpose() - &a).abs().max() < 1e-15);
        let b = DMatrix::from_row_slice(3, 1, &[1.0, -2.0, 0.5]);
        let y = cholesky_solve(&l, &b);
        assert!((&a * y - b).abs().max() < 1e-14);
        let mut c = a.clone();
        c[(2, 2)] = 0.0;
        assert!(cholesky(&c).is_none());
        assert!(cholesky(&DMatrix::from_element(2, 2, f64::NAN)).is_some());
    }
}
