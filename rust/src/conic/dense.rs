//! Small dense kernels on row-major square buffers (`n × n`, `a[i * n + j]`): products,
//! Cholesky with regularisation, triangular solves, and the two spectral decompositions the PSD
//! cone needs (SVD for the Nesterov–Todd scaling, symmetric eigenvalues for the step length).
//!
//! The products and the factorisations work in caller-owned buffers; the decompositions go
//! through nalgebra's Golub–Kahan SVD and symmetric QR (they allocate their own work space).

use nalgebra::DMatrix;

/// `c = a · b` for `n × n` row-major buffers (panics if a buffer is shorter than `n²`, which
/// the cones' own work space never is).
pub fn matmul(n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    matmul_rect(n, n, n, a, b, c)
}

/// `c = a · b` with `a` (`m × k`), `b` (`k × n`), `c` (`m × n`), all row-major and contiguous.
///
/// A register-blocked kernel for the small sizes of the PSD blocks (a row of `c` in blocks of 8
/// columns held in two 256-bit registers across the whole `k` loop): AVX2 + FMA when the CPU has
/// them (detected at run time), portable loops otherwise. No allocation, no packing.
pub fn matmul_rect(m: usize, k: usize, n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n, "matmul_rect: buffers too short");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports AVX2 and FMA (checked above); the buffer sizes are checked
            // above and the kernel reads a[..m·k], b[..k·n] and writes c[..m·n] only.
            unsafe { matmul_avx2(m, k, n, a, b, c) };
            return;
        }
    }
    matmul_portable(m, k, n, a, b, c);
}

