//! Extreme eigenvalues of a symmetric matrix (Householder tridiagonalisation, then Sturm-sequence
//! trisection, which always terminates): λ_min/‖M‖₂ of the LMI check and λ_min of the PSD blocks of
//! the certificate check; and the Cholesky factorisation and solves of the N ≻ 0 check (and of
//! the certificate's Gram matrix AᵀA).

use nalgebra::DMatrix;

/// `λ_min(M) / ‖M‖₂` of the symmetric `M` (lower triangle read), with ‖M‖₂ = max |λ|; `0` for
/// `M = 0`; `−∞` if an entry is not finite.
///
/// The ratio does not depend on the scale of `M`, so `M` is divided by its largest |entry| first
/// (no overflow in the Householder reflections, for any finite `M`).
pub fn min_eig_ratio(m: &DMatrix<f64>) -> f64 {
    min_eig_ratios(&[m])[0]
}

/// [`min_eig_ratio`] of each matrix, the same numbers bit for bit: the tridiagonal matrices of
/// equal order are searched together, [`GROUP`] at a time ([`extreme_eigenvalues_group`]).
pub fn min_eig_ratios(ms: &[&DMatrix<f64>]) -> Vec<f64> {
    extremes(ms)
        .into_iter()
        .map(|x| match x {
            Extremes::Empty | Extremes::Zero => 0.0,
            Extremes::NotFinite => f64::NEG_INFINITY,
            Extremes::Scalar(a) => a / a.abs(),
            Extremes::Found { lo, hi, .. } => {
                let nrm = lo.abs().max(hi.abs());
                if nrm > 0.0 {
                    lo / nrm
                } else {
                    0.0
                }
            }
        })
        .collect()
}

/// λ_min of each symmetric matrix (lower triangle read), searched as [`min_eig_ratios`] does (to
/// an absolute width of about 2 ε ‖M‖₂): `+∞` for order 0 (no eigenvalue), NaN if an entry is not
/// finite.
pub fn min_eigenvalues(ms: &[&DMatrix<f64>]) -> Vec<f64> {
    extremes(ms)
        .into_iter()
        .map(|x| match x {
            Extremes::Empty => f64::INFINITY,
            Extremes::NotFinite => f64::NAN,
            Extremes::Zero => 0.0,
            Extremes::Scalar(a) => a,
            Extremes::Found { lo, scale, .. } => lo * scale,
        })
        .collect()
}

/// The extreme eigenvalues of one symmetric matrix, as [`extremes`] finds them.
enum Extremes {
    /// Order 0.
    Empty,
    /// An entry that is not finite.
    NotFinite,
    /// `M = 0` (order ≥ 1).
    Zero,
    /// Order 1: its entry.
    Scalar(f64),
    /// (λ_min, λ_max) of `M / scale`, `scale` its largest |entry| (order ≥ 2).
    Found { lo: f64, hi: f64, scale: f64 },
}

/// [`Extremes`] of each matrix: the tridiagonal matrices of equal order are searched together,
/// [`GROUP`] at a time ([`extreme_eigenvalues_group`]).
fn extremes(ms: &[&DMatrix<f64>]) -> Vec<Extremes> {
    let mut out: Vec<Extremes> = Vec::with_capacity(ms.len());
    let mut tri: Vec<(usize, Vec<f64>, Vec<f64>, f64)> = Vec::new();
    for (i, m) in ms.iter().enumerate() {
        match tridiagonal(m) {
            Ok((d, e, scale)) => {
                out.push(Extremes::Zero); // replaced by the search below
                tri.push((i, d, e, scale));
            }
            Err(x) => out.push(x),
        }
    }
    // same order next to each other, in their order of appearance
    tri.sort_by_key(|(_, d, _, _)| d.len());
    for chunk in tri.chunk_by(|a, b| a.1.len() == b.1.len()) {
        for group in chunk.chunks(GROUP) {
            let ts: Vec<(&[f64], &[f64])> = group.iter().map(|(_, d, e, _)| (&d[..], &e[..])).collect();
            for ((i, _, _, scale), (lo, hi)) in group.iter().zip(extreme_eigenvalues_group(&ts)) {
                out[*i] = Extremes::Found { lo, hi, scale: *scale };
            }
        }
    }
    out
}

