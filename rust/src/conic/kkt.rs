//! The Newton system of the homogeneous embedding, reduced to the normal equations
//! (Schur complement) `H = Aᵀ (WᵀW)⁻¹ A = ÂᵀÂ`, `Â = W⁻ᵀA` (`n × n`, dense Cholesky), apart
//! from the IPM loop.
//!
//! Each direction solves, in the scaled space (`v = W Δz`, `b̂ = W⁻ᵀ b`), for given right-hand
//! sides `(r_x, r̂, r_τ)` and `k_t = κ/τ`,
//!
//! ```text
//!   Âᵀ v + q Δτ                 = r_x
//!   Â Δx − v − b̂ Δτ             = r̂
//!   qᵀ Δx + b̂ᵀ v − k_t Δτ       = r_τ
//! ```
//!
//! by two solves with `H` (the second, for the `Δτ` column `(−q, b̂)`, is shared by all directions
//! of an iteration) and iterative refinement on these three equations. Only `W⁻ᵀ` and its adjoint
//! `W⁻¹` appear (both from the same `R⁻¹`), so the refinement converges to working accuracy; it
//! also removes the static and dynamic regularisation of the Cholesky factorisation.
//!
//! The second equation holds by construction: every solve sets `v = Â Δx − r̂` from the product
//! `Â Δx` it formed, so the refinement keeps `Â Δx` as the sum of the products of its pieces
//! (`Â Δx₀ + Δτ Â x₁ + Σ Â c_x`) instead of forming `W⁻ᵀ A Δx` again at every residual. A fresh
//! product would differ from that sum by its own rounding only (`ε ‖R⁻¹‖² ‖A Δx‖`), which no
//! refinement step can remove; the residual of the second equation is measured from the kept
//! sum (it is then rounding of vector sums), and a correction takes it into `v` (`c_v = Â c_x − e₂`)
//! without the `W⁻¹ e₂` term in its `Δx` (it comes back through `e₁` at the next step). A
//! residual thus costs one `W⁻¹` and one `Aᵀ` product, a correction one `W⁻ᵀ` and one `A`
//! product (instead of two and two each).

use super::cones::Cone;
use super::dense;
use super::problem::CscPattern;
use super::settings::Settings;

/// `out = W⁻ᵀ v` (`inverse_t`) or `W⁻¹ v`, block by block.
pub fn scale(cones: &mut [Cone], inverse_t: bool, v: &[f64], out: &mut [f64]) {
    for c in cones.iter_mut() {
        let (o, d) = (c.offset(), c.dim());
        let (vi, oi) = (&v[o..o + d], &mut out[o..o + d]);
        if inverse_t {
            c.w_inv_t(vi, oi)
        } else {
            c.w_inv(vi, oi)
        }
    }
}

/// `out = A x`.
pub fn a_mul(p: &CscPattern, data: &[f64], x: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for j in 0..p.ncols {
        let xj = x[j];
        if xj != 0.0 {
            let (lo, hi) = (p.indptr[j], p.indptr[j + 1]);
            // zipped slices: one bounds check per entry (the row) instead of three
            for (&r, &a) in p.indices[lo..hi].iter().zip(&data[lo..hi]) {
                out[r] += a * xj;
            }
        }
    }
}

