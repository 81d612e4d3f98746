//! The Schur contribution of a PSD block from low-rank forms of its columns (after SDPA's F1
//! formula, for the arrow-shaped columns of the per-step problem's large block).
//!
//! Each column's `G_j = smat(A[rows, j])` is written exactly as
//!
//! ```text
//!   G_j = Σ_t (e_{r_t} u_tᵀ + u_t e_{r_t}ᵀ)
//! ```
//!
//! over pivot rows `r_t` chosen greedily (the row touching most of the entries not yet taken,
//! then the next), `u_t` holding the entries of the pivot's row and column (a diagonal entry
//! halved): a column made of one row and column of the block plus a few other entries (an
//! "arrow") has two terms. With `p_t = P u_t` (`nnz(u_t)·k` flops each, `P` symmetric),
//!
//! ```text
//!   ⟨G_i, P G_j P⟩ = 2 Σ_{t ∈ i, s ∈ j} [ (p_t)_{r_s} (p_s)_{r_t} + P_{r_t r_s} u_tᵀ p_s ]
//! ```
//!
//! (`u_tᵀ p_s` over the entries of `u_t`), instead of the `nr·k²/2` flops of `P G_j P` per column
//! of the column-wise formula. [`LowRank::cost`] estimates the flops of both, so that a block
//! uses this form only where it is cheaper.

/// One entry of a block column: `(a, b)` with `a ≤ b`, its position in `A`'s data and its svec
/// scale (1 on the diagonal, 1/√2 off it).
#[derive(Debug, Clone, Copy)]
pub struct ColEntry {
    pub a: usize,
    pub b: usize,
    pub data: usize,
    pub scale: f64,
}

/// The terms of every column of one block and the work space of the build.
#[derive(Debug, Clone)]
pub struct LowRank {
    k: usize,
    /// Columns of `A` touching the block (increasing).
    cols: Vec<usize>,
    /// Per column, its terms `term_start[jj]..term_start[jj + 1]`.
    term_start: Vec<usize>,
    /// Per term: the pivot row `r_t`, and its entries `u_start[t]..u_start[t + 1]`.
    pivot: Vec<usize>,
    u_start: Vec<usize>,
    /// Per entry of a `u_t`: its row, its position in `A`'s data and its factor (1/√2 off the
    /// diagonal, 1/2 on it); `u_val` is refreshed from `A`'s values at every build.
    u_row: Vec<usize>,
    u_data: Vec<usize>,
    u_scale: Vec<f64>,
    u_val: Vec<f64>,
    /// `[p_1 … p_T]`, `p_t = P u_t` (`k × T` row-major), and `M = [u_tᵀ p_s]` (`T × T`, upper
    /// triangle).
    pt: Vec<f64>,
    m: Vec<f64>,
    /// The `p_t` as rows (`T × k`).
    pu: Vec<f64>,
}

impl LowRank {
    /// The terms of the columns `cols` of a block of order `k`; `entries[col_start[jj]..
    /// col_start[jj + 1]]` are the entries of column `cols[jj]`.
    pub fn new(k: usize, cols: &[usize], col_start: &[usize], entries: &[ColEntry]) -> Self {
        let (mut term_start, mut pivot, mut u_start) = (vec![0], Vec::new(), vec![0]);
        let (mut u_row, mut u_data, mut u_scale) = (Vec::new(), Vec::new(), Vec::new());
        let mut count = vec![0usize; k];
        for jj in 0..cols.len() {
            let ents = &entries[col_start[jj]..col_start[jj + 1]];
            let mut taken = vec![false; ents.len()];
            loop {
                count.fill(0);
                for (e, _) in ents.iter().zip(&taken).filter(|(_, &t)| !t) {
                    count[e.a] += 1;
                    if e.b != e.a {
                        count[e.b] += 1;
                    }
                }
                // the row touching most entries not yet taken (the first of equals)
                let (mut r, mut best) = (0, 0);
                for (i, &c) in count.iter().enumerate() {
                    if c > best {
                        (r, best) = (i, c);
                    }
                }
                if best == 0 {
                    break;
                }
                pivot.push(r);
                for (e, t) in ents.iter().zip(taken.iter_mut()) {
                    if *t || (e.a != r && e.b != r) {
                        continue;
                    }
                    *t = true;
                    let other = if e.a == r { e.b } else { e.a };
                    u_row.push(other);
                    u_data.push(e.data);
                    // off the diagonal G[a, b] = G[b, a] = v/√2 = u[other]; on it G[r, r] = v = 2 u[r]
                    u_scale.push(if e.a == e.b { 0.5 } else { e.scale });
                }
                u_start.push(u_row.len());
            }
            term_start.push(pivot.len());
        }
        let nt = pivot.len();
        LowRank {
            k,
            cols: cols.to_vec(),
            term_start,
            pivot,
            u_start,
            u_val: vec![0.0; u_row.len()],
            u_row,
            u_data,
            u_scale,
            pt: vec![0.0; k * nt],
            m: vec![0.0; nt * nt],
            pu: vec![0.0; nt * k],
        }
    }

