//! Kernels of the PSD cone on row-major `k × k` buffers that produce or consume svec vectors
//! directly (no full intermediate matrix, no separate svec pass), with AVX2 + FMA paths chosen
//! at run time like `dense::matmul_rect` and portable loops otherwise.
//!
//! The product `X = T Lᵀ` is symmetric wherever it is used here (`T = L V` with `V` symmetric,
//! so `X = L V Lᵀ`): only its upper triangle is computed, `k(k+1)/2` dot products of rows of `T`
//! and `L` (`k³` flops instead of `2k³`), each written to its svec place.

const SQRT2: f64 = std::f64::consts::SQRT_2;
const INV_SQRT2: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// svec → full symmetric row-major `k × k` (off-diagonals × 1/√2).
pub fn smat(k: usize, v: &[f64], m: &mut [f64]) {
    let v = &v[..k * (k + 1) / 2];
    let m = &mut m[..k * k];
    let mut q = 0;
    for j in 0..k {
        for i in 0..j {
            let y = v[q] * INV_SQRT2;
            m[i * k + j] = y;
            m[j * k + i] = y;
            q += 1;
        }
        m[j * k + j] = v[q];
        q += 1;
    }
}

#[inline]
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Number of row groups of [`upper_gathered_product`] for order `k`: blocks of four rows
/// `4g … 4g + 3`, then each of the last `k mod 4` rows alone.
pub fn row_groups(k: usize) -> usize {
    k / 4 + k % 4
}

/// First row of row group `g` (see [`row_groups`]).
pub fn group_start(k: usize, g: usize) -> usize {
    if g < k / 4 {
        4 * g
    } else {
        4 * (k / 4) + (g - k / 4)
    }
}

