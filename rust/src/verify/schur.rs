//! Check 4 of [`Verifier::check`]: the spectral radii of the closed loops, the LFT model's at the
//! 2^nq vertices of δ (eq. 28) and the exact-ZOH ones on the δ grid. Each closed loop is written
//! straight into one row-major work array ([`eig::RadiusWork`]), reused for all of them: no
//! matrix is allocated per closed loop.

use nalgebra::DMatrix;

use super::{eig, Dims, Verifier};

/// `out = a + b c` (row-major n × m), `a` (n × m), `b` (n × p), `c` (p × m) column-major; the
/// sum over p in order from 0, as nalgebra's product of these shapes. `s`: n entries of work.
fn plus_product(out: &mut [f64], a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, s: &mut [f64]) {
    let (n, m) = (a.nrows(), a.ncols());
    let s = &mut s[..n];
    for (j, (a_j, c_j)) in a.as_slice().chunks_exact(n).zip(c.as_slice().chunks_exact(c.nrows())).enumerate() {
        s.fill(0.0);
        for (b_q, c_qj) in b.as_slice().chunks_exact(n).zip(c_j) {
            for (si, bi) in s.iter_mut().zip(b_q) {
                *si += bi * c_qj;
            }
        }
        for (i, (ai, si)) in a_j.iter().zip(s.iter()).enumerate() {
            out[i * m + j] = ai + si;
        }
    }
}

impl Verifier {
    /// (max over the 2^nq δ vertices of ρ(Ad + Bud K + E1d δ (F1d + F2d K)), max over the exact
    /// closed loops of ρ(Ad(δ) + Bud(δ) K)), each ≥ 0.
    pub(super) fn schur_radii(&self, k: &DMatrix<f64>) -> (f64, f64) {
        let Dims { n, nq, .. } = self.dims;
        let mut col = vec![0.0; n];
        let mut acl = vec![0.0; n * n]; // Ad + Bud K, row-major
        plus_product(&mut acl, &self.m.ad, &self.m.bud, k, &mut col);
        let fk = &self.m.f1d + &self.m.f2d * k; // (nq, n)
        let (e1, fk) = (self.m.e1d.as_slice(), fk.as_slice());
        let mut work = eig::RadiusWork::new(n);
        let mut r_lft = 0.0_f64;
        let mut sign = vec![0.0; nq];
        for vert in 0..(1usize << nq) {
            // the order of itertools.product((-1, 1), repeat=nq): the first channel varies slowest
            for (j, s) in sign.iter_mut().enumerate() {
                *s = if (vert >> (nq - 1 - j)) & 1 == 0 { -1.0 } else { 1.0 };
            }
            let h = work.matrix();
            for i in 0..n {
                for j in 0..n {
                    let mut s = 0.0;
                    for q in 0..nq {
                        s += (sign[q] * e1[q * n + i]) * fk[j * nq + q];
                    }
                    h[i * n + j] = acl[i * n + j] + s;
                }
            }
            r_lft = r_lft.max(work.radius());
        }
        let mut r_ex = 0.0_f64;
        for (ad, bud) in &self.exact {
            plus_product(work.matrix(), ad, bud, k, &mut col);
            r_ex = r_ex.max(work.radius());
        }
        (r_lft, r_ex)
    }
}