fn matmul_portable(m: usize, k: usize, n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    for i in 0..m {
        let ci = &mut c[i * n..(i + 1) * n];
        ci.fill(0.0);
        for l in 0..k {
            let ail = a[i * k + l];
            if ail == 0.0 {
                continue;
            }
            for (cij, blj) in ci.iter_mut().zip(&b[l * n..(l + 1) * n]) {
                *cij += ail * blj;
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn matmul_avx2(m: usize, k: usize, n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    let (ap, bp, cp) = (a.as_ptr(), b.as_ptr(), c.as_mut_ptr());
    // four rows of c at a time (one row's two chains waited on the multiply-add latency at every
    // l), then the rows left one at a time
    let b_row = |l: usize| bp.add(l * n);
    let mut i = 0;
    while i + 4 <= m {
        let out = [cp.add(i * n), cp.add((i + 1) * n), cp.add((i + 2) * n), cp.add((i + 3) * n)];
        rows_times_rows_avx2(k, |l| (ap.add(i * k + l), k), b_row, out, 0, n);
        i += 4;
    }
    while i < m {
        rows_times_rows_avx2(k, |l| (ap.add(i * k + l), k), b_row, [cp.add(i * n)], 0, n);
        i += 1;
    }
}

/// `out[r][j] = Σ_{l < len} a_lr·B_l[j]` for the `R` output rows (`R` = 1 or 4) and the columns
/// `lo ≤ j < hi`, with `(p, d) = s(l)` and `a_lr = p[r·d]`, `B_l` the row at `b_row(l)`: the
/// register tile of [`matmul_rect`] and of `cones::kernels::upper_gathered_product`, which differ
/// only in where the scalars `a_lr` (a row of `a`: `d = k`; a gathered column: `d = 1`) and the
/// rows `B_l` are. Columns go eight at a time (2R accumulator chains), then four, then
/// one; every entry is the chain of fused multiply-adds over `l = 0, 1, …` in that order, so the
/// same bits in every tail and for every `R`.
///
/// # Safety
/// AVX2 and FMA must be present; for every `l < len` and `r < R`, `s(l).0 + r·s(l).1` must be
/// readable and `b_row(l)` valid for reads of `hi` entries; each `out[r]` valid for writes at
/// `lo..hi`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn rows_times_rows_avx2<const R: usize>(
    len: usize,
    s: impl Fn(usize) -> (*const f64, usize),
    b_row: impl Fn(usize) -> *const f64,
    out: [*mut f64; R],
    lo: usize,
    hi: usize,
) {
    use std::arch::x86_64::*;
    let mut j = lo;
    while j + 8 <= hi {
        let mut acc = [[_mm256_setzero_pd(); 2]; R];
        for l in 0..len {
            let row = b_row(l).add(j);
            let (b0, b1) = (_mm256_loadu_pd(row), _mm256_loadu_pd(row.add(4)));
            let (sp, stride) = s(l);
            for (r, ar) in acc.iter_mut().enumerate() {
                let v = _mm256_set1_pd(*sp.add(r * stride));
                ar[0] = _mm256_fmadd_pd(v, b0, ar[0]);
                ar[1] = _mm256_fmadd_pd(v, b1, ar[1]);
            }
        }
        for (o, ar) in out.iter().zip(&acc) {
            _mm256_storeu_pd(o.add(j), ar[0]);
            _mm256_storeu_pd(o.add(j + 4), ar[1]);
        }
        j += 8;
    }
    if j + 4 <= hi {
        let mut acc = [_mm256_setzero_pd(); R];
        for l in 0..len {
            let b0 = _mm256_loadu_pd(b_row(l).add(j));
            let (sp, stride) = s(l);
            for (r, ar) in acc.iter_mut().enumerate() {
                *ar = _mm256_fmadd_pd(_mm256_set1_pd(*sp.add(r * stride)), b0, *ar);
            }
        }
        for (o, ar) in out.iter().zip(&acc) {
            _mm256_storeu_pd(o.add(j), *ar);
        }
        j += 4;
    }
    while j < hi {
        let mut acc = [0.0f64; R];
        for l in 0..len {
            let bl = *b_row(l).add(j);
            let (sp, stride) = s(l);
            for (r, ar) in acc.iter_mut().enumerate() {
                *ar = (*sp.add(r * stride)).mul_add(bl, *ar);
            }
        }
        for (o, ar) in out.iter().zip(&acc) {
            *o.add(j) = *ar;
        }
        j += 1;
    }
}

/// Reference `c = a · b` (plain loops), for the tests.
#[cfg(test)]
pub fn matmul_plain(n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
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

/// `Σ xᵢyᵢ` in four interleaved partial sums (lanes the compiler can vectorise; one serial
/// chain of `v -= x·y` waits a full multiply-add latency per entry), then the tail.
#[inline(always)]
fn dot_lanes(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    let (xs, ys) = (&x[..n], &y[..n]);
    let mut acc = [0.0f64; 4];
    let (xc, yc) = (xs.chunks_exact(4), ys.chunks_exact(4));
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (a, b) in xc.zip(yc) {
        for l in 0..4 {
            acc[l] += a[l] * b[l];
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (a, b) in xr.iter().zip(yr) {
        s += a * b;
    }
    s
}

/// AVX2 present (detected at run time, cached by the standard library)?
#[inline]
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Cholesky with dynamic regularisation: a pivot `d ≤ eps` is replaced by `delta`.
/// Returns the number of replaced pivots, or `None` if a pivot is not finite (or `≤ 0` with
/// `delta == 0`).
///
/// With AVX2 the same code is compiled for it (the four lanes of [`dot_lanes`] in one 256-bit
/// register instead of two 128-bit ones); FMA is not enabled, so every product and sum is
/// rounded as in the portable build: the same bits.
pub fn cholesky_regularized(n: usize, a: &mut [f64], eps: f64, delta: f64) -> Option<usize> {
    #[cfg(target_arch = "x86_64")]
    {
        if avx2() {
            // SAFETY: AVX2 is present (checked); the body is the safe code below.
            return unsafe { cholesky_regularized_avx2(n, a, eps, delta) };
        }
    }
    cholesky_regularized_body(n, a, eps, delta)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn cholesky_regularized_avx2(n: usize, a: &mut [f64], eps: f64, delta: f64) -> Option<usize> {
    cholesky_regularized_body(n, a, eps, delta)
}

#[inline(always)]
fn cholesky_regularized_body(n: usize, a: &mut [f64], eps: f64, delta: f64) -> Option<usize> {
    let mut bumped = 0;
    for j in 0..n {
        let rj = &a[j * n..j * n + j];
        let d = a[j * n + j] - dot_lanes(rj, rj);
        if !d.is_finite() {
            return None;
        }
        let d = if d <= eps {
            if delta > 0.0 {
                bumped += 1;
                delta
            } else {
                return None;
            }
        } else {
            d
        };
        let ljj = d.sqrt();
        a[j * n + j] = ljj;
        let inv = 1.0 / ljj;
        for i in (j + 1)..n {
            let v = a[i * n + j] - dot_lanes(&a[i * n..i * n + j], &a[j * n..j * n + j]);
            a[i * n + j] = v * inv;
        }
        for k in (j + 1)..n {
            a[j * n + k] = 0.0;
        }
    }
    Some(bumped)
}

/// Cholesky with symmetric (diagonal) pivoting, `Pᵀ A P = L Lᵀ`: the largest remaining diagonal
/// entry of the Schur complement is the next pivot (so a numerically rank-deficient positive
/// semidefinite `A` is factored in its well-determined part first), and a pivot `d ≤ eps` is
/// replaced by `delta`. `a` (row-major, symmetric) becomes `L` in its lower triangle; `perm[k]`
/// is the row of `A` of the k-th pivot. Returns the number of replaced pivots, or `None` if a
/// pivot is not finite. The fallback of the normal equations when the plain factorisation's
/// directions stay inaccurate ([`super::kkt`]).
pub fn cholesky_pivoted(n: usize, a: &mut [f64], perm: &mut [usize], eps: f64, delta: f64) -> Option<usize> {
    for (k, p) in perm.iter_mut().enumerate().take(n) {
        *p = k;
    }
    let mut bumped = 0;
    for j in 0..n {
        let mut p = j;
        for k in (j + 1)..n {
            if a[k * n + k] > a[p * n + p] {
                p = k;
            }
        }
        if p != j {
            for k in 0..n {
                a.swap(j * n + k, p * n + k);
            }
            for k in 0..n {
                a.swap(k * n + j, k * n + p);
            }
            perm.swap(j, p);
        }
        let mut d = a[j * n + j];
        if !d.is_finite() {
            return None;
        }
        if d <= eps {
            d = delta;
            bumped += 1;
        }
        let ljj = d.sqrt();
        a[j * n + j] = ljj;
        let inv = 1.0 / ljj;
        for i in (j + 1)..n {
            a[i * n + j] *= inv;
        }
        for i in (j + 1)..n {
            let lij = a[i * n + j];
            if lij == 0.0 {
                continue;
            }
            for k in (j + 1)..=i {
                a[i * n + k] -= lij * a[k * n + j];
            }
        }
        // keep the trailing block symmetric (the pivot search and swaps read both triangles)
        for i in (j + 1)..n {
            for k in (j + 1)..i {
                a[k * n + i] = a[i * n + k];
            }
        }
        for k in (j + 1)..n {
            a[j * n + k] = 0.0;
        }
    }
    Some(bumped)
}

/// Solves `A x = b` in place with the factor of [`cholesky_pivoted`] (`work`: length `n`).
pub fn cholesky_pivoted_solve(n: usize, l: &[f64], perm: &[usize], x: &mut [f64], work: &mut [f64]) {
    for k in 0..n {
        work[k] = x[perm[k]];
    }
    cholesky_solve(n, l, &mut work[..n]);
    for k in 0..n {
        x[perm[k]] = work[k];
    }
}

/// Solves `L Lᵀ x = b` in place (`l` from [`cholesky`]).
///
/// The sums run over zipped slices (row `i` of `L`, then its column `i` by steps of `n`) in the
/// order of the plain loops, without a bounds check per term. Compiled for AVX2 when present,
/// without FMA (the same bits, as [`cholesky_regularized`]).
pub fn cholesky_solve(n: usize, l: &[f64], x: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if avx2() {
            // SAFETY: AVX2 is present (checked); the body is the safe code below.
            unsafe { cholesky_solve_avx2(n, l, x) };
            return;
        }
    }
    cholesky_solve_body(n, l, x)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn cholesky_solve_avx2(n: usize, l: &[f64], x: &mut [f64]) {
    cholesky_solve_body(n, l, x)
}

#[inline(always)]
fn cholesky_solve_body(n: usize, l: &[f64], x: &mut [f64]) {
    let (l, x) = (&l[..n * n], &mut x[..n]);
    for i in 0..n {
        let (head, tail) = x.split_at_mut(i);
        tail[0] = (tail[0] - dot_lanes(&l[i * n..i * n + i], head)) / l[i * n + i];
    }
    for i in (0..n).rev() {
        let (head, tail) = x.split_at_mut(i + 1);
        let mut v = head[i];
        for (lki, xk) in l[i * n + i..].iter().step_by(n).skip(1).zip(tail.iter()) {
            v -= lki * xk;
        }
        head[i] = v / l[i * n + i];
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

/// Smallest eigenvalue of the symmetric matrix `a` (NaN if not finite); `work` holds `n² + 2n`.
///
/// Householder reduction to tridiagonal form in `work` (no eigenvectors), then Sturm-sequence
/// bisection for the smallest eigenvalue to full precision, allocation-free (the initial point's
/// shift into the cone; step lengths use [`min_eigenvalue_lower_bound`] at 1e-7).
pub fn min_eigenvalue(n: usize, a: &[f64], work: &mut [f64]) -> f64 {
    min_eigenvalue_lower_bound(n, a, 0.0, work)
}

/// Householder tridiagonalisation of the symmetric row-major `m` (destroyed): diagonal `d`,
/// sub-diagonal `e[1..n]` (`e[i]` couples `d[i-1]` and `d[i]`; `e[0] = 0`).
fn tridiagonalize(n: usize, m: &mut [f64], d: &mut [f64], e: &mut [f64]) {
    tridiagonalize_with(n, m, d, e, |x, y| x.iter().zip(y).map(|(a, b)| a * b).sum());
}

/// [`tridiagonalize`] with the dot product given (the cones pass a vectorised one).
///
/// Top down on the full symmetric matrix (both triangles kept), so that the matrix–vector product
/// and the rank-2 update of each step run along contiguous rows; `d` is the work vector `p` of
/// the current step until the end.
#[inline(always)]
pub(crate) fn tridiagonalize_with(n: usize, m: &mut [f64], d: &mut [f64], e: &mut [f64], dot: impl Fn(&[f64], &[f64]) -> f64) {
    e[0] = 0.0;
    for i in 0..n.saturating_sub(1) {
        let s = i + 1; // the trailing block is m[s.., s..]; the Householder vector acts on rows s..
        let len = n - s;
        // x = m[i, s..] (= the column below the diagonal)
        let xnorm = {
            let x = &m[i * n + s..(i + 1) * n];
            dot(x, x)
        }
        .sqrt();
        if len == 1 || xnorm == 0.0 {
            e[s] = m[i * n + s];
            continue;
        }
        let x0 = m[i * n + s];
        let alpha = if x0 >= 0.0 { -xnorm } else { xnorm };
        e[s] = alpha;
        // v = x − α e₁ (kept in row i, which is not needed any more), β = 2 / vᵀv
        m[i * n + s] = x0 - alpha;
        let vtv = {
            let v = &m[i * n + s..(i + 1) * n];
            dot(v, v)
        };
        let beta = 2.0 / vtv;
        // p = β B v (in d[s..]), then w = p − (β/2)(pᵀv) v
        let (vrow, rest) = m.split_at_mut((i + 1) * n);
        let v = &vrow[i * n + s..i * n + n];
        for r in 0..len {
            let o = r * n + s;
            d[s + r] = beta * dot(&rest[o..o + len], v);
        }
        let ptv = dot(&d[s..n], v);
        let kk = 0.5 * beta * ptv;
        for r in 0..len {
            d[s + r] -= kk * v[r];
        }
        // B ← B − v wᵀ − w vᵀ, row by row
        let w = &d[s..n];
        for r in 0..len {
            let (vr, wr) = (v[r], w[r]);
            let o = r * n + s;
            for ((b, vv), ww) in rest[o..o + len].iter_mut().zip(v).zip(w) {
                *b -= vr * ww + wr * vv;
            }
        }
    }
    for i in 0..n {
        d[i] = m[i * n + i];
    }
}

/// Smallest eigenvalue of the symmetric tridiagonal (`d`, `e[1..n]`) by Sturm bisection, to a
/// relative width of `rel` (0 = full precision); returns the lower end of the final interval, so
/// the true value is never below it by more than rounding.
fn smallest_tridiagonal_eigenvalue(n: usize, d: &[f64], e: &[f64], rel: f64) -> f64 {
    // Gershgorin bounds
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..n {
        let r = e[i].abs() + if i + 1 < n { e[i + 1].abs() } else { 0.0 };
        lo = lo.min(d[i] - r);
        hi = hi.max(d[i] + r);
    }
    let scale = lo.abs().max(hi.abs()).max(f64::MIN_POSITIVE);
    // number of eigenvalues < x (Sturm sequence of the LDLᵀ pivots)
    let count = |x: f64| -> usize {
        let mut c = 0;
        let mut q = 1.0f64;
        for i in 0..n {
            let e2 = if i > 0 { e[i] * e[i] } else { 0.0 };
            let qq = if q != 0.0 { q } else { f64::EPSILON * (e[i].abs() + f64::MIN_POSITIVE) };
            q = d[i] - x - e2 / qq;
            if q < 0.0 {
                c += 1;
            }
        }
        c
    };
    for _ in 0..200 {
        let width = hi - lo;
        if width <= 2.0 * f64::EPSILON * scale || width <= rel * lo.abs().max(hi.abs()) {
            break;
        }
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if count(mid) >= 1 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    if rel == 0.0 {
        0.5 * (lo + hi)
    } else {
        lo
    }
}

/// Lower bound on the smallest eigenvalue of the symmetric `a`, within `rel` (relative) of it
/// (`rel = 0`: the eigenvalue itself to rounding); NaN if `a` is not finite, `+∞` for `n = 0`.
/// `work` holds `n² + 2n`.
pub fn min_eigenvalue_lower_bound(n: usize, a: &[f64], rel: f64, work: &mut [f64]) -> f64 {
    if n == 0 {
        return f64::INFINITY;
    }
    if a[..n * n].iter().any(|x| !x.is_finite()) {
        return f64::NAN;
    }
    if n == 1 {
        return a[0];
    }
    let (m, rest) = work.split_at_mut(n * n);
    let (diag, off) = rest.split_at_mut(n);
    m.copy_from_slice(&a[..n * n]);
    tridiagonalize(n, m, diag, off);
    smallest_tridiagonal_eigenvalue(n, diag, off, rel)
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
    fn pivoted_cholesky_solves_and_handles_rank_deficiency() {
        let n = 7;
        let a = spd(n);
        let xs: Vec<f64> = (0..n).map(|i| i as f64 - 2.0).collect();
        let b: Vec<f64> = (0..n).map(|i| (0..n).map(|j| a[i * n + j] * xs[j]).sum()).collect();
        let (mut l, mut perm, mut w) = (a.clone(), vec![0; n], vec![0.0; n]);
        assert_eq!(cholesky_pivoted(n, &mut l, &mut perm, 1e-13, 1e-8), Some(0));
        let mut x = b.clone();
        cholesky_pivoted_solve(n, &l, &perm, &mut x, &mut w);
        for i in 0..n {
            assert!((x[i] - xs[i]).abs() < 1e-11, "{i}: {} {}", x[i], xs[i]);
        }
        // rank 1 (v vᵀ): one pivot kept, the rest replaced, and the solve of a consistent
        // right-hand side stays finite
        let v: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let mut r1: Vec<f64> = (0..n * n).map(|q| v[q / n] * v[q % n]).collect();
        let bumped = cholesky_pivoted(n, &mut r1, &mut perm, 1e-13, 1e-8).unwrap();
        assert_eq!(bumped, n - 1);
        assert_eq!(perm[0], n - 1, "the largest diagonal is the first pivot");
        let mut x = v.clone();
        cholesky_pivoted_solve(n, &r1, &perm, &mut x, &mut w);
        assert!(x.iter().all(|e| e.is_finite()));
        let mut bad = a;
        bad[3 * n + 3] = f64::NAN;
        assert_eq!(cholesky_pivoted(n, &mut bad, &mut perm, 1e-13, 1e-8), None);
    }

    #[test]
    fn rect_kernels_match_plain_loops() {
        for (m, k, n) in [(1, 1, 1), (3, 5, 2), (9, 6, 9), (24, 15, 24), (7, 3, 13), (24, 24, 24)] {
            let a: Vec<f64> = (0..m * k).map(|q| ((q * 13) % 7) as f64 - 3.0).collect();
            let b: Vec<f64> = (0..k * n).map(|q| ((q * 5) % 11) as f64 * 0.25).collect();
            let (mut c, mut d) = (vec![7.0; m * n], vec![7.0; m * n]);
            matmul_rect(m, k, n, &a, &b, &mut c);
            matmul_portable(m, k, n, &a, &b, &mut d);
            for i in 0..m {
                for j in 0..n {
                    let want: f64 = (0..k).map(|l| a[i * k + l] * b[l * n + j]).sum();
                    assert!((c[i * n + j] - want).abs() <= 1e-12 * (1.0 + want.abs()), "{m}x{k}x{n}");
                    assert!((d[i * n + j] - want).abs() <= 1e-12 * (1.0 + want.abs()));
                }
            }
        }
    }

    #[test]
    fn matmul_matches_plain_loops() {
        for n in [1, 2, 5, 9, 24] {
            let a: Vec<f64> = (0..n * n).map(|k| ((k * 13) % 7) as f64 - 3.0).collect();
            let b: Vec<f64> = (0..n * n).map(|k| ((k * 5) % 11) as f64 * 0.25).collect();
            let (mut c, mut d) = (vec![1.0; n * n], vec![0.0; n * n]);
            matmul(n, &a, &b, &mut c);
            matmul_plain(n, &a, &b, &mut d);
            for q in 0..n * n {
                assert!((c[q] - d[q]).abs() <= 1e-12 * (1.0 + d[q].abs()));
            }
        }
    }

    #[test]
    fn matmul_rect_matches_plain_loops_on_every_tail() {
        // row counts around the 4-row tiles, column counts around the 8- and 4-column blocks
        for (m, k, n) in [(1, 3, 1), (3, 5, 7), (4, 2, 8), (5, 9, 9), (7, 4, 12), (8, 24, 24), (9, 9, 13), (13, 6, 3)] {
            let a: Vec<f64> = (0..m * k).map(|q| ((q * 13) % 7) as f64 - 3.0 + 0.01 * q as f64).collect();
            let b: Vec<f64> = (0..k * n).map(|q| ((q * 5) % 11) as f64 * 0.25 - 1.0).collect();
            let mut c = vec![7.0; m * n];
            matmul_rect(m, k, n, &a, &b, &mut c);
            for i in 0..m {
                for j in 0..n {
                    let want: f64 = (0..k).map(|l| a[i * k + l] * b[l * n + j]).sum();
                    assert!((c[i * n + j] - want).abs() <= 1e-12 * (1.0 + want.abs()), "({m}, {k}, {n}) at ({i}, {j})");
                }
            }
        }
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
        let mut work = vec![0.0; n * n + 2 * n];
        let e = min_eigenvalue(n, &spd(n), &mut work);
        assert!(e > 0.0);
    }

    #[test]
    fn min_eigenvalue_matches_nalgebra() {
        for n in [1usize, 2, 3, 7, 9, 24] {
            for seed in 0..5usize {
                let mut a: Vec<f64> =
                    (0..n * n).map(|k| (((k + 31 * seed) * 2654435761usize) % 1000) as f64 / 500.0 - 1.0).collect();
                symmetrize(n, &mut a);
                if seed == 4 {
                    // a clustered spectrum: I + tiny perturbation
                    for x in a.iter_mut() {
                        *x *= 1e-9;
                    }
                    for i in 0..n {
                        a[i * n + i] += 1.0;
                    }
                }
                let want = to_dmatrix(n, &a).symmetric_eigenvalues().iter().copied().fold(f64::INFINITY, f64::min);
                let mut work = vec![0.0; n * n + 2 * n];
                let got = min_eigenvalue(n, &a, &mut work);
                assert!((got - want).abs() <= 1e-13 * (1.0 + want.abs()), "n {n} seed {seed}: {got} vs {want}");
            }
        }
        let mut work = vec![0.0; 4 + 4];
        assert!(min_eigenvalue(2, &[1.0, f64::NAN, f64::NAN, 1.0], &mut work).is_nan());
    }

    #[test]
    fn lower_bound_is_below_and_close() {
        for n in [2usize, 9, 24] {
            let mut a: Vec<f64> = (0..n * n).map(|k| ((k * 2654435761usize) % 997) as f64 / 500.0 - 1.0).collect();
            symmetrize(n, &mut a);
            let mut work = vec![0.0; n * n + 2 * n];
            let exact = min_eigenvalue(n, &a, &mut work);
            let lb = min_eigenvalue_lower_bound(n, &a, 1e-7, &mut work);
            assert!(lb <= exact + 1e-15 && exact - lb <= 2e-7 * exact.abs() + 1e-15, "{lb} vs {exact}");
        }
    }
}
