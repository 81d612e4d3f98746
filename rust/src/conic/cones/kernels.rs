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

#[cfg(test)]
mod tests {
    use super::*;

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