    /// Estimated flops of a build in this form: the `p_t`, the upper triangle of `M`, and three
    /// per pair of terms.
    pub fn cost(&self) -> usize {
        let nt = self.pivot.len();
        let nnz = |t: usize| self.u_start[t + 1] - self.u_start[t];
        let mut c: usize = (0..nt).map(|t| nnz(t) * (self.k + nt - t)).sum();
        let mut before = 0; // terms of the columns ii ≤ jj
        for jj in 0..self.cols.len() {
            let terms = self.term_start[jj + 1] - self.term_start[jj];
            before += terms;
            c += 3 * terms * before;
        }
        c
    }

    /// Adds `Σ ⟨G_i, P G_j P⟩` to the upper triangle of `h` (`n × n` row-major; the columns
    /// are below `n`, checked by the caller) for the symmetric `k × k` row-major `p`.
    ///
    /// `pt = [p_1 … p_T]` (`k × T`, row `a` holds `(P u_t)_a` for all `t`) and the upper triangle
    /// of `M = [u_tᵀ p_s]` (`T × T`, row `t` a combination of the rows of `pt` on the entries of
    /// `u_t`) are formed first; every pair of terms is then three products.
    #[inline(always)]
    pub fn schur_add(&mut self, p: &[f64], data: &[f64], h: &mut [f64], n: usize) {
        let (k, nt) = (self.k, self.pivot.len());
        assert!(p.len() >= k * k, "LowRank::schur_add: P shorter than k²");
        for ((v, &q), &f) in self.u_val.iter_mut().zip(&self.u_data).zip(&self.u_scale) {
            *v = data[q] * f;
        }
        // p_t = P u_t = Σ u_t[a] P[a, :] (rows of the symmetric P), row t of `pu`; then `pt = puᵀ`
        for t in 0..nt {
            let pu = &mut self.pu[t * k..(t + 1) * k];
            pu.fill(0.0);
            for q in self.u_start[t]..self.u_start[t + 1] {
                let (v, row) = (self.u_val[q], &p[self.u_row[q] * k..(self.u_row[q] + 1) * k]);
                for (o, x) in pu.iter_mut().zip(row) {
                    *o += v * x;
                }
            }
        }
        for t in 0..nt {
            for (c, &x) in self.pu[t * k..(t + 1) * k].iter().enumerate() {
                self.pt[c * nt + t] = x;
            }
        }
        // M[t, s] = u_tᵀ p_s for s ≥ t, and for s < t within a column (the pairs read below)
        for t in 0..nt {
            let mt = &mut self.m[t * nt + t..(t + 1) * nt];
            mt.fill(0.0);
            for q in self.u_start[t]..self.u_start[t + 1] {
                let (v, row) = (self.u_val[q], &self.pt[self.u_row[q] * nt + t..(self.u_row[q] + 1) * nt]);
                for (o, x) in mt.iter_mut().zip(row) {
                    *o += v * x;
                }
            }
        }
        for jj in 0..self.cols.len() {
            for t in self.term_start[jj]..self.term_start[jj + 1] {
                for s in self.term_start[jj]..t {
                    self.m[t * nt + s] = self.m[s * nt + t];
                }
            }
        }
        let (pp, pup, ptp, mp, pivp) = (p.as_ptr(), self.pu.as_ptr(), self.pt.as_ptr(), self.m.as_ptr(), self.pivot.as_ptr());
        for jj in 0..self.cols.len() {
            let j = self.cols[jj];
            let (s0, s1) = (self.term_start[jj], self.term_start[jj + 1]);
            for ii in 0..=jj {
                let i = self.cols[ii];
                let mut acc = 0.0;
                for t in self.term_start[ii]..self.term_start[ii + 1] {
                    // SAFETY: t, s < nt = pivot.len(); pivots and rows are below k (built in `new`
                    // from entries of a block of order k); p has k² entries (asserted above), pu
                    // nt·k, pt k·nt, m nt²
                    unsafe {
                        let rt = *pivp.add(t);
                        let (pu, prow, ptrow, mrow) = (pup.add(t * k), pp.add(rt * k), ptp.add(rt * nt), mp.add(t * nt));
                        // (p_t)_{r_s} (p_s)_{r_t} + P_{r_t r_s} u_tᵀ p_s
                        for s in s0..s1 {
                            let rs = *pivp.add(s);
                            acc += *pu.add(rs) * *ptrow.add(s) + *prow.add(rs) * *mrow.add(s);
                        }
                    }
                }
                h[i * n + j] += 2.0 * acc;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conic::dense;

    /// Against `⟨G_i, P G_j P⟩` from full matrices, on arrow-shaped and scattered columns
    /// (diagonal entries included).
    #[test]
    fn matches_full_products() {
        let k = 7;
        let cols_entries: Vec<Vec<(usize, usize)>> = vec![
            vec![(0, 0), (0, 4), (1, 4), (2, 4), (4, 4)],
            vec![(0, 1), (0, 4), (1, 4), (2, 4), (0, 5), (1, 5), (3, 5), (4, 5)],
            vec![(2, 3)],
            vec![(6, 6), (1, 6), (3, 3)],
        ];
        let (mut cols, mut col_start, mut entries) = (Vec::new(), vec![0], Vec::new());
        let mut data = Vec::new();
        for (j, ents) in cols_entries.iter().enumerate() {
            for &(a, b) in ents {
                let scale = if a == b { 1.0 } else { std::f64::consts::FRAC_1_SQRT_2 };
                entries.push(ColEntry { a, b, data: data.len(), scale });
                data.push(((data.len() * 37 + 11) % 17) as f64 / 7.0 - 1.0);
            }
            cols.push(j);
            col_start.push(entries.len());
        }
        // a symmetric positive definite P
        let mut b = vec![0.0; k * k];
        for (q, x) in b.iter_mut().enumerate() {
            *x = ((q * 2654435761usize) % 1000) as f64 / 1000.0 - 0.5;
        }
        let (mut bt, mut p) = (vec![0.0; k * k], vec![0.0; k * k]);
        dense::transpose(k, &b, &mut bt);
        dense::matmul(k, &b, &bt, &mut p);
        let n = cols.len();
        let mut lr = LowRank::new(k, &cols, &col_start, &entries);
        let mut h = vec![0.0; n * n];
        lr.schur_add(&p, &data, &mut h, n);
        // G_j in full, then ⟨G_i, P G_j P⟩
        let g: Vec<Vec<f64>> = (0..n)
            .map(|j| {
                let mut m = vec![0.0; k * k];
                for e in &entries[col_start[j]..col_start[j + 1]] {
                    let v = data[e.data] * e.scale;
                    m[e.a * k + e.b] += v;
                    if e.a != e.b {
                        m[e.b * k + e.a] += v;
                    }
                }
                m
            })
            .collect();
        let (mut t, mut y) = (vec![0.0; k * k], vec![0.0; k * k]);
        for j in 0..n {
            dense::matmul(k, &p, &g[j], &mut t);
            dense::matmul(k, &t, &p, &mut y);
            for i in 0..=j {
                let want: f64 = g[i].iter().zip(&y).map(|(a, b)| a * b).sum();
                assert!((h[i * n + j] - want).abs() <= 1e-12 * (1.0 + want.abs()), "H[{i},{j}] {} != {want}", h[i * n + j]);
            }
        }
    }
}