/// `out = Aᵀ z`.
pub fn at_mul(p: &CscPattern, data: &[f64], z: &[f64], out: &mut [f64]) {
    for j in 0..p.ncols {
        let (lo, hi) = (p.indptr[j], p.indptr[j + 1]);
        let mut v = 0.0;
        for (&r, &a) in p.indices[lo..hi].iter().zip(&data[lo..hi]) {
            v += a * z[r];
        }
        out[j] = v;
    }
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub fn norm_inf(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Work space of the normal equations; sized once per pattern.
#[derive(Debug, Clone)]
pub struct Kkt {
    n: usize,
    h: Vec<f64>,
    /// Jacobi scaling `D = diag(H)^{-1/2}`: the factor is of `D H D` (unit diagonal).
    dscale: Vec<f64>,
    /// `b̂ = W⁻ᵀ b` at the current scaling.
    bhat: Vec<f64>,
    /// Solution of the `Δτ` column: `Âᵀv₁ = −q`, `Â x₁ − v₁ = b̂`.
    x1: Vec<f64>,
    v1: Vec<f64>,
    mq: Vec<f64>,
    tm: Vec<f64>,
    tx: Vec<f64>,
    e1: Vec<f64>,
    e2: Vec<f64>,
    cx: Vec<f64>,
    cv: Vec<f64>,
    /// `Â x₁` of the `Δτ` column, `Â Δx` of the current direction (kept as the sum of the
    /// products of its pieces, see the module docs) and `Â c_x` of the last correction.
    ax1: Vec<f64>,
    adx: Vec<f64>,
    acx: Vec<f64>,
    /// `W⁻¹ v` at the point of the last residual evaluation ([`Kkt::residual`]);
    /// `products_current` says it belongs to the direction [`Kkt::solve`] returned (false
    /// when refinement undid its last step), so that the caller reuses it.
    wv: Vec<f64>,
    products_current: bool,
    /// Pivots replaced by dynamic regularisation in the last factorisation.
    pub dynamic_pivots: usize,
    /// `D H D` before the factorisation, to factor again at a higher [`Kkt::level`].
    hsave: Vec<f64>,
    /// Pivot order of the pivoted factorisation (level 2).
    perm: Vec<usize>,
    tp: Vec<f64>,
    /// Escalation level of this factorisation (0 at every [`Kkt::factor`]): 0 = Cholesky with the
    /// settings' regularisation, 1 = with static regularisation [`ESCALATED_REGULARIZATION`] in
    /// addition, 2 = Cholesky with diagonal pivoting ([`dense::cholesky_pivoted`]). Iterative
    /// refinement removes the regularisation at every level. A level fails on a non-finite pivot
    /// and on a factor with an entry above [`FACTOR_GROWTH_LIMIT`].
    level: u8,
    /// Refinement residual of the last [`Kkt::solve`] and its acceptance bound.
    last_residual: f64,
    last_bound: f64,
}

/// Static regularisation added to the unit diagonal of `D H D` at escalation level 1.
pub const ESCALATED_REGULARIZATION: f64 = 1e-10;

/// Largest entry of a Cholesky factor `L` of `D H D` taken as a factorisation. `D H D` has a unit
/// diagonal and is positive semidefinite, so every row of `L` has `Σ_k L_ik² = 1` (plus the
/// regularisation) and `|L_ik| ≤ 1`; a replaced pivot (`dynamic_regularization_delta` for a pivot
/// at or below `dynamic_regularization_eps`) keeps that. Entries far above 1 are rounding that
/// has run away (entries of 1e130 were "factored" on a per-step SDP whose dual is 1e8 — a NaN
/// direction the next moment, tests/test_conic_endgame.py's step scalings): the level fails and
/// the next one is tried.
pub const FACTOR_GROWTH_LIMIT: f64 = 1e8;

/// Largest `|L_ij|`, `j < i`, of the factor in the lower triangle of `l` (`n × n`, row-major);
/// infinity if an entry is NaN.
fn factor_growth(n: usize, l: &[f64]) -> f64 {
    let mut g = 0.0f64;
    for i in 1..n {
        for v in &l[i * n..i * n + i] {
            if v.is_nan() {
                return f64::INFINITY;
            }
            g = g.max(v.abs());
        }
    }
    g
}

/// A direction is accurate when the residual of the three equations after refinement is at
/// most this times `1 + ‖rhs‖∞`; otherwise the factorisation is escalated ([`Kkt::escalate`]).
pub const DIRECTION_ACCEPT_TOL: f64 = 1e-9;

/// The data of one solve, borrowed.
pub struct Data<'a> {
    pub pattern: &'a CscPattern,
    pub a: &'a [f64],
    pub q: &'a [f64],
    pub b: &'a [f64],
}

/// Right-hand sides `(r_x, r̂, r_τ, k_t)`; `k_t = NaN` leaves the `Δτ` column and the third
/// equation out (`Δτ = 0`): the initial point's least-squares systems.
pub type Rhs<'a> = (&'a [f64], &'a [f64], f64, f64);

impl Kkt {
    pub fn new(n: usize, m: usize) -> Self {
        let v = |k: usize| vec![0.0; k];
        Kkt {
            n,
            h: v(n * n),
            dscale: v(n),
            bhat: v(m),
            x1: v(n),
            v1: v(m),
            mq: v(n),
            tm: v(m),
            tx: v(n),
            e1: v(n),
            e2: v(m),
            cx: v(n),
            cv: v(m),
            ax1: v(m),
            adx: v(m),
            acx: v(m),
            wv: v(m),
            products_current: false,
            dynamic_pivots: 0,
            hsave: v(n * n),
            perm: vec![0; n],
            tp: v(n),
            level: 0,
            last_residual: 0.0,
            last_bound: f64::INFINITY,
        }
    }

    /// Builds `H = Aᵀ (WᵀW)⁻¹ A` at the cones' current scaling and factors `D H D + ε I`
    /// (`D = diag(H)^{-1/2}`, so the regularisation thresholds are relative to a unit diagonal).
    /// Returns false if the factorisation failed (non-finite pivot).
    /// Adds the seconds spent to `phase[0]` (build) and `phase[1]` (Cholesky).
    pub fn factor(&mut self, d: &Data<'_>, cones: &mut [Cone], st: &Settings, phase: &mut [f64; 5]) -> bool {
        let n = self.n;
        let t0 = std::time::Instant::now();
        self.h.fill(0.0);
        for c in cones.iter_mut() {
            c.schur_add(d.a, &mut self.h, n);
        }
        phase[0] += t0.elapsed().as_secs_f64();
        let t0 = std::time::Instant::now();
        self.level = 0;
        let ok = self.scale_and_factor(st);
        phase[1] += t0.elapsed().as_secs_f64();
        ok
    }

    fn scale_and_factor(&mut self, st: &Settings) -> bool {
        let n = self.n;
        for i in 0..n {
            let hii = self.h[i * n + i];
            if !hii.is_finite() {
                return false;
            }
            self.dscale[i] = if hii > 0.0 { 1.0 / hii.sqrt() } else { 1.0 };
        }
        for i in 0..n {
            for j in i..n {
                let v = self.h[i * n + j] * self.dscale[i] * self.dscale[j];
                if !v.is_finite() {
                    return false;
                }
                self.h[i * n + j] = v;
                self.h[j * n + i] = v;
            }
        }
        self.hsave.copy_from_slice(&self.h);
        self.factor_at_level(st)
    }

    /// Factors `hsave` (+ the level's regularisation) into `h`; a failure at one level goes on
    /// to the next.
    fn factor_at_level(&mut self, st: &Settings) -> bool {
        let n = self.n;
        loop {
            if self.level > 0 {
                self.h.copy_from_slice(&self.hsave);
            }
            let reg = st.static_regularization_constant + if self.level >= 1 { ESCALATED_REGULARIZATION } else { 0.0 };
            for i in 0..n {
                self.h[i * n + i] += reg;
            }
            let (eps, delta) = (st.dynamic_regularization_eps, st.dynamic_regularization_delta);
            let r = if self.level >= 2 {
                dense::cholesky_pivoted(n, &mut self.h, &mut self.perm, eps, delta)
            } else {
                dense::cholesky_regularized(n, &mut self.h, eps, delta)
            };
            if let Some(k) = r {
                // without a replaced pivot every pivot is above eps, so every row's Σ_k L_ik² is
                // below its diagonal entry of D H D (1 + the regularisation): no growth to look for
                if k == 0 || factor_growth(n, &self.h) <= FACTOR_GROWTH_LIMIT {
                    self.dynamic_pivots = k;
                    return true;
                }
            }
            if self.level >= 2 {
                return false;
            }
            self.level += 1;
        }
    }

    /// Level 0 for a new solve.
    pub fn reset_level(&mut self) {
        self.level = 0;
    }

    /// The escalation level (see the field's docs).
    pub fn level(&self) -> u8 {
        self.level
    }

    /// Was the last [`Kkt::solve`] refined to [`DIRECTION_ACCEPT_TOL`]?
    pub fn last_solve_accurate(&self) -> bool {
        self.last_residual <= self.last_bound
    }

    /// Refinement residual of the last [`Kkt::solve`] relative to `1 + ‖rhs‖∞`.
    pub fn last_relative_residual(&self) -> f64 {
        self.last_residual * DIRECTION_ACCEPT_TOL / self.last_bound
    }

    /// Factors the same `D H D` again one level up; false at the top level (or if that fails).
    pub fn escalate(&mut self, st: &Settings, phase: &mut [f64; 5]) -> bool {
        if self.level >= 2 {
            return false;
        }
        self.level += 1;
        let t0 = std::time::Instant::now();
        let ok = self.factor_at_level(st);
        phase[1] += t0.elapsed().as_secs_f64();
        ok
    }

    /// `x = (D H D)⁻¹ x` with the current factor.
    fn chol_solve(&mut self, x: &mut [f64]) {
        if self.level >= 2 {
            dense::cholesky_pivoted_solve(self.n, &self.h, &self.perm, x, &mut self.tp);
        } else {
            dense::cholesky_solve(self.n, &self.h, x);
        }
    }

    /// `b̂ = W⁻ᵀ b` and the `Δτ` column, once per factorisation.
    pub fn prepare(&mut self, d: &Data<'_>, cones: &mut [Cone]) {
        scale(cones, true, d.b, &mut self.bhat);
        for (o, qi) in self.mq.iter_mut().zip(d.q) {
            *o = -qi;
        }
        let (mq, bhat) = (std::mem::take(&mut self.mq), std::mem::take(&mut self.bhat));
        let (mut x1, mut v1, mut ax1) =
            (std::mem::take(&mut self.x1), std::mem::take(&mut self.v1), std::mem::take(&mut self.ax1));
        self.solve_reduced(d, cones, &mq, &bhat, true, &mut x1, &mut v1, &mut ax1);
        (self.mq, self.bhat, self.x1, self.v1, self.ax1) = (mq, bhat, x1, v1, ax1);
    }

    /// `[0 Âᵀ; Â −I] (dx, v) = (p, r̂)` through `H`: `dx = H⁻¹(p + Âᵀr̂)`, `v = Â dx − r̂`, with
    /// `Â dx` left in `adx`. Without `r_in_dx` the `Âᵀr̂` term is left out (`dx = H⁻¹p`, one `W⁻¹`
    /// product fewer) and `v = Â dx − r̂` still: a refinement correction (see the module docs).
    #[allow(clippy::too_many_arguments)]
    fn solve_reduced(
        &mut self,
        d: &Data<'_>,
        cones: &mut [Cone],
        p: &[f64],
        r: &[f64],
        r_in_dx: bool,
        dx: &mut [f64],
        v: &mut [f64],
        adx: &mut [f64],
    ) {
        if r_in_dx {
            scale(cones, false, r, &mut self.tm);
            at_mul(d.pattern, d.a, &self.tm, &mut self.tx);
            for i in 0..self.n {
                dx[i] = (p[i] + self.tx[i]) * self.dscale[i];
            }
        } else {
            for i in 0..self.n {
                dx[i] = p[i] * self.dscale[i];
            }
        }
        self.chol_solve(dx);
        for (x, d) in dx.iter_mut().zip(&self.dscale) {
            *x *= d;
        }
        a_mul(d.pattern, d.a, dx, &mut self.tm);
        scale(cones, true, &self.tm, adx);
        for ((vi, ai), ri) in v.iter_mut().zip(adx.iter()).zip(r) {
            *vi = ai - ri;
        }
    }

    fn combine(&mut self, d: &Data<'_>, rt: f64, kt: f64, dx: &mut [f64], v: &mut [f64]) -> f64 {
        if kt.is_nan() {
            return 0.0;
        }
        let den = dot(d.q, &self.x1) + dot(&self.bhat, &self.v1) - kt;
        let dtau = (rt - dot(d.q, dx) - dot(&self.bhat, v)) / den;
        for (x, x1) in dx.iter_mut().zip(&self.x1) {
            *x += dtau * x1;
        }
        for (z, z1) in v.iter_mut().zip(&self.v1) {
            *z += dtau * z1;
        }
        dtau
    }

    /// [`Kkt::combine`] for the kept product `Â dx` (`+= Δτ Â x₁`).
    fn combine_product(&mut self, dtau: f64, kt: f64, adx: &mut [f64]) {
        if kt.is_nan() {
            return;
        }
        for (a, a1) in adx.iter_mut().zip(&self.ax1) {
            *a += dtau * a1;
        }
    }

    /// Residual of the three equations at `(dx, v, dtau)` into `e1`, `e2`, with the kept product
    /// `Â dx` in `self.adx` (see the module docs); returns `(e3, ‖e‖∞)`.
    fn residual(
        &mut self,
        d: &Data<'_>,
        cones: &mut [Cone],
        rhs: Rhs<'_>,
        dx: &[f64],
        v: &[f64],
        dtau: f64,
    ) -> (f64, f64) {
        let (rx, rhat, rt, kt) = rhs;
        let bhat_on = !kt.is_nan();
        scale(cones, false, v, &mut self.wv);
        at_mul(d.pattern, d.a, &self.wv, &mut self.e1);
        for i in 0..self.n {
            self.e1[i] = rx[i] - self.e1[i] - d.q[i] * dtau;
        }
        for i in 0..self.e2.len() {
            let bt = if bhat_on { self.bhat[i] * dtau } else { 0.0 };
            self.e2[i] = rhat[i] - (self.adx[i] - v[i] - bt);
        }
        let e3 = if bhat_on { rt - (dot(d.q, dx) + dot(&self.bhat, v) - kt * dtau) } else { 0.0 };
        let nrm = norm_inf(&self.e1).max(norm_inf(&self.e2)).max(e3.abs());
        (e3, if nrm.is_finite() { nrm } else { f64::INFINITY })
    }

    /// `W⁻¹ v` of the direction the last [`Kkt::solve`] returned, computed by its last residual
    /// evaluation (the same bits a new product gives), or None when it is not at hand.
    pub fn products(&self) -> Option<&[f64]> {
        if self.products_current {
            Some(&self.wv)
        } else {
            None
        }
    }

    /// One Newton direction `(dx, v = W Δz, Δτ)` with iterative refinement; returns `Δτ`.
    pub fn solve(
        &mut self,
        d: &Data<'_>,
        cones: &mut [Cone],
        st: &Settings,
        rhs: Rhs<'_>,
        dx: &mut [f64],
        v: &mut [f64],
    ) -> f64 {
        let (rx, rhat, rt, kt) = rhs;
        let mut adx = std::mem::take(&mut self.adx);
        self.solve_reduced(d, cones, rx, rhat, true, dx, v, &mut adx);
        let mut dtau = self.combine(d, rt, kt, dx, v);
        self.combine_product(dtau, kt, &mut adx);
        self.adx = adx;
        let bound = st.iterative_refinement_reltol * (1.0 + norm_inf(rx).max(norm_inf(rhat)).max(rt.abs()));
        let (mut e3, mut nrm) = self.residual(d, cones, rhs, dx, v, dtau);
        self.products_current = true;
        let accept = DIRECTION_ACCEPT_TOL * (1.0 + norm_inf(rx).max(norm_inf(rhat)).max(rt.abs()));
        let mut steps = 0;
        while steps < 2 * st.iterative_refinement_max_iter {
            if nrm <= bound || (steps >= st.iterative_refinement_max_iter && nrm <= accept) {
                break;
            }
            let (e1, e2) = (std::mem::take(&mut self.e1), std::mem::take(&mut self.e2));
            let (mut cx, mut cv) = (std::mem::take(&mut self.cx), std::mem::take(&mut self.cv));
            let mut acx = std::mem::take(&mut self.acx);
            self.solve_reduced(d, cones, &e1, &e2, false, &mut cx, &mut cv, &mut acx);
            let ct = self.combine(d, e3, kt, &mut cx, &mut cv);
            self.combine_product(ct, kt, &mut acx);
            (self.e1, self.e2) = (e1, e2);
            let apply = |dx: &mut [f64], v: &mut [f64], adx: &mut [f64], sign: f64| {
                dx.iter_mut().zip(&cx).for_each(|(x, c)| *x += sign * c);
                v.iter_mut().zip(&cv).for_each(|(x, c)| *x += sign * c);
                adx.iter_mut().zip(&acx).for_each(|(x, c)| *x += sign * c);
            };
            let mut adx = std::mem::take(&mut self.adx);
            apply(dx, v, &mut adx, 1.0);
            self.adx = adx;
            dtau += ct;
            let (ne3, nn) = self.residual(d, cones, rhs, dx, v, dtau);
            if nn >= nrm {
                let mut adx = std::mem::take(&mut self.adx);
                apply(dx, v, &mut adx, -1.0); // no improvement: undo and stop
                self.adx = adx;
                dtau -= ct;
                (self.cx, self.cv, self.acx) = (cx, cv, acx);
                self.products_current = false;
                break;
            }
            let ratio = nrm / nn;
            (e3, nrm) = (ne3, nn);
            (self.cx, self.cv, self.acx) = (cx, cv, acx);
            if ratio < st.iterative_refinement_stop_ratio && nrm <= accept {
                break;
            }
            // short of DIRECTION_ACCEPT_TOL: refinement goes on while it gains at all, up to
            // twice the usual number of steps
            steps += 1;
        }
        self.last_residual = nrm;
        self.last_bound = accept;
        dtau
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conic::dense;

    #[test]
    fn factor_growth_is_at_most_one_for_a_unit_diagonal_psd_matrix() {
        // G Gᵀ with G's rows normalised: unit diagonal, positive semidefinite, rank 3 of 6
        let (n, r) = (6, 3);
        let mut g = vec![0.0; n * r];
        for (i, v) in g.iter_mut().enumerate() {
            *v = ((i * 7 + 3) % 11) as f64 - 5.0 + 0.25 * i as f64;
        }
        for i in 0..n {
            let nrm = (0..r).map(|k| g[i * r + k] * g[i * r + k]).sum::<f64>().sqrt();
            (0..r).for_each(|k| g[i * r + k] /= nrm);
        }
        let mut h = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                h[i * n + j] = (0..r).map(|k| g[i * r + k] * g[j * r + k]).sum();
            }
        }
        let st = Settings::default();
        let (eps, delta) = (st.dynamic_regularization_eps, st.dynamic_regularization_delta);
        assert!(dense::cholesky_regularized(n, &mut h, eps, delta).is_some());
        let gr = factor_growth(n, &h);
        assert!(gr <= 1.0 + 1e-6, "{gr}");
    }

    #[test]
    fn factor_growth_sees_a_runaway_factor() {
        // unit diagonal, not positive semidefinite: the pivot 1e-12 of column 1 (kept, above eps)
        // makes the entries below it 5e5, the next pivot is replaced by delta, and the last row
        // grows to 1e15; the regularised factorisation "succeeds"
        let n = 4;
        let a = 1.0 - 5e-13;
        let mut h = vec![1.0, a, 0.5, 0.5, a, 1.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0, 0.0, 1.0];
        let st = Settings::default();
        let ok = dense::cholesky_regularized(n, &mut h, st.dynamic_regularization_eps, st.dynamic_regularization_delta);
        assert!(ok.is_some());
        assert!(factor_growth(n, &h) > FACTOR_GROWTH_LIMIT, "{:?}", h);
        let mut nan = vec![0.0; 4];
        nan[2] = f64::NAN;
        assert_eq!(factor_growth(2, &nan), f64::INFINITY);
    }
}
