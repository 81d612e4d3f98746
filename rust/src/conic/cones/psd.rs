//! The cone of positive semidefinite `k × k` matrices in Clarabel's triangle convention
//! (`PSDTriangleConeT(k)`): a symmetric `S` is stored as the upper triangle column by column,
//! off-diagonal entries multiplied by √2, so that `svec(A)ᵀ svec(B) = tr(AB)`. Index of `(i, j)`,
//! `i ≤ j`: `j (j + 1) / 2 + i` (= numpy's `M[np.tril_indices(k)]` for symmetric `M`).
//!
//! Nesterov–Todd scaling as in CVXOPT (Vandenberghe 2010, §4): with `S = Lₛ Lₛᵀ`, `Z = L_z L_zᵀ`
//! and the SVD `L_zᵀ Lₛ = U Λ Vᵀ`, `R = Lₛ V Λ^{-1/2}`, `R⁻¹ = Λ^{-1/2} Uᵀ L_zᵀ`; then
//! `W(Z) = Rᵀ Z R = Λ = R⁻¹ S R⁻ᵀ = W⁻ᵀ(S)` and `(WᵀW)⁻¹(Y) = P Y P` with `P = R⁻ᵀR⁻¹`. Only
//! `R⁻¹` is formed: the Newton system is solved in the scaled space with `W⁻ᵀ` and its adjoint
//! `W⁻¹` alone, because `R` and `R⁻¹` computed separately stop being inverses to working
//! accuracy as `μ → 0` (their product drifts from `I` by `ε·cond(R)²`). The scaled point `λ` is
//! diagonal, so `λ∘u` and `λ\u` act entry-wise on svec vectors.
//!
//! Schur complement (SDPA's column-wise formula): for each column `j` of `A` that touches the
//! block, `Y_j = P G_j P` with `G_j = smat(A[rows, j])` is built from the non-zero rows of `G_j`
//! only (`T = G_j P` on those rows, then the upper triangle of `P[:, rows] T`, the columns of `P`
//! read as its rows), and `H_ij += ⟨G_i, Y_j⟩` runs over the stored entries of column `i`.

use super::super::dense;
use super::super::problem::CscPattern;
use super::kernels;

const SQRT2: f64 = std::f64::consts::SQRT_2;

/// Relative accuracy of the smallest eigenvalue in the step length (a lower bound is used).
const STEP_EIG_REL: f64 = 1e-7;

/// `y += a x` over equal-length slices (vectorises: no index arithmetic in the loop).
#[inline]
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// `y = a x` over equal-length slices.
#[inline]
fn scaled_copy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi = a * xi;
    }
}

/// svec index of `(i, j)` (any order) in a block of order `k`.
#[inline]
pub fn svec_index(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    j * (j + 1) / 2 + i
}

/// Length of svec of a `k × k` matrix.
pub fn svec_len(k: usize) -> usize {
    k * (k + 1) / 2
}

/// svec → full symmetric row-major `k × k`.
pub fn smat(k: usize, v: &[f64], m: &mut [f64]) {
    kernels::smat(k, v, m)
}