/// Entries of `Y = P[:, rows] · T` for a symmetric `k × k` row-major `P` and a compact `nr × k`
/// row-major `T`, the rows given by where they start in `P` (`row_off[l] = rows[l]·k`,
/// `nr = row_off.len()`): `y[i k + j] = Σ_l P[rows[l], i] T[l, j]` for the rows `i` of row group
/// `g` ([`row_groups`]) and the columns `ranges[g].0 ≤ j < ranges[g].1` (the entries the caller
/// reads; the others are not written). The columns of `P` are read as its rows (`P` is exactly
/// symmetric), so no gathered copy is made; each entry is the same fused multiply-add chain over
/// `l` as `dense::matmul_rect` forms (AVX2), so the entries it writes are bit for bit those of the
/// full product, whatever the ranges.
pub fn upper_gathered_product(k: usize, p: &[f64], row_off: &[usize], t: &[f64], ranges: &[(usize, usize)], y: &mut [f64]) {
    let nr = row_off.len();
    assert!(p.len() >= k * k && t.len() >= nr * k && y.len() >= k * k, "upper_gathered_product: buffers too short");
    assert!(row_off.iter().all(|&r| r + k <= k * k), "upper_gathered_product: row out of range");
    assert!(ranges.len() >= row_groups(k) && ranges.iter().all(|&(_, hi)| hi <= k), "upper_gathered_product: bad ranges");
    #[cfg(target_arch = "x86_64")]
    {
        if avx2() {
            // SAFETY: AVX2 and FMA are present (checked); the lengths, the rows and the column
            // ranges are checked above: the kernel reads p[..k²], t[..nr·k] and writes y[..k²] only.
            unsafe { upper_gathered_product_avx2(k, p, row_off, t, ranges, y) };
            return;
        }
    }
    for g in 0..row_groups(k) {
        let (i0, i1) = (group_start(k, g), if g < k / 4 { group_start(k, g) + 4 } else { group_start(k, g) + 1 });
        let (lo, hi) = ranges[g];
        for i in i0..i1 {
            for j in lo..hi {
                let mut acc = 0.0;
                for (l, &r) in row_off.iter().enumerate() {
                    acc += p[r + i] * t[l * k + j];
                }
                y[i * k + j] = acc;
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn upper_gathered_product_avx2(
    k: usize,
    p: &[f64],
    row_off: &[usize],
    t: &[f64],
    ranges: &[(usize, usize)],
    y: &mut [f64],
) {
    use crate::conic::dense::rows_times_rows_avx2;
    let (pp, tp, yp, op, nr) = (p.as_ptr(), t.as_ptr(), y.as_mut_ptr(), row_off.as_ptr(), row_off.len());
    // rows i = 4a … 4a + 3 together (dense::matmul_rect's register tile: the same chains of fused
    // multiply-adds over l, so the same bits), then the rows left one at a time, each group over
    // its own column range
    let t_row = |l: usize| tp.add(l * k);
    let k4 = k - k % 4;
    let mut i = 0;
    while i < k4 {
        let (lo, hi) = ranges[i / 4];
        let out = [yp.add(i * k), yp.add((i + 1) * k), yp.add((i + 2) * k), yp.add((i + 3) * k)];
        rows_times_rows_avx2(nr, |l| (pp.add(*op.add(l) + i), 1), t_row, out, lo, hi);
        i += 4;
    }
    for i in k4..k {
        let (lo, hi) = ranges[k / 4 + (i - k4)];
        rows_times_rows_avx2(nr, |l| (pp.add(*op.add(l) + i), 1), t_row, [yp.add(i * k)], lo, hi);
    }
}

/// `out = svec(T Lᵀ)` from the upper triangle: `out[b(b+1)/2 + a] = w_ab Σ_c T[a,c] L[b,c]`
/// for `a ≤ b` (`w = 1` on the diagonal, `√2` off it). `T`, `L` are `k × k` row-major.
pub fn svec_t_lt(k: usize, t: &[f64], l: &[f64], out: &mut [f64]) {
    assert!(t.len() >= k * k && l.len() >= k * k && out.len() >= k * (k + 1) / 2, "svec_t_lt: buffers too short");
    #[cfg(target_arch = "x86_64")]
    {
        if avx2() {
            // SAFETY: AVX2 and FMA are present (checked); the lengths are checked above and the
            // kernel reads t[..k²], l[..k²] and writes out[..k(k+1)/2] only.
            unsafe { svec_t_lt_avx2(k, t, l, out) };
            return;
        }
    }
    svec_t_lt_portable(k, t, l, out)
}

fn svec_t_lt_portable(k: usize, t: &[f64], l: &[f64], out: &mut [f64]) {
    let mut q = 0;
    for b in 0..k {
        let lb = &l[b * k..(b + 1) * k];
        for a in 0..=b {
            let ta = &t[a * k..(a + 1) * k];
            let d: f64 = ta.iter().zip(lb).map(|(x, y)| x * y).sum();
            out[q] = if a == b { d } else { SQRT2 * d };
            q += 1;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn svec_t_lt_avx2(k: usize, t: &[f64], l: &[f64], out: &mut [f64]) {
    use std::arch::x86_64::*;
    let (tp, lp, op) = (t.as_ptr(), l.as_ptr(), out.as_mut_ptr());
    let k4 = k - k % 4;
    let rem = k % 4;
    // lanes < rem are loaded by the masked load of the last, partial chunk
    let mask = _mm256_setr_epi64x(
        if rem > 0 { -1 } else { 0 },
        if rem > 1 { -1 } else { 0 },
        if rem > 2 { -1 } else { 0 },
        0,
    );
    let s2 = _mm256_set1_pd(SQRT2);
    for b in 0..k {
        let lb = lp.add(b * k);
        let col = op.add(b * (b + 1) / 2);
        let mut a = 0;
        // four rows of T at a time: four dot products, reduced into one vector
        while a + 4 <= b + 1 {
            let (t0, t1, t2, t3) = (tp.add(a * k), tp.add((a + 1) * k), tp.add((a + 2) * k), tp.add((a + 3) * k));
            let (mut c0, mut c1, mut c2, mut c3) =
                (_mm256_setzero_pd(), _mm256_setzero_pd(), _mm256_setzero_pd(), _mm256_setzero_pd());
            let mut c = 0;
            while c < k4 {
                let lv = _mm256_loadu_pd(lb.add(c));
                c0 = _mm256_fmadd_pd(_mm256_loadu_pd(t0.add(c)), lv, c0);
                c1 = _mm256_fmadd_pd(_mm256_loadu_pd(t1.add(c)), lv, c1);
                c2 = _mm256_fmadd_pd(_mm256_loadu_pd(t2.add(c)), lv, c2);
                c3 = _mm256_fmadd_pd(_mm256_loadu_pd(t3.add(c)), lv, c3);
                c += 4;
            }
            if rem > 0 {
                let lv = _mm256_maskload_pd(lb.add(c), mask);
                c0 = _mm256_fmadd_pd(_mm256_maskload_pd(t0.add(c), mask), lv, c0);
                c1 = _mm256_fmadd_pd(_mm256_maskload_pd(t1.add(c), mask), lv, c1);
                c2 = _mm256_fmadd_pd(_mm256_maskload_pd(t2.add(c), mask), lv, c2);
                c3 = _mm256_fmadd_pd(_mm256_maskload_pd(t3.add(c), mask), lv, c3);
            }
            let h01 = _mm256_hadd_pd(c0, c1);
            let h23 = _mm256_hadd_pd(c2, c3);
            let lo = _mm256_permute2f128_pd(h01, h23, 0x20);
            let hi = _mm256_permute2f128_pd(h01, h23, 0x31);
            let mut s = _mm256_mul_pd(_mm256_add_pd(lo, hi), s2);
            if a + 3 == b {
                // the last lane is the diagonal entry: weight 1, not √2
                s = _mm256_blend_pd(s, _mm256_mul_pd(s, _mm256_set1_pd(INV_SQRT2)), 0b1000);
            }
            _mm256_storeu_pd(col.add(a), s);
            a += 4;
        }
        while a <= b {
            let ta = tp.add(a * k);
            let mut c0 = _mm256_setzero_pd();
            let mut c = 0;
            while c < k4 {
                c0 = _mm256_fmadd_pd(_mm256_loadu_pd(ta.add(c)), _mm256_loadu_pd(lb.add(c)), c0);
                c += 4;
            }
            if rem > 0 {
                c0 = _mm256_fmadd_pd(_mm256_maskload_pd(ta.add(c), mask), _mm256_maskload_pd(lb.add(c), mask), c0);
            }
            let h = _mm256_hadd_pd(c0, c0);
            let d = _mm256_cvtsd_f64(_mm256_add_pd(h, _mm256_permute2f128_pd(h, h, 0x01)));
            *col.add(a) = if a == b { d } else { SQRT2 * d };
            a += 1;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn hsum(v: std::arch::x86_64::__m256d) -> f64 {
    use std::arch::x86_64::*;
    let h = _mm256_hadd_pd(v, v);
    _mm256_cvtsd_f64(_mm256_add_pd(h, _mm256_permute2f128_pd(h, h, 0x01)))
}

/// `(‖x‖², ‖y‖², x·y)` in one pass over `n` entries.
#[inline(always)]
fn dot3_portable(n: usize, x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let (mut a, mut b, mut g) = (0.0, 0.0, 0.0);
    for (p, q) in x[..n].iter().zip(&y[..n]) {
        a += p * p;
        b += q * q;
        g += p * q;
    }
    (a, b, g)
}

/// `x ← c x − s y`, `y ← s x + c y` over `n` entries.
#[inline(always)]
fn rotate_portable(n: usize, x: &mut [f64], y: &mut [f64], c: f64, s: f64) {
    for (p, q) in x[..n].iter_mut().zip(y[..n].iter_mut()) {
        let (u, v) = (*p, *q);
        *p = c * u - s * v;
        *q = s * u + c * v;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn dot3_avx2(n: usize, xp: *const f64, yp: *const f64) -> (f64, f64, f64) {
    use std::arch::x86_64::*;
    let n4 = n - n % 4;
    let (mut a, mut b, mut g) = (_mm256_setzero_pd(), _mm256_setzero_pd(), _mm256_setzero_pd());
    let mut c = 0;
    while c < n4 {
        let (u, v) = (_mm256_loadu_pd(xp.add(c)), _mm256_loadu_pd(yp.add(c)));
        a = _mm256_fmadd_pd(u, u, a);
        b = _mm256_fmadd_pd(v, v, b);
        g = _mm256_fmadd_pd(u, v, g);
        c += 4;
    }
    let (mut sa, mut sb, mut sg) = (hsum(a), hsum(b), hsum(g));
    while c < n {
        let (u, v) = (*xp.add(c), *yp.add(c));
        sa += u * u;
        sb += v * v;
        sg += u * v;
        c += 1;
    }
    (sa, sb, sg)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn rotate_avx2(n: usize, xp: *mut f64, yp: *mut f64, c: f64, s: f64) {
    use std::arch::x86_64::*;
    let n4 = n - n % 4;
    let (cv, sv) = (_mm256_set1_pd(c), _mm256_set1_pd(s));
    let mut j = 0;
    while j < n4 {
        let (u, v) = (_mm256_loadu_pd(xp.add(j)), _mm256_loadu_pd(yp.add(j)));
        _mm256_storeu_pd(xp.add(j), _mm256_fmsub_pd(cv, u, _mm256_mul_pd(sv, v)));
        _mm256_storeu_pd(yp.add(j), _mm256_fmadd_pd(sv, u, _mm256_mul_pd(cv, v)));
        j += 4;
    }
    while j < n {
        let (u, v) = (*xp.add(j), *yp.add(j));
        *xp.add(j) = c * u - s * v;
        *yp.add(j) = s * u + c * v;
        j += 1;
    }
}

/// The rotation `(c, s)` that makes rows with Gram entries `(a, b, g)` orthogonal, or None if
/// they already are (to `tol2 = tol²`).
#[inline(always)]
fn jacobi_rotation(a: f64, b: f64, g: f64, tol2: f64) -> Option<(f64, f64)> {
    if g * g <= tol2 * (a * b) || g == 0.0 {
        return None;
    }
    let zeta = (b - a) / (2.0 * g);
    let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
    let cs = 1.0 / (1.0 + t * t).sqrt();
    Some((cs, cs * t))
}

/// Are all entries of `v` finite? Branch-free on the bits, so that it vectorises (`iter().all`
/// stops at the first non-finite entry and runs one entry at a time): an entry is not finite
/// iff its exponent field is all ones, i.e. iff adding one unit of the exponent to the field
/// carries into the sign bit.
#[inline(always)]
fn all_finite(v: &[f64]) -> bool {
    const EXP: u64 = 0x7ff << 52;
    let m = v.iter().fold(0u64, |m, x| m | ((x.to_bits() & EXP) + (1 << 52)));
    m >> 63 == 0
}

/// Maximum number of sweeps of [`jacobi_rows`].
pub const JACOBI_MAX_SWEEPS: usize = 40;

/// One-sided (Hestenes) Jacobi on the rows of the `k × k` row-major `c`: plane rotations
/// `c ← Jᵀ c` until the rows are orthogonal to `√k ε` relative (`|c_p·c_q| ≤ √k ε ‖c_p‖ ‖c_q‖`,
/// LAPACK `dgesvj`'s test). With `B = cᵀ` on entry (so the rotations act on `B`'s columns,
/// `B ← B J`), row `i` of the result is `σ_i u_iᵀ`: `u_i` a left singular vector of `B`, `σ_i` its
/// singular value (`‖row i‖`, in no particular order; `σ_i²` is written to `norm2`). `V` is not
/// formed. Rows are rotated in place (contiguous, AVX2 when available); nothing is allocated.
///
/// The rows are first sorted by decreasing norm (de Rijk: fewer sweeps), and a sweep visits the
/// pairs in the round-robin (tournament) order: `k − 1` rounds (`k` for odd `k`) of disjoint
/// pairs. The pairs of a round do not depend on each other, so they are taken in batches (up to
/// [`JACOBI_BATCH`], a whole round of the 24×24 block): the Gram triples of the batch, its
/// rotations four at a time (vector divisions and square roots in the AVX2 path), then the
/// rotations applied. The cyclic order waited for each rotation's chain of divisions and square
/// roots before the next pair's dot products.
/// Returns false if it did not converge in [`JACOBI_MAX_SWEEPS`] sweeps or met a non-finite value.
pub fn jacobi_rows(k: usize, c: &mut [f64], norm2: &mut [f64]) -> bool {
    assert!(c.len() >= k * k && norm2.len() >= k, "jacobi_rows: buffers too short");
    #[cfg(target_arch = "x86_64")]
    {
        if avx2() {
            // SAFETY: AVX2 and FMA are present (checked); lengths checked above; the kernel
            // touches c[..k²] and norm2[..k] only.
            return unsafe { jacobi_rows_avx2(k, c, norm2) };
        }
    }
    jacobi_rows_portable(k, c, norm2)
}

/// Most pairs taken at once (a round of a block of order up to 32 in one batch).
const JACOBI_BATCH: usize = 16;

/// Pairs `*i, *i + 1, …` (at most [`JACOBI_BATCH`]) of round `r` (of `m − 1`) of the
/// round-robin ordering of `m` (even) rows, `p < q`, written to `ps`, `qs`; pairs with the dummy
/// row `m − 1 = k` of an odd `k` are left out. Returns how many; `*i` moves past them. Pair 0 of
/// a round is `(r, m − 1)`, pair `i ≥ 1` is `((r + i) mod (m − 1), (r − i) mod (m − 1))`: each pair
/// of rows once in the `m − 1` rounds, the pairs of one round disjoint.
#[inline(always)]
fn next_pairs(k: usize, m: usize, r: usize, i: &mut usize, ps: &mut [usize; JACOBI_BATCH], qs: &mut [usize; JACOBI_BATCH]) -> usize {
    let n = m - 1;
    let mut nb = 0;
    if *i == 0 {
        *i = 1;
        if n < k {
            ps[0] = r;
            qs[0] = n;
            nb = 1;
        }
    }
    // (r + i) mod n and (r − i) mod n without a division: both stay in [0, n) by one correction
    let (mut p, mut q) = (r + *i, r + n - *i);
    if p >= n {
        p -= n;
    }
    if q >= n {
        q -= n;
    }
    while nb < JACOBI_BATCH && *i < m / 2 {
        let (lo, hi) = if p < q { (p, q) } else { (q, p) };
        ps[nb] = lo;
        qs[nb] = hi;
        nb += 1;
        *i += 1;
        p = if p + 1 == n { 0 } else { p + 1 };
        q = if q == 0 { n - 1 } else { q - 1 };
    }
    nb
}

/// Sorts the rows of `c` by decreasing squared norm, given in `norm2` (sorted alongside).
#[inline(always)]
fn sort_rows_by_norm(k: usize, c: &mut [f64], norm2: &mut [f64]) {
    for i in 0..k {
        let mut best = i;
        for r in (i + 1)..k {
            if norm2[r] > norm2[best] {
                best = r;
            }
        }
        if best != i {
            norm2.swap(i, best);
            let (head, tail) = c.split_at_mut(best * k);
            head[i * k..(i + 1) * k].swap_with_slice(&mut tail[..k]);
        }
    }
}

fn jacobi_rows_portable(k: usize, c: &mut [f64], norm2: &mut [f64]) -> bool {
    let tol2 = k as f64 * f64::EPSILON * f64::EPSILON;
    if k < 2 {
        for i in 0..k {
            norm2[i] = c[i * k] * c[i * k];
        }
        return all_finite(&c[..k * k]);
    }
    for i in 0..k {
        norm2[i] = dot3_portable(k, &c[i * k..], &c[i * k..]).0;
    }
    sort_rows_by_norm(k, c, norm2);
    let m = k + (k & 1);
    let (mut ps, mut qs) = ([0usize; JACOBI_BATCH], [0usize; JACOBI_BATCH]);
    for _ in 0..JACOBI_MAX_SWEEPS {
        let mut rotated = false;
        for r in 0..m - 1 {
            let mut i = 0;
            loop {
                let nb = next_pairs(k, m, r, &mut i, &mut ps, &mut qs);
                if nb == 0 {
                    break;
                }
                for l in 0..nb {
                    let (p, q) = (ps[l], qs[l]);
                    let (head, tail) = c.split_at_mut(q * k);
                    let (x, y) = (&mut head[p * k..(p + 1) * k], &mut tail[..k]);
                    let (a, b, g) = dot3_portable(k, x, y);
                    if let Some((cs, sn)) = jacobi_rotation(a, b, g, tol2) {
                        rotated = true;
                        rotate_portable(k, x, y, cs, sn);
                    }
                }
            }
        }
        if !all_finite(&c[..k * k]) {
            return false;
        }
        if !rotated {
            for i in 0..k {
                norm2[i] = dot3_portable(k, &c[i * k..], &c[i * k..]).0;
            }
            return true;
        }
    }
    false
}

/// [`jacobi_rotation`] of four pairs at once (the first four entries of each slice): cosines to
/// `c4`, sines to `s4`, and a bit mask of the lanes to rotate (clear where the pair is already
/// orthogonal; its cosine and sine are then not used). The same
/// correctly rounded operations as the scalar function, lane by lane, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn jacobi_rotations4(a: &[f64], b: &[f64], g: &[f64], tol2: f64, c4: &mut [f64], s4: &mut [f64]) -> i32 {
    use std::arch::x86_64::*;
    assert!(a.len() >= 4 && b.len() >= 4 && g.len() >= 4 && c4.len() >= 4 && s4.len() >= 4);
    let (av, bv, gv) = (_mm256_loadu_pd(a.as_ptr()), _mm256_loadu_pd(b.as_ptr()), _mm256_loadu_pd(g.as_ptr()));
    let one = _mm256_set1_pd(1.0);
    let sign = _mm256_set1_pd(-0.0);
    // skip where g² ≤ tol²·(a b) or g = 0 (ordered compares: a NaN lane rotates, as in the
    // scalar test, and the caller's finiteness check sees it)
    let gg = _mm256_mul_pd(gv, gv);
    let skip = _mm256_or_pd(
        _mm256_cmp_pd(gg, _mm256_mul_pd(_mm256_set1_pd(tol2), _mm256_mul_pd(av, bv)), _CMP_LE_OQ),
        _mm256_cmp_pd(gv, _mm256_setzero_pd(), _CMP_EQ_OQ),
    );
    let rot = !_mm256_movemask_pd(skip) & 0xf;
    let zeta = _mm256_div_pd(_mm256_sub_pd(bv, av), _mm256_mul_pd(_mm256_set1_pd(2.0), gv));
    // signum: ±1 with the sign of zeta (NaN stays NaN through the division below)
    let sg = _mm256_or_pd(_mm256_and_pd(zeta, sign), one);
    let az = _mm256_andnot_pd(sign, zeta);
    let t = _mm256_div_pd(sg, _mm256_add_pd(az, _mm256_sqrt_pd(_mm256_add_pd(one, _mm256_mul_pd(zeta, zeta)))));
    let cs = _mm256_div_pd(one, _mm256_sqrt_pd(_mm256_add_pd(one, _mm256_mul_pd(t, t))));
    let sn = _mm256_mul_pd(cs, t);
    _mm256_storeu_pd(c4.as_mut_ptr(), cs);
    _mm256_storeu_pd(s4.as_mut_ptr(), sn);
    rot
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn jacobi_rows_avx2(k: usize, c: &mut [f64], norm2: &mut [f64]) -> bool {
    let tol2 = k as f64 * f64::EPSILON * f64::EPSILON;
    let cp = c.as_mut_ptr();
    for i in 0..k {
        let r = cp.add(i * k);
        norm2[i] = dot3_avx2(k, r, r).0;
    }
    if k < 2 {
        return all_finite(&c[..k * k]);
    }
    sort_rows_by_norm(k, c, norm2);
    let cp = c.as_mut_ptr();
    let m = k + (k & 1);
    let (mut ps, mut qs) = ([0usize; JACOBI_BATCH], [0usize; JACOBI_BATCH]);
    for _ in 0..JACOBI_MAX_SWEEPS {
        let mut rotated = false;
        for r in 0..m - 1 {
            let mut i = 0;
            loop {
                let nb = next_pairs(k, m, r, &mut i, &mut ps, &mut qs);
                if nb == 0 {
                    break;
                }
                // the Gram triples of the batch, then its rotations four at a time, then the
                // rotations applied: the pairs are disjoint, so nothing waits on a rotation;
                // unused lanes hold an orthogonal pair of unit rows (skipped)
                let (mut a, mut b, mut g) = ([1.0; JACOBI_BATCH], [1.0; JACOBI_BATCH], [0.0; JACOBI_BATCH]);
                for l in 0..nb {
                    (a[l], b[l], g[l]) = dot3_avx2(k, cp.add(ps[l] * k), cp.add(qs[l] * k));
                }
                let (mut cs, mut sn) = ([0.0; JACOBI_BATCH], [0.0; JACOBI_BATCH]);
                let mut rot = 0u32;
                for blk in 0..nb.div_ceil(4) {
                    let o = 4 * blk;
                    rot |= (jacobi_rotations4(&a[o..o + 4], &b[o..o + 4], &g[o..o + 4], tol2, &mut cs[o..o + 4], &mut sn[o..o + 4])
                        as u32)
                        << o;
                }
                rotated |= rot != 0;
                for l in 0..nb {
                    if rot & (1 << l) != 0 {
                        rotate_avx2(k, cp.add(ps[l] * k), cp.add(qs[l] * k), cs[l], sn[l]);
                    }
                }
            }
        }
        if !all_finite(&c[..k * k]) {
            return false;
        }
        if !rotated {
            for i in 0..k {
                let r = cp.add(i * k);
                norm2[i] = dot3_avx2(k, r, r).0;
            }
            return true;
        }
    }
    false
}

/// Most blocks [`jacobi_rows_multi`] takes together.
pub const JACOBI_MULTI: usize = 8;

/// Largest order [`jacobi_rows_multi`] takes (at most 8 pairs a round per block).
pub const JACOBI_MULTI_MAX_ORDER: usize = 16;

/// [`jacobi_rows`] on several blocks of the same order `k` (`2 ≤ k ≤`
/// [`JACOBI_MULTI_MAX_ORDER`], at most [`JACOBI_MULTI`] blocks) side by side: round by round,
/// the Gram triples of every block's pairs, their rotations four at a time across the blocks,
/// then the rotations applied. A round of a small block has few pairs (four for `k = 9`), so on
/// its own it waits for its one vector of divisions and square roots; five blocks fill five.
/// Each block goes through exactly the operations of [`jacobi_rows`] (the same pairs in the same
/// order, the same rotations, sweeps until one rotates nothing: a converged block is left out of
/// the later sweeps), so the same bits. `ok[b]` is what [`jacobi_rows`] returns for block `b`.
pub fn jacobi_rows_multi(k: usize, c: &mut [&mut [f64]], norm2: &mut [&mut [f64]], ok: &mut [bool]) {
    let nb = c.len();
    assert!(
        nb <= JACOBI_MULTI && norm2.len() >= nb && ok.len() >= nb && (2..=JACOBI_MULTI_MAX_ORDER).contains(&k),
        "jacobi_rows_multi: too many blocks or order out of range"
    );
    assert!(
        c.iter().all(|b| b.len() >= k * k) && norm2.iter().all(|b| b.len() >= k),
        "jacobi_rows_multi: buffers too short"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if avx2() {
            // SAFETY: AVX2 and FMA are present (checked); lengths checked above; the kernel
            // touches c[b][..k²] and norm2[b][..k] only.
            unsafe { jacobi_rows_multi_avx2(k, c, norm2, ok) };
            return;
        }
    }
    for b in 0..nb {
        ok[b] = jacobi_rows_portable(k, c[b], norm2[b]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn jacobi_rows_multi_avx2(k: usize, c: &mut [&mut [f64]], norm2: &mut [&mut [f64]], ok: &mut [bool]) {
    const LANES: usize = JACOBI_MULTI * JACOBI_MULTI_MAX_ORDER / 2;
    let nblk = c.len();
    let tol2 = k as f64 * f64::EPSILON * f64::EPSILON;
    let mut active = [false; JACOBI_MULTI];
    for b in 0..nblk {
        let cp = c[b].as_mut_ptr();
        for i in 0..k {
            let r = cp.add(i * k);
            norm2[b][i] = dot3_avx2(k, r, r).0;
        }
        sort_rows_by_norm(k, c[b], norm2[b]);
        active[b] = true;
        ok[b] = false;
    }
    let m = k + (k & 1);
    let (mut ps, mut qs) = ([0usize; JACOBI_BATCH], [0usize; JACOBI_BATCH]);
    for _ in 0..JACOBI_MAX_SWEEPS {
        let mut rotated = [false; JACOBI_MULTI];
        for r in 0..m - 1 {
            let mut i = 0;
            loop {
                let np = next_pairs(k, m, r, &mut i, &mut ps, &mut qs);
                if np == 0 {
                    break;
                }
                // lanes slot·np + l: pair l of the slot-th active block; unused lanes hold an
                // orthogonal pair of unit rows (skipped)
                let (mut a, mut bb, mut g) = ([1.0; LANES], [1.0; LANES], [0.0; LANES]);
                let mut blk = [0usize; JACOBI_MULTI];
                let mut ns = 0;
                for b in 0..nblk {
                    if !active[b] {
                        continue;
                    }
                    let cp = c[b].as_mut_ptr();
                    for l in 0..np {
                        (a[ns * np + l], bb[ns * np + l], g[ns * np + l]) = dot3_avx2(k, cp.add(ps[l] * k), cp.add(qs[l] * k));
                    }
                    blk[ns] = b;
                    ns += 1;
                }
                let lanes = ns * np;
                let (mut cs, mut sn) = ([0.0; LANES], [0.0; LANES]);
                let mut rot = 0u64;
                for v in 0..lanes.div_ceil(4) {
                    let o = 4 * v;
                    rot |= (jacobi_rotations4(&a[o..o + 4], &bb[o..o + 4], &g[o..o + 4], tol2, &mut cs[o..o + 4], &mut sn[o..o + 4])
                        as u64)
                        << o;
                }
                for (slot, &b) in blk[..ns].iter().enumerate() {
                    let cp = c[b].as_mut_ptr();
                    for l in 0..np {
                        let lane = slot * np + l;
                        if rot & (1 << lane) != 0 {
                            rotated[b] = true;
                            rotate_avx2(k, cp.add(ps[l] * k), cp.add(qs[l] * k), cs[lane], sn[lane]);
                        }
                    }
                }
            }
        }
        let mut any = false;
        for b in 0..nblk {
            if !active[b] {
                continue;
            }
            if !all_finite(&c[b][..k * k]) {
                active[b] = false;
            } else if !rotated[b] {
                let cp = c[b].as_mut_ptr();
                for i in 0..k {
                    let r = cp.add(i * k);
                    norm2[b][i] = dot3_avx2(k, r, r).0;
                }
                ok[b] = true;
                active[b] = false;
            }
            any |= active[b];
        }
        if !any {
            return;
        }
    }
}

/// `x·y` over `n` entries (AVX2 + FMA, four lanes, then the tail).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn dot_avx2(n: usize, xp: *const f64, yp: *const f64) -> f64 {
    use std::arch::x86_64::*;
    let n4 = n - n % 4;
    let mut acc = _mm256_setzero_pd();
    let mut c = 0;
    while c < n4 {
        acc = _mm256_fmadd_pd(_mm256_loadu_pd(xp.add(c)), _mm256_loadu_pd(yp.add(c)), acc);
        c += 4;
    }
    let mut s = hsum(acc);
    while c < n {
        s += *xp.add(c) * *yp.add(c);
        c += 1;
    }
    s
}

#[inline(always)]
fn dot_portable(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn tridiagonalize_avx2(n: usize, m: &mut [f64], d: &mut [f64], e: &mut [f64]) {
    // SAFETY (of the closure): both slices are read over min(len) entries, within bounds.
    crate::conic::dense::tridiagonalize_with(n, m, d, e, |x, y| unsafe { dot_avx2(x.len().min(y.len()), x.as_ptr(), y.as_ptr()) })
}

/// Number of eigenvalues of the symmetric tridiagonal (`d`, `e[1..n]`) below `x` (Sturm count
/// of the LDLᵀ pivots of `T − x I`).
#[inline]
fn sturm_count(n: usize, d: &[f64], e2: &[f64], x: f64) -> usize {
    let mut c = 0;
    let mut q = 1.0f64;
    for i in 0..n {
        let qq = if q != 0.0 { q } else { f64::EPSILON * (e2[i].sqrt() + f64::MIN_POSITIVE) };
        q = d[i] - x - e2[i] / qq;
        if q < 0.0 {
            c += 1;
        }
    }
    c
}

/// Smallest eigenvalue of the symmetric `a` (`k × k` row-major) if it is negative, as a lower
/// bound within `rel` (relative) of it; `+∞` if `a ⪰ 0` (no pivot of `a − 0·I` negative in the
/// Sturm count, the exact test of the boundary); NaN if `a` is not finite. `work` holds
/// `k² + 3k`. `dense::min_eigenvalue_lower_bound`'s method (Householder, Sturm bisection from the
/// Gershgorin interval, the lower end returned) with vectorised dot products, the squared
/// off-diagonals kept, and the bisection skipped where no eigenvalue is negative.
pub fn negative_min_eigenvalue_lower_bound(k: usize, a: &[f64], rel: f64, work: &mut [f64]) -> f64 {
    if k == 0 {
        return f64::INFINITY;
    }
    if a[..k * k].iter().any(|x| !x.is_finite()) {
        return f64::NAN;
    }
    if k == 1 {
        return if a[0] >= 0.0 { f64::INFINITY } else { a[0] };
    }
    let (m, rest) = work.split_at_mut(k * k);
    let (diag, rest) = rest.split_at_mut(k);
    let (off, rest) = rest.split_at_mut(k);
    let e2 = &mut rest[..k];
    m.copy_from_slice(&a[..k * k]);
    #[cfg(target_arch = "x86_64")]
    let done = if avx2() {
        // SAFETY: AVX2 and FMA are present (checked).
        unsafe { tridiagonalize_avx2(k, m, diag, off) };
        true
    } else {
        false
    };
    #[cfg(not(target_arch = "x86_64"))]
    let done = false;
    if !done {
        crate::conic::dense::tridiagonalize_with(k, m, diag, off, dot_portable);
    }
    for i in 0..k {
        e2[i] = off[i] * off[i];
    }
    if sturm_count(k, diag, e2, 0.0) == 0 {
        return f64::INFINITY;
    }
    // Gershgorin lower end; the upper end 0 (an eigenvalue is below it)
    let mut lo = f64::INFINITY;
    for i in 0..k {
        let r = off[i].abs() + if i + 1 < k { off[i + 1].abs() } else { 0.0 };
        lo = lo.min(diag[i] - r);
    }
    let mut hi = 0.0f64;
    let scale = lo.abs().max(f64::MIN_POSITIVE);
    for _ in 0..200 {
        let width = hi - lo;
        if width <= 2.0 * f64::EPSILON * scale || width <= rel * lo.abs().max(hi.abs()) {
            break;
        }
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if sturm_count(k, diag, e2, mid) >= 1 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_sees_every_non_finite_value() {
        let mut v: Vec<f64> = (0..37).map(|q| (q as f64 - 18.0) * 1e300).collect();
        v.extend([f64::MAX, -f64::MAX, f64::MIN_POSITIVE, 5e-324, -0.0, 0.0]);
        assert!(all_finite(&v));
        assert!(all_finite(&[]));
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN] {
            for at in [0, 5, v.len() - 1] {
                let mut w = v.clone();
                w[at] = bad;
                assert!(!all_finite(&w), "{bad} at {at}");
            }
        }
    }

    #[test]
    fn jacobi_gives_the_singular_values_and_left_vectors() {
        type Jacobi = fn(usize, &mut [f64], &mut [f64]) -> bool;
        let paths: [(&str, Jacobi); 2] =
            [("dispatch", jacobi_rows), ("portable", jacobi_rows_portable)];
        for (k, (path, jacobi)) in [1usize, 2, 3, 5, 9, 24, 33].into_iter().flat_map(|k| paths.into_iter().map(move |p| (k, p))) {
            // B with a wide spread of singular values (graded rows)
            let b: Vec<f64> = (0..k * k)
                .map(|q| ((((q * 2654435761usize) % 1000) as f64) / 500.0 - 1.0) * 10f64.powi(-((q / k) as i32 % 6)))
                .collect();
            let mut c = vec![0.0; k * k]; // c = Bᵀ
            for i in 0..k {
                for j in 0..k {
                    c[j * k + i] = b[i * k + j];
                }
            }
            let mut n2 = vec![0.0; k];
            assert!(jacobi(k, &mut c, &mut n2), "{path}");
            let mut want: Vec<f64> = nalgebra::DMatrix::from_row_slice(k, k, &b).singular_values().iter().copied().collect();
            let mut got: Vec<f64> = n2.iter().map(|x| x.sqrt()).collect();
            want.sort_by(f64::total_cmp);
            got.sort_by(f64::total_cmp);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() <= 1e-12 * want[k - 1], "{path} k {k}: {got:?} vs {want:?}");
            }
            // rows orthogonal; u_i = row_i / σ_i satisfies Bᵀ u_i = σ_i v_i, i.e. B Bᵀ u_i = σ_i² u_i
            for p in 0..k {
                for q in 0..k {
                    let d: f64 = (0..k).map(|j| c[p * k + j] * c[q * k + j]).sum();
                    let want = if p == q { n2[p] } else { 0.0 };
                    assert!((d - want).abs() <= 1e-13 * (n2[p] * n2[q]).sqrt().max(1e-300) + 1e-300, "k {k} ({p}, {q})");
                }
                let s2 = n2[p];
                if s2 > 0.0 {
                    let u: Vec<f64> = (0..k).map(|j| c[p * k + j] / s2.sqrt()).collect();
                    let btu: Vec<f64> = (0..k).map(|j| (0..k).map(|i| b[i * k + j] * u[i]).sum()).collect();
                    let bbtu: Vec<f64> = (0..k).map(|i| (0..k).map(|j| b[i * k + j] * btu[j]).sum()).collect();
                    for i in 0..k {
                        assert!((bbtu[i] - s2 * u[i]).abs() <= 1e-12 * want[k - 1] * want[k - 1]);
                    }
                }
            }
        }
    }

    #[test]
    fn jacobi_multi_is_jacobi_block_by_block() {
        for k in [2usize, 3, 5, 9, 16] {
            // blocks converging after different numbers of sweeps, one not finite
            let nb = 6;
            let mut blocks: Vec<Vec<f64>> = (0..nb)
                .map(|b| {
                    (0..k * k)
                        .map(|q| ((((q + 31 * b) * 2654435761usize) % 1000) as f64 / 500.0 - 1.0) * 10f64.powi(-((q / k + b) as i32 % 5)))
                        .collect()
                })
                .collect();
            blocks[4][k + 1] = f64::NAN;
            let mut want = blocks.clone();
            let mut want_n2 = vec![vec![0.0; k]; nb];
            let want_ok: Vec<bool> = (0..nb).map(|b| jacobi_rows(k, &mut want[b], &mut want_n2[b])).collect();
            let mut n2 = vec![vec![0.0; k]; nb];
            let mut ok = vec![true; nb];
            {
                let mut cs: Vec<&mut [f64]> = blocks.iter_mut().map(|b| b.as_mut_slice()).collect();
                let mut ns: Vec<&mut [f64]> = n2.iter_mut().map(|b| b.as_mut_slice()).collect();
                jacobi_rows_multi(k, &mut cs, &mut ns, &mut ok);
            }
            assert_eq!(ok, want_ok, "k {k}");
            assert!(!ok[4]);
            for b in (0..nb).filter(|&b| want_ok[b]) {
                assert_eq!(blocks[b], want[b], "k {k} block {b}");
                assert_eq!(n2[b], want_n2[b], "k {k} block {b}");
            }
        }
    }

    #[test]
    fn negative_min_eigenvalue_is_a_close_lower_bound() {
        for k in [1usize, 2, 3, 9, 24] {
            for seed in 0..6usize {
                let mut a: Vec<f64> =
                    (0..k * k).map(|q| (((q + 31 * seed) * 2654435761usize) % 1000) as f64 / 500.0 - 1.0).collect();
                crate::conic::dense::symmetrize(k, &mut a);
                if seed % 2 == 1 {
                    for i in 0..k {
                        a[i * k + i] += 3.0 * k as f64; // positive definite
                    }
                }
                let exact =
                    nalgebra::DMatrix::from_row_slice(k, k, &a).symmetric_eigenvalues().iter().copied().fold(f64::INFINITY, f64::min);
                let mut work = vec![0.0; k * k + 3 * k];
                let got = negative_min_eigenvalue_lower_bound(k, &a, 1e-7, &mut work);
                if exact >= 0.0 {
                    assert_eq!(got, f64::INFINITY, "k {k} seed {seed}");
                } else {
                    assert!(got <= exact + 1e-14 && exact - got <= 2e-7 * exact.abs() + 1e-14, "k {k}: {got} vs {exact}");
                }
            }
        }
    }

    #[test]
    fn upper_gathered_product_matches_plain_loops() {
        for k in [1usize, 3, 4, 5, 8, 9, 13, 24] {
            let mut p: Vec<f64> = (0..k * k).map(|q| ((q * 13) % 7) as f64 - 3.0 + 0.01 * q as f64).collect();
            crate::conic::dense::symmetrize(k, &mut p);
            let rows: Vec<usize> = (0..k).filter(|r| r % 3 != 1).collect();
            let row_off: Vec<usize> = rows.iter().map(|r| r * k).collect();
            let t: Vec<f64> = (0..rows.len() * k).map(|q| ((q * 5) % 11) as f64 * 0.25 - 1.0).collect();
            let mut y = vec![f64::NAN; k * k];
            // every group from its first row to the end, but the first group from column 1
            let ranges: Vec<(usize, usize)> =
                (0..row_groups(k)).map(|g| (if g == 0 { 1.min(k) } else { group_start(k, g) }, k)).collect();
            upper_gathered_product(k, &p, &row_off, &t, &ranges, &mut y);
            for i in 0..k {
                let g = (0..row_groups(k)).rev().find(|&g| group_start(k, g) <= i).unwrap();
                for j in 0..k {
                    if j < ranges[g].0 {
                        assert!(y[i * k + j].is_nan(), "k {k} ({i}, {j}) written");
                        continue;
                    }
                    let want: f64 = rows.iter().enumerate().map(|(l, &r)| p[r * k + i] * t[l * k + j]).sum();
                    assert!((y[i * k + j] - want).abs() <= 1e-12 * (1.0 + want.abs()), "k {k} ({i}, {j})");
                }
            }
        }
    }

    #[test]
    fn svec_t_lt_matches_plain_loops() {
        for k in [1usize, 2, 3, 4, 5, 8, 9, 13, 24] {
            let t: Vec<f64> = (0..k * k).map(|q| ((q * 13) % 7) as f64 - 3.0 + 0.01 * q as f64).collect();
            let l: Vec<f64> = (0..k * k).map(|q| ((q * 5) % 11) as f64 * 0.25 - 1.0).collect();
            let d = k * (k + 1) / 2;
            let (mut fast, mut slow) = (vec![7.0; d], vec![7.0; d]);
            svec_t_lt(k, &t, &l, &mut fast);
            svec_t_lt_portable(k, &t, &l, &mut slow);
            for b in 0..k {
                for a in 0..=b {
                    let want: f64 = (0..k).map(|c| t[a * k + c] * l[b * k + c]).sum::<f64>() * if a == b { 1.0 } else { SQRT2 };
                    let q = b * (b + 1) / 2 + a;
                    assert!((fast[q] - want).abs() <= 1e-12 * (1.0 + want.abs()), "k {k} ({a}, {b})");
                    assert!((slow[q] - want).abs() <= 1e-12 * (1.0 + want.abs()));
                }
            }
        }
    }
}