/// The tridiagonal matrix of `m` scaled by its largest |entry|, and that entry (Ok), or `m`'s
/// [`Extremes`] where it needs no search (Err): order 0, an entry that is not finite, `M = 0`,
/// order 1.
fn tridiagonal(m: &DMatrix<f64>) -> Result<(Vec<f64>, Vec<f64>, f64), Extremes> {
    let n = m.nrows();
    if n == 0 {
        return Err(Extremes::Empty);
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Extremes::NotFinite);
    }
    let amax = m.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    if amax == 0.0 {
        return Err(Extremes::Zero);
    }
    if n == 1 {
        return Err(Extremes::Scalar(m[(0, 0)]));
    }
    // the lower triangle, scaled, into a column-major work array
    let mut a = vec![0.0; n * n];
    for j in 0..n {
        for i in j..n {
            a[j * n + i] = m[(i, j)] / amax;
        }
    }
    let (d, e) = tridiagonalize(&mut a, n);
    if d.iter().chain(e.iter()).any(|v| !v.is_finite()) {
        return Err(Extremes::NotFinite); // cannot happen for |entries| <= 1; never a pass
    }
    Ok((d, e, amax))
}

/// (diagonal, off-diagonal) of a tridiagonal matrix orthogonally similar to the symmetric `a`
/// (n × n, column-major, lower triangle read; destroyed) by Householder reflections, eigenvalues
/// only (the reflections are not kept): for column k, v = x + sign(x₀)‖x‖e₁ of its part x below
/// the diagonal (scaled by max |x_i|), p = β A₂₂ v, w = p − (β/2)(pᵀv) v, A₂₂ ← A₂₂ − v wᵀ − w vᵀ
/// on the lower triangle only (half the work of the whole square; the product and the update
/// still run down contiguous columns).
pub(super) fn tridiagonalize(a: &mut [f64], n: usize) -> (Vec<f64>, Vec<f64>) {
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
        // p = β A₂₂ v from the lower triangle: column j gives its dot with v (w_j) and, below the
        // diagonal, the symmetric half (w_i += a_ij v_j)
        for j in 0..m {
            let col = &a[(o + j) * n + o + j..(o + j) * n + n];
            let (vj, vt) = (v[j], &v[j..]);
            let mut dot = 0.0;
            for (aij, vi) in col.iter().zip(vt) {
                dot += aij * vi;
            }
            w[j] += dot;
            for (wi, aij) in w[j + 1..].iter_mut().zip(&col[1..]) {
                *wi += aij * vj;
            }
        }
        for wi in w.iter_mut() {
            *wi *= beta;
        }
        let kk = 0.5 * beta * w.iter().zip(v.iter()).map(|(p, q)| p * q).sum::<f64>();
        for (wi, vi) in w.iter_mut().zip(v.iter()) {
            *wi -= kk * vi;
        }
        for j in 0..m {
            let (vj, wj) = (v[j], w[j]);
            let col = &mut a[(o + j) * n + o + j..(o + j) * n + n];
            for ((aij, vi), wi) in col.iter_mut().zip(&v[j..]).zip(&w[j..]) {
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
/// one-point form of [`count_group`], kept for the tests' reference bisection.
#[cfg(test)]
pub(super) fn count_below(d: &[f64], e2: &[f64], x: f64, pivmin: f64) -> usize {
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

/// Tridiagonal matrices of one order searched together by [`extreme_eigenvalues_group`] (two
/// already fill the arithmetic units: three or four take as long per matrix on the benches' blocks).
pub(super) const GROUP: usize = 2;

/// Sturm counts of `T(d_g, e_g) − x I` at the four points `x[g]` of each of the G tridiagonal
/// matrices (of one order; `e2` their squared off-diagonals), 4G independent recurrences in one
/// loop (the divisions of one do not wait for those of the others); each as [`count_below`].
fn count_group<const G: usize>(d: [&[f64]; G], e2: [&[f64]; G], x: [[f64; 4]; G], pivmin: [f64; G]) -> [[usize; 4]; G] {
    // branch-free lanes (a select for the pivot, the count added as 0/1) so the recurrences run
    // as packed arithmetic; the same operations in the same order as the scalar form
    let n = d[0].len();
    let mut q = [[0.0_f64; 4]; G];
    let mut count = [[0usize; 4]; G];
    for g in 0..G {
        let pivot = |q: f64| if q.abs() < pivmin[g] { -pivmin[g] } else { q };
        for j in 0..4 {
            q[g][j] = pivot(d[g][0] - x[g][j]);
            count[g][j] = usize::from(q[g][j] < 0.0);
        }
    }
    for i in 1..n {
        for g in 0..G {
            let pivot = |q: f64| if q.abs() < pivmin[g] { -pivmin[g] } else { q };
            let (di, ei) = (d[g][i], e2[g][i - 1]);
            for j in 0..4 {
                q[g][j] = pivot(di - x[g][j] - ei / q[g][j]);
                count[g][j] += usize::from(q[g][j] < 0.0);
            }
        }
    }
    count
}

/// Where a search for an eigenvalue of the symmetric tridiagonal matrix (diagonal `d`, off-diagonal
/// `e`) starts: Gershgorin's interval `[lo, hi]` widened by `width` on each side, `width` =
/// 2 ε ‖T‖ + `pivmin` (the absolute width the search stops at), the Sturm count's `pivmin`, and `e²`.
pub(super) struct Bracket {
    pub e2: Vec<f64>,
    pub lo: f64,
    pub hi: f64,
    pub width: f64,
    pub pivmin: f64,
}

/// The [`Bracket`] of `(d, e)` (n ≥ 1).
pub(super) fn gershgorin_bracket(d: &[f64], e: &[f64]) -> Bracket {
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
    Bracket { e2, lo: glo - width, hi: ghi + width, width, pivmin }
}

/// (λ_min, λ_max) of the symmetric tridiagonal matrix with diagonal `d` (n ≥ 1) and off-diagonal
/// `e` (n − 1), by trisection on Gershgorin's interval to an absolute width of ≈ 2 ε ‖T‖: per
/// step both intervals are cut in three by two Sturm counts each, the four counts run together
/// ([`count_group`]); the same bracketing as bisection (the smallest x with count_below(x) ≥ k,
/// k = 1 and n), in log₃ instead of log₂ steps.
#[cfg(test)]
pub(crate) fn extreme_eigenvalues(d: &[f64], e: &[f64]) -> (f64, f64) {
    extreme_eigenvalues_group(&[(d, e)])[0]
}

/// [`extreme_eigenvalues`] of each (d, e) of `ts` (all of one order), [`GROUP`] at a time in
/// lockstep: one step cuts every open interval of every matrix, the Sturm counts of
/// all of them in one loop ([`count_group`]). Each matrix's intervals are cut and kept exactly as
/// alone (a search that has closed is not changed by the steps the others still take): the same
/// numbers bit for bit, a pair in about 1.4 times one search's time (the counts are chains of
/// dependent divisions; two chains run side by side).
pub(crate) fn extreme_eigenvalues_group(ts: &[(&[f64], &[f64])]) -> Vec<(f64, f64)> {
    ts.chunks(GROUP)
        .flat_map(|c| if c.len() == GROUP { trisect::<GROUP>(c).to_vec() } else { trisect::<1>(c).to_vec() })
        .collect()
}

/// The trisection of [`extreme_eigenvalues`] on the G matrices `ts` (one order) in lockstep.
fn trisect<const G: usize>(ts: &[(&[f64], &[f64])]) -> [(f64, f64); G] {
    let n = ts[0].0.len();
    let brackets: [Bracket; G] = std::array::from_fn(|g| gershgorin_bracket(ts[g].0, ts[g].1));
    let d: [&[f64]; G] = std::array::from_fn(|g| ts[g].0);
    let e2: [&[f64]; G] = std::array::from_fn(|g| &brackets[g].e2[..]);
    let pivmin: [f64; G] = std::array::from_fn(|g| brackets[g].pivmin);
    // bracket [lo, hi] of the k-th smallest eigenvalue (k = 1 and n): count_below(lo) < k <= count_below(hi)
    let k = [1, n];
    let mut br: [[(f64, f64); 2]; G] = std::array::from_fn(|g| [(brackets[g].lo, brackets[g].hi); 2]);
    let mut open = [[true, true]; G];
    for _ in 0..200 {
        let mut x = [[0.0; 4]; G];
        for g in 0..G {
            for (j, (lo, hi)) in br[g].iter().enumerate() {
                let t = (hi - lo) / 3.0;
                x[g][2 * j] = lo + t;
                x[g][2 * j + 1] = hi - t;
            }
            for j in 0..2 {
                let (lo, hi) = br[g][j];
                let (a, b) = (x[g][2 * j], x[g][2 * j + 1]);
                // a cut not strictly inside (lo < a <= b < hi): the bracket is as narrow as it gets
                if open[g][j] && (hi - lo <= brackets[g].width || !(lo < a && a <= b && b < hi)) {
                    open[g][j] = false;
                }
            }
        }
        if open.iter().all(|o| !o[0] && !o[1]) {
            break;
        }
        let c = count_group::<G>(d, e2, x, pivmin);
        for g in 0..G {
            for j in 0..2 {
                if !open[g][j] {
                    continue;
                }
                let (a, b) = (x[g][2 * j], x[g][2 * j + 1]);
                br[g][j] = if c[g][2 * j] >= k[j] {
                    (br[g][j].0, a)
                } else if c[g][2 * j + 1] >= k[j] {
                    (a, b)
                } else {
                    (b, br[g][j].1)
                };
            }
        }
    }
    std::array::from_fn(|g| (0.5 * (br[g][0].0 + br[g][0].1), 0.5 * (br[g][1].0 + br[g][1].1)))
}

/// The lower Cholesky factor of the symmetric `a` (lower triangle read), as LAPACK's unblocked
/// `potrf` decides it: refused only where a pivot is `<= 0`, so a NaN pivot is not refused (numpy's
/// `cholesky` on OpenBLAS behaves so, and the numpy reference's reasons follow it; the NaN then
/// fails every later check).
///
/// Right-looking, in place on the lower triangle: step k takes the pivot, scales column k and
/// updates the columns after it (w_ij −= l_ik l_jk, down contiguous columns, independent in i).
/// Every entry sees the same operations in the same order as the dot-product form
/// l_ij = (a_ij − Σ_{k<j} l_ik l_jk) / l_jj summed k = 0, 1, …: the same factor bit for bit.
pub fn cholesky(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let mut w = vec![0.0; n * n]; // column-major; the lower triangle becomes L
    for j in 0..n {
        for i in j..n {
            w[j * n + i] = a[(i, j)];
        }
    }
    for k in 0..n {
        let d = w[k * n + k];
        if d <= 0.0 {
            return None;
        }
        let lkk = d.sqrt();
        w[k * n + k] = lkk;
        for v in &mut w[k * n + k + 1..(k + 1) * n] {
            *v /= lkk;
        }
        let (left, right) = w.split_at_mut((k + 1) * n);
        let lk = &left[k * n..];
        for (c, col) in right.chunks_exact_mut(n).enumerate() {
            let j = k + 1 + c;
            let ljk = lk[j];
            for (wij, lik) in col[j..].iter_mut().zip(&lk[j..]) {
                *wij -= lik * ljk;
            }
        }
    }
    Some(DMatrix::from_vec(n, n, w))
}

/// Solves `L Lᵀ y = b` (b with n rows) for the factor `l` of [`cholesky`], down L's contiguous
/// columns both ways: forward as y_i −= l_ik y_k for k = 0, 1, … (column k of L, the same
/// operations in the same order as the row-wise sum), then y_i ÷ l_ii; backward as a sum along
/// column i of L.
pub fn cholesky_solve(l: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let n = l.nrows();
    let ls = l.as_slice();
    let mut y = b.clone();
    let rows = y.nrows();
    for c in 0..y.ncols() {
        let yc = &mut y.as_mut_slice()[c * rows..c * rows + n];
        for k in 0..n {
            let yk = yc[k] / ls[k * n + k];
            yc[k] = yk;
            for (yi, lik) in yc[k + 1..].iter_mut().zip(&ls[k * n + k + 1..(k + 1) * n]) {
                *yi -= lik * yk;
            }
        }
        for i in (0..n).rev() {
            let mut s = yc[i];
            for (p, q) in ls[i * n + i + 1..(i + 1) * n].iter().zip(&yc[i + 1..]) {
                s -= p * q;
            }
            yc[i] = s / ls[i * n + i];
        }
    }
    y
}