/// Symmetric row-major `k × k` → svec (the average of `m_ij` and `m_ji` is stored).
pub fn svec(k: usize, m: &[f64], v: &mut [f64]) {
    for j in 0..k {
        for i in 0..=j {
            v[j * (j + 1) / 2 + i] = if i == j { m[i * k + i] } else { (m[i * k + j] + m[j * k + i]) * (0.5 * SQRT2) };
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    a: usize,
    b: usize,
    /// Positions of `a` and `b` in the column's sorted list of distinct rows.
    pa: usize,
    pb: usize,
    data: usize,
    scale: f64,
    /// The entry's update of row `pa` (and, off the diagonal, of row `pb`) of the compact
    /// `T = G_j P` is the first to that row in its column: a scaled copy instead of an `axpy`
    /// into zeros (so `T` is never cleared).
    first_a: bool,
    first_b: bool,
}

/// One PSD block of the cone product, with its scaling and the work space of its kernels.
#[derive(Debug, Clone)]
pub struct PsdCone {
    /// First row of the block in `A`.
    pub offset: usize,
    /// Matrix order `k`.
    pub order: usize,
    /// `k (k + 1) / 2`.
    pub dim: usize,
    lambda: Vec<f64>,
    rinv: Vec<f64>,
    rinvt: Vec<f64>,
    p: Vec<f64>,
    // scratch (k × k)
    m1: Vec<f64>,
    m2: Vec<f64>,
    m3: Vec<f64>,
    m4: Vec<f64>,
    sig: Vec<f64>,
    eig_work: Vec<f64>,
    // pattern: columns of A touching the block, their entries and distinct rows
    cols: Vec<usize>,
    col_start: Vec<usize>,
    entries: Vec<Entry>,
    row_start: Vec<usize>,
    /// Per column, its distinct rows `r` as `r · k` (where row `r` of `P` starts).
    row_off: Vec<usize>,
    /// Per entry: the index of `Y[a, b]` in a row-major `k × k` buffer, and its weight in
    /// `⟨G_i, Y⟩` (`g` on the diagonal, `2g` off it; refreshed from A's values per build).
    yidx: Vec<usize>,
    weight: Vec<f64>,
    /// Per column `jj` and row group `g` of [`kernels::upper_gathered_product`], the columns of
    /// `Y` read for the rows of the group by the columns `ii ≤ jj` (`[lo, hi)`; `(0, 0)` if none):
    /// the only entries of `Y` formed (on the 24×24 block 160 of the 300 of the upper triangle).
    yrange: Vec<(usize, usize)>,
}

impl PsdCone {
    /// The block of order `order` starting at row `offset` of `pattern`.
    pub fn new(offset: usize, order: usize, pattern: &CscPattern) -> Self {
        let k = order;
        let dim = svec_len(k);
        // svec position → (i, j)
        let mut pos = vec![(0usize, 0usize); dim];
        for j in 0..k {
            for i in 0..=j {
                pos[svec_index(i, j)] = (i, j);
            }
        }
        let (mut cols, mut col_start, mut entries) = (Vec::new(), vec![0], Vec::new());
        let (mut row_start, mut rows) = (vec![0], Vec::new());
        let mut mark = vec![false; k];
        for j in 0..pattern.ncols {
            let before = entries.len();
            for p in pattern.indptr[j]..pattern.indptr[j + 1] {
                let r = pattern.indices[p];
                if r >= offset && r < offset + dim {
                    let (a, b) = pos[r - offset];
                    entries.push(Entry {
                        a,
                        b,
                        pa: 0,
                        pb: 0,
                        data: p,
                        scale: if a == b { 1.0 } else { 1.0 / SQRT2 },
                        first_a: false,
                        first_b: false,
                    });
                }
            }
            if entries.len() > before {
                cols.push(j);
                col_start.push(entries.len());
                for e in &entries[before..] {
                    for r in [e.a, e.b] {
                        if !mark[r] {
                            mark[r] = true;
                            rows.push(r);
                        }
                    }
                }
                let start = *row_start.last().unwrap_or(&0);
                rows[start..].sort_unstable();
                for &r in &rows[start..] {
                    mark[r] = false;
                }
                for e in entries[before..].iter_mut() {
                    e.pa = rows[start..].binary_search(&e.a).unwrap_or(0);
                    e.pb = rows[start..].binary_search(&e.b).unwrap_or(0);
                    e.first_a = !mark[e.a];
                    mark[e.a] = true;
                    if e.a != e.b {
                        e.first_b = !mark[e.b];
                        mark[e.b] = true;
                    }
                }
                for &r in &rows[start..] {
                    mark[r] = false;
                }
                row_start.push(rows.len());
            }
        }
        let ng = kernels::row_groups(k);
        let group_of = |a: usize| if a < 4 * (k / 4) { a / 4 } else { k / 4 + (a - 4 * (k / 4)) };
        let mut cur = vec![(usize::MAX, 0usize); ng];
        let mut yrange = Vec::with_capacity(cols.len() * ng);
        for jj in 0..cols.len() {
            for e in &entries[col_start[jj]..col_start[jj + 1]] {
                let g = group_of(e.a);
                cur[g] = (cur[g].0.min(e.b), cur[g].1.max(e.b + 1));
            }
            yrange.extend(cur.iter().map(|&(lo, hi)| if lo < hi { (lo, hi) } else { (0, 0) }));
        }
        let kk = k * k;
        let mut eye = vec![0.0; kk];
        for i in 0..k {
            eye[i * k + i] = 1.0;
        }
        PsdCone {
            offset,
            order: k,
            dim,
            lambda: vec![1.0; k],
            rinv: eye.clone(),
            rinvt: eye.clone(),
            p: eye,
            m1: vec![0.0; kk],
            m2: vec![0.0; kk],
            m3: vec![0.0; kk],
            m4: vec![0.0; kk],
            sig: vec![0.0; k],
            eig_work: vec![0.0; kk + 3 * k],
            yidx: entries.iter().map(|e| e.a * k + e.b).collect(),
            weight: vec![0.0; entries.len()],
            yrange,
            cols,
            col_start,
            entries,
            row_off: rows.iter().map(|&r| r * k).collect(),
            row_start,
        }
    }

    pub fn degree(&self) -> usize {
        self.order
    }

    pub fn identity_scaling(&mut self) {
        let k = self.order;
        self.lambda.fill(1.0);
        for buf in [&mut self.rinv, &mut self.rinvt, &mut self.p] {
            buf.fill(0.0);
            for i in 0..k {
                buf[i * k + i] = 1.0;
            }
        }
    }

    /// Nesterov–Todd scaling at `(s, z)`; false if either is not positive definite.
    ///
    /// The SVD `L_zᵀ Lₛ = U Λ Vᵀ` by one-sided Jacobi on the rows of `C = Lₛᵀ L_z` (the columns
    /// of `L_zᵀ Lₛ`): it ends with row `i` of `C` equal to `λ_i u_iᵀ`, so that
    /// `R⁻¹ = Λ^{-1/2} Uᵀ L_zᵀ = Λ^{-3/2} C L_zᵀ` without `V` or any allocation. If Jacobi does not
    /// converge (never seen), nalgebra's Golub–Kahan SVD is used as before.
    pub fn update_scaling(&mut self, s: &[f64], z: &[f64]) -> bool {
        if !self.scaling_begin(s, z) {
            return false;
        }
        let converged = kernels::jacobi_rows(self.order, &mut self.m3, &mut self.sig);
        self.scaling_end(converged)
    }

    /// [`PsdCone::update_scaling`] up to its Jacobi SVD: the Cholesky factors and `C = Lₛᵀ L_z`
    /// (in the buffers of [`PsdCone::jacobi_buffers`]); false if `s` or `z` is not positive
    /// definite (the scaling is then not updated). [`super::update_scalings`] runs the SVDs of
    /// several small blocks side by side between this and [`PsdCone::scaling_end`].
    pub fn scaling_begin(&mut self, s: &[f64], z: &[f64]) -> bool {
        let k = self.order;
        // m1 = Ls, m2 = Lz
        smat(k, s, &mut self.m1);
        smat(k, z, &mut self.m2);
        if !dense::cholesky(k, &mut self.m1) || !dense::cholesky(k, &mut self.m2) {
            return false;
        }
        // m3 = C = Lsᵀ Lz, m4 = Lzᵀ
        dense::transpose(k, &self.m1, &mut self.m4);
        dense::matmul(k, &self.m4, &self.m2, &mut self.m3);
        dense::transpose(k, &self.m2, &mut self.m4);
        true
    }

    /// `(C, σ²)`: the buffers [`kernels::jacobi_rows`] works on between
    /// [`PsdCone::scaling_begin`] and [`PsdCone::scaling_end`].
    pub fn jacobi_buffers(&mut self) -> (&mut [f64], &mut [f64]) {
        (&mut self.m3, &mut self.sig)
    }

    /// The rest of [`PsdCone::update_scaling`] after the Jacobi SVD (`converged`: what
    /// [`kernels::jacobi_rows`] returned); false if the scaling failed.
    pub fn scaling_end(&mut self, converged: bool) -> bool {
        let k = self.order;
        if converged {
            for i in 0..k {
                self.sig[i] = self.sig[i].sqrt();
            }
            if self.sig.iter().any(|&x| !(x > 0.0 && x.is_finite())) {
                return false;
            }
            self.lambda.copy_from_slice(&self.sig);
            // R⁻¹ = Λ^{-3/2} C Lzᵀ
            dense::matmul(k, &self.m3, &self.m4, &mut self.m1);
            for i in 0..k {
                let f = 1.0 / (self.lambda[i] * self.lambda[i].sqrt());
                for j in 0..k {
                    self.rinv[i * k + j] = self.m1[i * k + j] * f;
                }
            }
        } else {
            // m3 = Lzᵀ Ls (C was rotated: rebuild from the factors m4 = Lzᵀ, m1 = Ls)
            dense::matmul(k, &self.m4, &self.m1, &mut self.m3);
            // SVD: m3 = U Λ Vᵀ; U → rinv (temp), V → m1 (not needed)
            if !dense::svd(k, &self.m3, &mut self.rinv, &mut self.sig, &mut self.m1) {
                return false;
            }
            if self.sig.iter().any(|&x| !(x > 0.0 && x.is_finite())) {
                return false;
            }
            self.lambda.copy_from_slice(&self.sig);
            // R⁻¹ = Λ^{-1/2} Uᵀ L_zᵀ: m3 = Uᵀ, m4 = L_zᵀ
            dense::transpose(k, &self.rinv, &mut self.m3);
            dense::matmul(k, &self.m3, &self.m4, &mut self.m1);
            for i in 0..k {
                let f = 1.0 / self.lambda[i].sqrt();
                for j in 0..k {
                    self.rinv[i * k + j] = self.m1[i * k + j] * f;
                }
            }
        }
        dense::transpose(k, &self.rinv, &mut self.rinvt);
        dense::matmul(k, &self.rinvt, &self.rinv, &mut self.p);
        dense::symmetrize(k, &mut self.p);
        true
    }

    pub fn lambda_sq(&self, out: &mut [f64]) {
        out.fill(0.0);
        for i in 0..self.order {
            out[svec_index(i, i)] = self.lambda[i] * self.lambda[i];
        }
    }

    pub fn add_e(&self, out: &mut [f64], a: f64) {
        for i in 0..self.order {
            out[svec_index(i, i)] += a;
        }
    }

    /// `λ \ v`: the `u` with `λ∘u = v` (entry-wise for diagonal `λ`).
    pub fn lambda_inv_circ(&self, v: &[f64], out: &mut [f64]) {
        for j in 0..self.order {
            for i in 0..=j {
                let q = svec_index(i, j);
                out[q] = 2.0 * v[q] / (self.lambda[i] + self.lambda[j]);
            }
        }
    }

    /// Jordan product `svec((AB + BA)/2)`.
    pub fn circ(&mut self, a: &[f64], b: &[f64], out: &mut [f64]) {
        let k = self.order;
        smat(k, a, &mut self.m1);
        smat(k, b, &mut self.m2);
        dense::matmul(k, &self.m1, &self.m2, &mut self.m3);
        svec(k, &self.m3, out); // svec averages m3 and m3ᵀ = (AB + BA)/2
    }

    /// `out = svec(L · smat(v) · Lᵀ)` with `L = R⁻¹` (`inverse_t`) or `R⁻ᵀ`: `T = L V` by the
    /// AVX2 product, then only the upper triangle of `T Lᵀ` (symmetric), written in svec order.
    fn congruence(&mut self, inverse_t: bool, v: &[f64], out: &mut [f64]) {
        let k = self.order;
        kernels::smat(k, v, &mut self.m1);
        let l = if inverse_t { &self.rinv } else { &self.rinvt };
        dense::matmul(k, l, &self.m1, &mut self.m2);
        kernels::svec_t_lt(k, &self.m2, l, out);
    }

    /// `W⁻ᵀ v = R⁻¹ V R⁻ᵀ`.
    pub fn w_inv_t(&mut self, v: &[f64], out: &mut [f64]) {
        self.congruence(true, v, out)
    }

    /// `W⁻¹ v = R⁻ᵀ V R⁻¹`.
    pub fn w_inv(&mut self, v: &[f64], out: &mut [f64]) {
        self.congruence(false, v, out)
    }

    /// Largest `α` with `λ + α d ⪰ 0` (infinity if none binds; NaN if `d` is not finite), where
    /// it is below `bound`: a block that cannot bind below `bound` returns infinity without its
    /// eigenvalue (the Cholesky factorisation of `I + bound·M` succeeds, `M = Λ^{-1/2} smat(d)
    /// Λ^{-1/2}`, i.e. `λ_min(M) > −1/bound`: `k³/3` flops instead of a tridiagonal reduction
    /// and its bisection). `bound = ∞` always computes the eigenvalue.
    pub fn step_length(&mut self, d: &[f64], bound: f64) -> f64 {
        let k = self.order;
        // m1 = Λ^{-1/2} smat(d) Λ^{-1/2}, built from the svec entries (f = λ^{-1/2} in sig);
        // the lower triangle of m2 = I + bound·m1 beside it when bound is finite
        for i in 0..k {
            self.sig[i] = 1.0 / self.lambda[i].sqrt();
        }
        let check = bound.is_finite() && bound > 0.0;
        let (m, c, f) = (&mut self.m1, &mut self.m2, &self.sig);
        let mut q = 0;
        for j in 0..k {
            let fj = f[j] * std::f64::consts::FRAC_1_SQRT_2;
            for i in 0..j {
                let y = d[q] * f[i] * fj;
                m[i * k + j] = y;
                m[j * k + i] = y;
                c[j * k + i] = bound * y;
                q += 1;
            }
            let y = d[q] * f[j] * f[j];
            m[j * k + j] = y;
            c[j * k + j] = 1.0 + bound * y;
            q += 1;
        }
        if check && dense::cholesky(k, c) {
            return f64::INFINITY;
        }
        // a lower bound on λ_min within 1e-7 (relative): the step is then at most 1e-7 short of the
        // boundary, never past it (the caller takes a fraction 0.99 of it anyway); +∞ where the
        // Sturm count finds no negative eigenvalue
        let e = kernels::negative_min_eigenvalue_lower_bound(k, &self.m1, STEP_EIG_REL, &mut self.eig_work);
        if e.is_nan() {
            f64::NAN
        } else if e >= 0.0 {
            f64::INFINITY
        } else {
            -1.0 / e
        }
    }

    /// Smallest `t` with `smat(v) + t I ⪰ 0` (= −λ_min).
    pub fn max_shift(&mut self, v: &[f64]) -> f64 {
        let k = self.order;
        smat(k, v, &mut self.m1);
        -dense::min_eigenvalue(k, &self.m1, &mut self.eig_work)
    }

    /// Adds this block's `Σ ⟨G_i, P G_j P⟩` to the upper triangle of `h` (`n × n` row-major).
    pub fn schur_add(&mut self, data: &[f64], h: &mut [f64], n: usize) {
        assert!(h.len() >= n * n, "schur_add: h shorter than n²");
        assert!(self.cols.last().is_none_or(|&c| c < n), "schur_add: a column of A beyond n");
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: AVX2 and FMA are present (checked); the body is the safe code below,
                // compiled for them (its loops are vectorised 4 wide with FMA).
                unsafe { self.schur_add_avx2(data, h, n) };
                return;
            }
        }
        self.schur_add_body(data, h, n)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn schur_add_avx2(&mut self, data: &[f64], h: &mut [f64], n: usize) {
        self.schur_add_body(data, h, n)
    }

    #[inline(always)]
    fn schur_add_body(&mut self, data: &[f64], h: &mut [f64], n: usize) {
        let k = self.order;
        let (t, y, p) = (&mut self.m1, &mut self.m2, &self.p);
        for (w, e) in self.weight.iter_mut().zip(&self.entries) {
            *w = data[e.data] * e.scale * if e.a == e.b { 1.0 } else { 2.0 };
        }
        for jj in 0..self.cols.len() {
            let j = self.cols[jj];
            let ents = &self.entries[self.col_start[jj]..self.col_start[jj + 1]];
            // T = G_j P on the rows of G_j, compact (one row per distinct row of G_j); every row
            // of T is written first by a scaled copy (`first_*`), so T is not cleared
            for e in ents {
                let g = data[e.data] * e.scale;
                let (pb, ta) = (&p[e.b * k..(e.b + 1) * k], &mut t[e.pa * k..(e.pa + 1) * k]);
                if e.first_a {
                    scaled_copy(g, pb, ta);
                } else {
                    axpy(g, pb, ta);
                }
                if e.a != e.b {
                    let (pa, tb) = (&p[e.a * k..(e.a + 1) * k], &mut t[e.pb * k..(e.pb + 1) * k]);
                    if e.first_b {
                        scaled_copy(g, pa, tb);
                    } else {
                        axpy(g, pa, tb);
                    }
                }
            }
            // Y = P[:, rows] · T on the entries read below only (`yrange`: within the upper
            // triangle, the entries have a ≤ b), without a gathered copy of P[:, rows] (SDPA's F2
            // on the rows of G_j)
            let ng = kernels::row_groups(k);
            let rows = &self.row_off[self.row_start[jj]..self.row_start[jj + 1]];
            kernels::upper_gathered_product(k, p, rows, t, &self.yrange[jj * ng..(jj + 1) * ng], y);
            // H_ij += ⟨G_i, Y⟩ for the columns i ≤ j of the block (entries have a ≤ b; Y is
            // symmetric, so an off-diagonal entry counts 2 Y[a, b]); two accumulators: the
            // columns of the 24×24 block have ~26 entries
            let (wp, qp, yp) = (self.weight.as_ptr(), self.yidx.as_ptr(), y.as_ptr());
            for ii in 0..=jj {
                // SAFETY: ii + 1 < col_start.len() = cols.len() + 1; col_start[ii + 1] ≤
                // entries.len() = weight.len() = yidx.len(); yidx entries are a·k + b < k² ≤
                // y.len() (built in `new`); cols < n (asserted in `schur_add`) and j < n, so
                // i·n + j < n² ≤ h.len()
                unsafe {
                    let i = *self.cols.get_unchecked(ii);
                    let (lo, hi) = (*self.col_start.get_unchecked(ii), *self.col_start.get_unchecked(ii + 1));
                    let (mut a0, mut a1) = (0.0, 0.0);
                    let mut c = lo;
                    while c + 1 < hi {
                        a0 += *wp.add(c) * *yp.add(*qp.add(c));
                        a1 += *wp.add(c + 1) * *yp.add(*qp.add(c + 1));
                        c += 2;
                    }
                    if c < hi {
                        a0 += *wp.add(c) * *yp.add(*qp.add(c));
                    }
                    *h.get_unchecked_mut(i * n + j) += a0 + a1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pd(k: usize, seed: usize) -> Vec<f64> {
        let mut b = vec![0.0; k * k];
        for (q, x) in b.iter_mut().enumerate() {
            *x = (((q + seed) * 2654435761usize) % 1000) as f64 / 1000.0 - 0.5;
        }
        let mut bt = vec![0.0; k * k];
        dense::transpose(k, &b, &mut bt);
        let mut a = vec![0.0; k * k];
        dense::matmul(k, &b, &bt, &mut a);
        for i in 0..k {
            a[i * k + i] += 0.1;
        }
        a
    }

    #[test]
    fn svec_round_trip_and_inner_product() {
        let k = 4;
        let (a, b) = (pd(k, 1), pd(k, 2));
        let (mut va, mut vb, mut back) = (vec![0.0; 10], vec![0.0; 10], vec![0.0; 16]);
        svec(k, &a, &mut va);
        svec(k, &b, &mut vb);
        smat(k, &va, &mut back);
        for q in 0..16 {
            assert!((back[q] - a[q]).abs() < 1e-15);
        }
        let tr: f64 = (0..k).flat_map(|i| (0..k).map(move |j| (i, j))).map(|(i, j)| a[i * k + j] * b[j * k + i]).sum();
        let dot: f64 = va.iter().zip(&vb).map(|(x, y)| x * y).sum();
        assert!((tr - dot).abs() < 1e-12);
        assert_eq!(svec_index(1, 3), svec_index(3, 1));
        assert_eq!(svec_index(3, 3), 9);
    }

    #[test]
    fn nt_scaling_identities() {
        let k = 5;
        let pat = CscPattern::new(15, 0, vec![0], vec![]).unwrap();
        let mut c = PsdCone::new(0, k, &pat);
        let (sm, zm) = (pd(k, 3), pd(k, 7));
        let (mut s, mut z) = (vec![0.0; 15], vec![0.0; 15]);
        svec(k, &sm, &mut s);
        svec(k, &zm, &mut z);
        assert!(c.update_scaling(&s, &z));
        let mut lam = vec![0.0; 15];
        for i in 0..k {
            lam[svec_index(i, i)] = c.lambda[i];
        }
        // W⁻ᵀ s = λ and W⁻¹ λ = z
        let (mut a, mut b) = (vec![0.0; 15], vec![0.0; 15]);
        c.w_inv_t(&s, &mut a);
        c.w_inv(&lam, &mut b);
        for q in 0..15 {
            assert!((a[q] - lam[q]).abs() < 1e-10, "W⁻ᵀ s != λ");
            assert!((b[q] - z[q]).abs() < 1e-10, "W⁻¹ λ != z");
        }
        // W⁻¹ is the adjoint of W⁻ᵀ: ⟨W⁻ᵀ u, v⟩ = ⟨u, W⁻¹ v⟩
        let u: Vec<f64> = (0..15).map(|q| (q as f64 * 0.37).sin()).collect();
        let v: Vec<f64> = (0..15).map(|q| (q as f64 * 0.71).cos()).collect();
        c.w_inv_t(&u, &mut a);
        c.w_inv(&v, &mut b);
        let l: f64 = a.iter().zip(&v).map(|(x, y)| x * y).sum();
        let r: f64 = u.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((l - r).abs() < 1e-10);
        // λ \ (λ∘v) = v
        let v: Vec<f64> = (0..15).map(|q| q as f64 * 0.1 - 0.7).collect();
        let mut lv = vec![0.0; 15];
        let mut l = vec![0.0; 15];
        c.circ(&lam, &v, &mut lv);
        c.lambda_inv_circ(&lv, &mut l);
        for q in 0..15 {
            assert!((l[q] - v[q]).abs() < 1e-12);
        }
    }

    #[test]
    fn exact_max_step() {
        let k = 3;
        let pat = CscPattern::new(6, 0, vec![0], vec![]).unwrap();
        let mut c = PsdCone::new(0, k, &pat);
        c.identity_scaling(); // λ = e
                              // d = −2 I: boundary at α = 1/2
        let mut d = vec![0.0; 6];
        c.add_e(&mut d, -2.0);
        assert!((c.step_length(&d, f64::INFINITY) - 0.5).abs() < 1e-14);
        assert!((c.step_length(&d, 0.6) - 0.5).abs() < 1e-14);
        assert_eq!(c.step_length(&d, 0.4), f64::INFINITY);
        c.add_e(&mut d, 4.0);
        assert_eq!(c.step_length(&d, f64::INFINITY), f64::INFINITY);
        assert!((c.max_shift(&d) + 2.0).abs() < 1e-14);
    }
}
