//! The interior-point loop: homogeneous self-dual embedding, Nesterov–Todd scaling, Mehrotra
//! predictor–corrector (after CVXOPT's `conelp`, Vandenberghe 2010, and Clarabel's termination
//! criteria).
//!
//! Problem `min qᵀx  s.t.  A x + s = b,  s ∈ K`; dual `max −bᵀz  s.t.  Aᵀz + q = 0,  z ∈ K`.
//! The embedding keeps `(x, s, z, τ, κ)` with `s, z ∈ int K`, `τ, κ > 0` and drives the residuals
//!
//! ```text
//!   r_x = Aᵀz + q τ,   r_z = A x + s − b τ,   r_τ = qᵀx + bᵀz + κ
//! ```
//!
//! to zero together with `μ = (sᵀz + τκ)/(ν + 1)` (`ν` = barrier degree). The loop runs on the
//! equilibrated data ([`super::equilibrate`]: `Ã = D A E`, `b̃ = D b/β`, `q̃ = E q/γ`); the
//! residuals below are those of the equilibrated problem, the objective values and gaps are in
//! the given units (`pobj = βγ q̃ᵀx̃/τ`), and every point is returned in the given units.
//! Termination, with `x̄ = x/τ`, `s̄ = s/τ`, `z̄ = z/τ`, `pobj = qᵀx̄`, `dobj = −bᵀz̄`:
//!
//! - **optimal**: (`|pobj − dobj| ≤ tol_gap_abs` or `|pobj − dobj| / max(1, min(|pobj|, |dobj|))
//!   ≤ tol_gap_rel`) and `‖A x̄ + s̄ − b‖∞ / max(1, ‖b‖∞ + ‖x̄‖∞ + ‖s̄‖∞) ≤ tol_feas` and
//!   `‖Aᵀz̄ + q‖∞ / max(1, ‖q‖∞ + ‖x̄‖∞ + ‖z̄‖∞) ≤ tol_feas`, and `κ ≤ τ`;
//! - **primal infeasible**, only with `τ < κ`: `−bᵀz ≥ tol_infeas_abs ‖z‖∞` and `‖Aᵀz‖∞ ≤
//!   tol_infeas_rel (−bᵀz)` on the equilibrated data and in the given units alike
//!   (`Ipm::certify_primal`); the certificate is `z / (−bᵀz)` (so `bᵀz = −1`, `z ∈ K`); or,
//!   earlier, `z` projected onto `Aᵀy = 0` ([`super::projection`]) with `‖Aᵀy‖∞ ≤ 0.01
//!   tol_infeas_rel max(1, ‖y‖∞)` and `λ_min ≥ −0.01 tol_infeas_rel ‖y‖∞` in every block (`y`
//!   normalised to `bᵀy = −1`), which must then pass the same check;
//! - **dual infeasible**, only with `τ < κ`: `−qᵀx ≥ tol_infeas_abs ‖x‖∞` and `‖A x + s‖∞ ≤
//!   tol_infeas_rel (−qᵀx)`, both ways (`Ipm::certify_dual`); the certificate is
//!   `(x, s) / (−qᵀx)`.
//!
//! The end game (`Ipm::reduced_exit`): when the factorisation fails (after refinement and the
//! escalated factorisations of [`super::kkt`]), a step length is not finite or collapses below
//! `min_step_length`, the iterate cannot be kept interior, progress stalls ([`STALL_ITERATIONS`])
//! or `max_iter` is reached, the best iterate seen is returned as `AlmostOptimal` if it meets the
//! `reduced_tol_*` settings, else a certificate checked at the reduced infeasibility tolerances
//! as `AlmostPrimalInfeasible` / `AlmostDualInfeasible`, else `NumericalError` (or
//! `MaxIterations`). `MaxTime` returns the last iterate (a deadline's caller verifies it).
//!
//! Start (CVXOPT): `x̂ = argmin ‖A x − b‖`, `ŝ = b − A x̂`, `ẑ = argmin ‖z‖ s.t. Aᵀz + q = 0`,
//! each shifted by `(1 + t) e` into the interior when its cone violation `t` is not negative;
//! `τ = κ = 1`.

use std::time::Instant;

use super::cones::Cone;
use super::equilibrate::Equilibration;
use super::kkt::{self, Data, Kkt};
use super::problem::CscPattern;
use super::projection::Projector;
use super::settings::Settings;

mod endgame;
use endgame::{unscale, Best};
pub use endgame::{STALL_FACTOR, STALL_ITERATIONS};

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Converged to the tolerances.
    Optimal,
    /// A Farkas certificate `z` (in `Solution::z`, normalised `bᵀz = −1`).
    PrimalInfeasible,
    /// A certificate of unboundedness `(x, s)` (normalised `qᵀx = −1`).
    DualInfeasible,
    /// `max_iter` reached.
    MaxIterations,
    /// `time_limit` reached.
    MaxTime,
    /// A factorisation failed, an iterate left the cone, the step became too short or progress
    /// stalled, and the best iterate met no reduced tolerance.
    NumericalError,
    /// The method could not go on (as for `NumericalError`, or `max_iter`), and the best
    /// iterate meets the reduced tolerances (`Settings::reduced_tol_*`); it is returned.
    AlmostOptimal,
    /// As `PrimalInfeasible`, the certificate checked at the reduced tolerances.
    AlmostPrimalInfeasible,
    /// As `DualInfeasible`, the certificate checked at the reduced tolerances.
    AlmostDualInfeasible,
}

impl Status {
    /// Lower-case name (`"optimal"`, `"primal_infeasible"`, …).
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::PrimalInfeasible => "primal_infeasible",
            Status::DualInfeasible => "dual_infeasible",
            Status::MaxIterations => "max_iterations",
            Status::MaxTime => "max_time",
            Status::NumericalError => "numerical_error",
            Status::AlmostOptimal => "almost_optimal",
            Status::AlmostPrimalInfeasible => "almost_primal_infeasible",
            Status::AlmostDualInfeasible => "almost_dual_infeasible",
        }
    }
}

/// A point of the embedding `(x, s, z, τ, κ)` to start a solve from (a warm start), as kept in
/// [`Solution::snapshot`]. The solve starts from `λ·(x, s, z, τ, κ) + (1 − λ)·(0, e_s, e_z, 1, 1)`
/// with `λ = Settings::warm_blend` (Skajaa, Andersen & Ye's warm start of the homogeneous method),
/// which is interior for any `s, z` in the closed cone; the point need not be feasible for the new
/// data (the embedding absorbs the residuals). `(e_s, e_z)` is the identity on a PSD block and
/// `(max(1, |b_i|), 1/max(1, |b_i|))` on a non-negative row (`Ipm::add_unit_point`).
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    pub x: Vec<f64>,
    pub s: Vec<f64>,
    pub z: Vec<f64>,
    pub tau: f64,
    pub kappa: f64,
}

/// Result of one solve. For `Optimal`, `MaxIterations`, `MaxTime` and `NumericalError`, `x`,
/// `s`, `z` are the last iterate divided by `τ` (zero if `τ` vanished); for the infeasible
/// statuses they hold the normalised certificate (the other vectors are zero). Always finite.
#[derive(Debug, Clone)]
pub struct Solution {
    pub status: Status,
    pub x: Vec<f64>,
    pub s: Vec<f64>,
    pub z: Vec<f64>,
    /// Interior-point iterations (Newton systems factored).
    pub iterations: u32,
    pub pobj: f64,
    pub dobj: f64,
    /// `|pobj − dobj|`.
    pub gap_abs: f64,
    /// `|pobj − dobj| / max(1, min(|pobj|, |dobj|))`.
    pub gap_rel: f64,
    /// Normalised primal residual (see the module docs).
    pub res_primal: f64,
    /// Normalised dual residual.
    pub res_dual: f64,
    /// `‖Aᵀz‖∞ / (−bᵀz)` of the final iterate (infinity if `bᵀz ≥ 0`).
    pub res_primal_inf: f64,
    /// `‖A x + s‖∞ / (−qᵀx)` of the final iterate (infinity if `qᵀx ≥ 0`).
    pub res_dual_inf: f64,
    pub tau: f64,
    pub kappa: f64,
    /// Wall-clock seconds inside [`Ipm::solve`].
    pub solve_time: f64,
    /// Seconds per phase: `[Schur build, Cholesky, NT scaling, direction solves, step lengths]`.
    pub phase_time: [f64; 5],
    /// Why a `NumericalError` was declared (empty otherwise).
    pub reason: &'static str,
    /// The solve started from the given [`Start`] (false: cold start, also when the given point
    /// was not interior).
    pub warm: bool,
    /// For `Optimal` and `MaxTime`: the final iterate divided by `τ` (so `τ = 1`), to warm-start
    /// the next, nearby problem (see `Settings::warm_blend`); at `MaxTime` a solve cut short by a
    /// deadline goes on from there at the next step. None otherwise.
    pub snapshot: Option<Start>,
}

/// State and work space of the method for one pattern, reused across solves.
#[derive(Debug, Clone)]
pub struct Ipm {
    pub(crate) pattern: CscPattern,
    pub(crate) cones: Vec<Cone>,
    degree: usize,
    kkt: Kkt,
    // iterate
    x: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    // residuals
    rx: Vec<f64>,
    rz: Vec<f64>,
    // directions
    dx: Vec<f64>,
    dz: Vec<f64>,
    ds: Vec<f64>,
    // scaled quantities
    lam2: Vec<f64>,
    u: Vec<f64>,
    dzt: Vec<f64>,
    dst: Vec<f64>,
    corr: Vec<f64>,
    rhsx: Vec<f64>,
    rhsz: Vec<f64>,
    tmpm: Vec<f64>,
    tmpn: Vec<f64>,
    /// `W⁻ᵀ r_z` at the current scaling (shared by both directions of an iteration).
    wrz: Vec<f64>,
    // the iterate before a step, for backtracking
    x0: Vec<f64>,
    s0: Vec<f64>,
    z0: Vec<f64>,
    /// Early certificates of primal infeasibility (`z` projected onto `Aᵀy = 0`).
    proj: Projector,
    /// Equilibration of the data of the current solve.
    eq: Equilibration,
    /// The best iterate for the reduced-accuracy exit, and the progress watch.
    best: Best,
    /// `βγ` of the current solve's equilibration: objective values and gaps are measured in the
    /// given units (as Clarabel's), the residuals on the equilibrated data.
    obj_scale: f64,
    /// The current solve's `D`, `E`, `β`, `γ` (copies, for the certificate checks in the given
    /// units).
    row_scale: Vec<f64>,
    col_scale: Vec<f64>,
    beta: f64,
    gamma: f64,
}

struct Metrics {
    pobj: f64,
    dobj: f64,
    gap_abs: f64,
    gap_rel: f64,
    res_primal: f64,
    res_dual: f64,
    res_primal_inf: f64,
    res_dual_inf: f64,
    primal_inf: bool,
    dual_inf: bool,
}

impl Ipm {
    /// Work space for `pattern` and `cones` (already validated by the caller).
    pub fn new(pattern: CscPattern, cones: Vec<Cone>) -> Self {
        let (m, n) = (pattern.nrows, pattern.ncols);
        let degree = cones.iter().map(Cone::degree).sum();
        let pattern_nnz = pattern.nnz();
        let v = |k: usize| vec![0.0; k];
        Ipm {
            kkt: Kkt::new(n, m),
            pattern,
            cones,
            degree,
            x: v(n),
            s: v(m),
            z: v(m),
            rx: v(n),
            rz: v(m),
            dx: v(n),
            dz: v(m),
            ds: v(m),
            lam2: v(m),
            u: v(m),
            dzt: v(m),
            dst: v(m),
            corr: v(m),
            rhsx: v(n),
            rhsz: v(m),
            tmpm: v(m),
            tmpn: v(n),
            wrz: v(m),
            x0: v(n),
            s0: v(m),
            z0: v(m),
            proj: Projector::new(n, m),
            eq: Equilibration::new(n, m, pattern_nnz),
            best: Best::new(n, m),
            obj_scale: 1.0,
            row_scale: v(m),
            col_scale: v(n),
            beta: 1.0,
            gamma: 1.0,
        }
    }

    fn max_shift(&mut self, which_s: bool) -> f64 {
        let v = if which_s { &self.s } else { &self.z };
        let mut t = f64::NEG_INFINITY;
        for c in self.cones.iter_mut() {
            let (o, d) = (c.offset(), c.dim());
            t = t.max(c.max_shift(&v[o..o + d]));
        }
        t
    }

    fn add_e(cones: &[Cone], v: &mut [f64], a: f64) {
        for c in cones {
            let (o, d) = (c.offset(), c.dim());
            c.add_e(&mut v[o..o + d], a);
        }
    }

    /// Adds `a` times the warm start's unit point to `(s, z)` (given units): `(e, e)` on a PSD
    /// block; on a non-negative row `i`, `(d_i, 1/d_i)` with `d_i = max(1, |b_i|)`, the unit point
    /// of the row scaled to `|b_i| <= 1` (also central: `s_i z_i = 1`). With `(1, 1)` there, a
    /// loose bound row (`b_i` = 7.5e6 at a state near rest, its previous `z_i` ≈ 1e-16) started
    /// with a dual objective of −1.7e6 against an optimum of 90.7, and the warm solve took 31
    /// iterations against 23 cold.
    fn add_unit_point(cones: &[Cone], b: &[f64], s: &mut [f64], z: &mut [f64], a: f64) {
        for c in cones {
            let (o, d) = (c.offset(), c.dim());
            match c {
                Cone::Nonneg(_) => {
                    for i in o..o + d {
                        let di = if b[i].is_finite() { b[i].abs().max(1.0) } else { 1.0 };
                        s[i] += a * di;
                        z[i] += a / di;
                    }
                }
                Cone::Psd(_) => {
                    c.add_e(&mut s[o..o + d], a);
                    c.add_e(&mut z[o..o + d], a);
                }
            }
        }
    }

    fn initial_point(&mut self, d: &Data<'_>, st: &Settings) -> bool {
        for c in self.cones.iter_mut() {
            c.identity_scaling();
        }
        if !self.kkt.factor(d, &mut self.cones, st, &mut [0.0; 5]) {
            return false;
        }
        // primal: [0 Aᵀ; A −I](x, v) = (0, b), s = −v;  dual: (…)(x, z) = (−q, 0)
        self.tmpn.fill(0.0);
        let (mut x, mut v) = (std::mem::take(&mut self.x), std::mem::take(&mut self.tmpm));
        self.kkt.solve(d, &mut self.cones, st, (&self.tmpn, d.b, 0.0, f64::NAN), &mut x, &mut v);
        for i in 0..v.len() {
            self.s[i] = -v[i];
        }
        self.x = x;
        for (t, qi) in self.tmpn.iter_mut().zip(d.q) {
            *t = -qi;
        }
        self.rhsz.fill(0.0);
        let mut xx = std::mem::take(&mut self.dx);
        self.kkt.solve(d, &mut self.cones, st, (&self.tmpn, &self.rhsz, 0.0, f64::NAN), &mut xx, &mut v);
        self.z.copy_from_slice(&v);
        self.dx = xx;
        self.tmpm = v;
        for which_s in [true, false] {
            let t = self.max_shift(which_s);
            let v = if which_s { &mut self.s } else { &mut self.z };
            let nrm = kkt::norm_inf(v).max(1.0);
            if !t.is_finite() {
                return false;
            }
            if t >= -1e-8 * nrm {
                Self::add_e(&self.cones, v, 1.0 + t);
            }
        }
        true
    }

    fn metrics(&mut self, d: &Data<'_>, tau: f64, st: &Settings) -> Metrics {
        let (n, m) = (self.x.len(), self.s.len());
        // r_x = Aᵀz + qτ, r_z = Ax + s − bτ
        kkt::at_mul(d.pattern, d.a, &self.z, &mut self.rx);
        let atz = kkt::norm_inf(&self.rx);
        for i in 0..n {
            self.rx[i] += d.q[i] * tau;
        }
        kkt::a_mul(d.pattern, d.a, &self.x, &mut self.rz);
        for i in 0..m {
            self.rz[i] += self.s[i];
        }
        let axs = kkt::norm_inf(&self.rz);
        for i in 0..m {
            self.rz[i] -= d.b[i] * tau;
        }
        let (qx, bz) = (kkt::dot(d.q, &self.x), kkt::dot(d.b, &self.z));
        // objective values in the given units (the data are normalised by β, γ: qᵀx = βγ q̃ᵀx̃)
        let pobj = qx / tau * self.obj_scale;
        let dobj = -bz / tau * self.obj_scale;
        let gap_abs = (pobj - dobj).abs();
        let gap_rel = gap_abs / 1f64.max(pobj.abs().min(dobj.abs()));
        let (nx, ns, nz) = (kkt::norm_inf(&self.x) / tau, kkt::norm_inf(&self.s) / tau, kkt::norm_inf(&self.z) / tau);
        let res_primal = kkt::norm_inf(&self.rz) / tau / 1f64.max(kkt::norm_inf(d.b) + nx + ns);
        let res_dual = kkt::norm_inf(&self.rx) / tau / 1f64.max(kkt::norm_inf(d.q) + nx + nz);
        let res_primal_inf = if bz < 0.0 { atz / -bz } else { f64::INFINITY };
        let res_dual_inf = if qx < 0.0 { axs / -qx } else { f64::INFINITY };
        let primal_inf =
            bz < 0.0 && -bz >= st.tol_infeas_abs * kkt::norm_inf(&self.z) && res_primal_inf <= st.tol_infeas_rel;
        let dual_inf =
            qx < 0.0 && -qx >= st.tol_infeas_abs * kkt::norm_inf(&self.x) && res_dual_inf <= st.tol_infeas_rel;
        Metrics {
            pobj,
            dobj,
            gap_abs,
            gap_rel,
            res_primal,
            res_dual,
            res_primal_inf,
            res_dual_inf,
            primal_inf,
            dual_inf,
        }
    }

    /// Largest step keeping `(s, z, τ, κ)` in the cone where it is below `cap` (a value at or
    /// above `cap` may be returned as infinity: the callers use `min(α, 1)` and
    /// `min(max_step_fraction·α, 1)` only); NaN if any block's is NaN (`f64::min` would drop it).
    /// `τ`, `κ` and the small blocks come first, so that the large block is only asked whether
    /// it binds below the step found so far ([`super::cones::PsdCone::step_length`]).
    fn step_length(&mut self, dtau: f64, dkappa: f64, tau: f64, kappa: f64, cap: f64) -> f64 {
        if dtau.is_nan() || dkappa.is_nan() {
            return f64::NAN;
        }
        let mut a = f64::INFINITY;
        if dtau < 0.0 {
            a = a.min(-tau / dtau);
        }
        if dkappa < 0.0 {
            a = a.min(-kappa / dkappa);
        }
        let mut order: [usize; 16] = [0; 16];
        let nc = self.cones.len();
        let by_dim = nc <= order.len();
        if by_dim {
            for (i, o) in order[..nc].iter_mut().enumerate() {
                *o = i;
            }
            order[..nc].sort_by_key(|&i| self.cones[i].dim());
        }
        for r in 0..nc {
            let c = &mut self.cones[if by_dim { order[r] } else { r }];
            let (o, d) = (c.offset(), c.dim());
            for which in [&self.dst, &self.dzt] {
                let ab = c.step_length(&which[o..o + d], a.min(cap));
                if ab.is_nan() {
                    return f64::NAN;
                }
                a = a.min(ab);
            }
        }
        a
    }

    /// NT scaling of every block at the current `(s, z)`; false if an iterate is not interior.
    fn update_scaling(&mut self) -> bool {
        super::cones::update_scalings(&mut self.cones, &self.s, &self.z)
    }

    /// `u = λ \ v` block by block.
    fn lambda_inv_circ(&mut self, v_is_corr: bool) {
        let v = if v_is_corr { &self.corr } else { &self.lam2 };
        for c in self.cones.iter() {
            let (o, d) = (c.offset(), c.dim());
            c.lambda_inv_circ(&v[o..o + d], &mut self.u[o..o + d]);
        }
    }

    /// Solves with the given problem values from the cold start.
    pub fn solve(&mut self, q: &[f64], a: &[f64], b: &[f64], st: &Settings) -> Solution {
        self.solve_from(q, a, b, st, None)
    }

    /// Solves with the given problem values, from `start` if given and interior (its lengths are
    /// checked by the caller), else from the cold start. The data are equilibrated first
    /// ([`super::equilibrate`]); `start` and the returned point are in the given units.
    pub fn solve_from(&mut self, q: &[f64], a: &[f64], b: &[f64], st: &Settings, start: Option<&Start>) -> Solution {
        let t0 = Instant::now();
        let mut eq = std::mem::replace(&mut self.eq, Equilibration::new(0, 0, 0));
        eq.compute(&self.pattern, &self.cones, q, a, b, st);
        // the warm start's blend with the unit point is made in the given units (where
        // warm_blend was measured), then mapped: in the normalised units the same λ weighs the
        // unit point by βγ differently (18 warm iterations a step instead of 10 on the paper
        // scenario, benches/warm_bench.py --quick)
        let scaled_start = start.map(|p| {
            let (l, e) = (st.warm_blend, 1.0 - st.warm_blend);
            let bx: Vec<f64> = p.x.iter().map(|v| l * v).collect();
            let (mut bs, mut bz): (Vec<f64>, Vec<f64>) =
                (p.s.iter().map(|v| l * v).collect(), p.z.iter().map(|v| l * v).collect());
            Self::add_unit_point(&self.cones, b, &mut bs, &mut bz, e);
            let (mut x, mut s, mut z) = (vec![0.0; p.x.len()], vec![0.0; p.s.len()], vec![0.0; p.z.len()]);
            eq.x_in(&bx, &mut x);
            eq.s_in(&bs, &mut s);
            eq.z_in(&bz, &mut z);
            Start { x, s, z, tau: l * p.tau + e, kappa: (l * p.kappa + e) / eq.obj_scale() }
        });
        self.obj_scale = eq.obj_scale();
        if st.verbose {
            let range = |v: &[f64]| v.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), x| (lo.min(*x), hi.max(*x)));
            let (d, e) = (range(&eq.d), range(&eq.e));
            eprintln!(
                "equilibration: beta {:.2e} gamma {:.2e} D in [{:.1e}, {:.1e}] E in [{:.1e}, {:.1e}]",
                eq.beta, eq.gamma, d.0, d.1, e.0, e.1
            );
        }
        self.row_scale.copy_from_slice(&eq.d);
        self.col_scale.copy_from_slice(&eq.e);
        (self.beta, self.gamma) = (eq.beta, eq.gamma);
        self.proj.reset();
        self.best.reset();
        self.kkt.reset_level();
        let pattern = std::mem::replace(&mut self.pattern, CscPattern::empty());
        let mut sol = self.solve_loop(&pattern, &eq.q, &eq.a, &eq.b, st, scaled_start.as_ref(), t0);
        self.pattern = pattern;
        unscale(&mut sol, &eq);
        sol.solve_time = t0.elapsed().as_secs_f64();
        self.eq = eq;
        sol
    }

    /// The interior-point loop on the (equilibrated) data.
    #[allow(clippy::too_many_arguments)]
    fn solve_loop(
        &mut self,
        pattern: &CscPattern,
        q: &[f64],
        a: &[f64],
        b: &[f64],
        st: &Settings,
        start: Option<&Start>,
        t0: Instant,
    ) -> Solution {
        let d = Data { pattern, a, q, b };
        let mut phase = [0.0f64; 5];
        let (mut tau, mut kappa) = (1.0f64, 1.0f64);
        let mut iterations = 0u32;
        let nu = (self.degree + 1) as f64;
        // a given start (already blended with the unit point by solve_from) is used if it is
        // interior (the scaling factors), else the cold start
        let mut warm = false;
        if let Some(p) = start {
            if p.tau > 0.0 && p.kappa > 0.0 && p.tau.is_finite() && p.kappa.is_finite() {
                self.x.copy_from_slice(&p.x);
                self.s.copy_from_slice(&p.s);
                self.z.copy_from_slice(&p.z);
                (tau, kappa) = (p.tau, p.kappa);
                warm = self.update_scaling();
            }
            if !warm {
                (tau, kappa) = (1.0, 1.0);
            }
        }
        let warm = warm;
        // the warm-start snapshot taken during the solve (Settings::warm_snapshot_gap)
        let mut centred: Option<Start> = None;
        let finish = |ipm: &mut Ipm,
                      centred: &mut Option<Start>,
                      status: Status,
                      tau: f64,
                      kappa: f64,
                      it: u32,
                      met: &Metrics,
                      ph: [f64; 5],
                      why: &'static str| {
            let mut sol = ipm.result(status, tau, kappa, it, met, t0, ph, &d);
            sol.reason = why;
            sol.warm = warm;
            let f = 1.0 / tau;
            if matches!(status, Status::Optimal | Status::AlmostOptimal | Status::MaxTime) && tau > 0.0 && f.is_finite()
            {
                // scaled to τ = 1: unscaled, τ drifts down a chain of warm starts (0.02 → 0.001 over
                // the paper scenario) and the blend's weights drift with it
                let sc = |v: &[f64]| v.iter().map(|e| e * f).collect::<Vec<f64>>();
                sol.snapshot = match (status, centred.take()) {
                    (Status::Optimal | Status::AlmostOptimal, Some(p)) => Some(p),
                    _ => Some(Start { x: sc(&ipm.x), s: sc(&ipm.s), z: sc(&ipm.z), tau: 1.0, kappa: kappa * f }),
                };
            }
            if st.verbose && !why.is_empty() {
                eprintln!("stopped: {why} ({})", status.as_str());
            }
            sol
        };
        // the method cannot go on: the best iterate at the reduced tolerances, else `$status`
        macro_rules! end_game {
            ($status:expr, $why:expr) => {{
                let (status, tau, kappa, met) = self.reduced_exit(&d, st, $status, tau, kappa);
                return finish(self, &mut centred, status, tau, kappa, iterations, &met, phase, $why);
            }};
        }
        macro_rules! fail {
            ($met:expr, $why:expr) => {{
                let _ = $met;
                end_game!(Status::NumericalError, $why)
            }};
        }
        if !warm && !self.initial_point(&d, st) {
            let met = self.metrics(&d, tau, st);
            return finish(
                self,
                &mut centred,
                Status::NumericalError,
                tau,
                kappa,
                0,
                &met,
                phase,
                "initial point: factorisation failed",
            );
        }
        if !warm && !self.update_scaling() {
            let met = self.metrics(&d, tau, st);
            return finish(self, &mut centred, Status::NumericalError, tau, kappa, 0, &met, phase, "initial point not interior");
        }
        // steps at or above this are used as min(α, 1) and min(max_step_fraction·α, 1) = 1 alike
        let step_cap = 1.02 / st.max_step_fraction;
        let t_loop = Instant::now();
        loop {
            let met = self.metrics(&d, tau, st);
            let vals_ok =
                met.pobj.is_finite() && met.dobj.is_finite() && met.res_primal.is_finite() && met.res_dual.is_finite();
            if !vals_ok {
                fail!(&met, "non-finite objective or residual");
            }
            if (met.gap_abs <= st.tol_gap_abs || met.gap_rel <= st.tol_gap_rel)
                && met.res_primal <= st.tol_feas
                && met.res_dual <= st.tol_feas
                && kappa <= tau
            {
                return finish(self, &mut centred, Status::Optimal, tau, kappa, iterations, &met, phase, "");
            }
            // an infeasibility is claimed only with τ < κ (the embedding has turned to a
            // certificate) and once the certificate itself passes the check of `certify_primal`
            if met.primal_inf && tau < kappa && self.certify_primal(&d, st.tol_infeas_abs, st.tol_infeas_rel, false) {
                return finish(self, &mut centred, Status::PrimalInfeasible, tau, kappa, iterations, &met, phase, "");
            }
            // heading for infeasibility (τ < κ, bᵀz < 0): z projected onto Aᵀy = 0 may already
            // certify it, with 100 times the margin the termination test asks of ‖Aᵀz‖
            if tau < kappa && kkt::dot(d.b, &self.z) < 0.0 {
                let tol = 0.01 * st.tol_infeas_rel;
                if self.proj.certificate(&d, &mut self.cones, &self.z, tol, tol) && self.certify_projected(&d, st, false) {
                    let met = self.metrics(&d, tau, st);
                    return finish(self, &mut centred, Status::PrimalInfeasible, tau, kappa, iterations, &met, phase, "");
                }
            }
            if met.dual_inf && tau < kappa && self.certify_dual(&d, st.tol_infeas_abs, st.tol_infeas_rel) {
                return finish(self, &mut centred, Status::DualInfeasible, tau, kappa, iterations, &met, phase, "");
            }
            if centred.is_none()
                && st.warm_snapshot_gap > 0.0
                && kappa <= tau
                && met.gap_rel.max(met.res_primal).max(met.res_dual) <= st.warm_snapshot_gap
            {
                let f = 1.0 / tau;
                let sc = |v: &[f64]| v.iter().map(|e| e * f).collect::<Vec<f64>>();
                centred = Some(Start { x: sc(&self.x), s: sc(&self.s), z: sc(&self.z), tau: 1.0, kappa: kappa * f });
            }
            let mu_now = (kkt::dot(&self.s, &self.z) + tau * kappa) / nu;
            self.best.offer(&met, tau, kappa, mu_now, st, &self.x, &self.s, &self.z);
            if iterations >= st.max_iter {
                end_game!(Status::MaxIterations, "max_iter reached");
            }
            // the time limit, with the next iteration's expected cost (the mean so far): a deadline's
            // caller gets the point before the limit rather than one iteration after it
            let per_iteration = if iterations > 0 { t_loop.elapsed().as_secs_f64() / f64::from(iterations) } else { 0.0 };
            if t0.elapsed().as_secs_f64() + per_iteration >= st.time_limit {
                return finish(self, &mut centred, Status::MaxTime, tau, kappa, iterations, &met, phase, "");
            }
            if self.best.stalled() {
                end_game!(Status::NumericalError, "insufficient progress");
            }
            if st.verbose {
                eprintln!(
                    "it {iterations:3} pobj {:+.8e} dobj {:+.8e} gap {:.1e} rp {:.1e} rd {:.1e} tau {:.2e} kap {:.2e} pinf {:.1e}",
                    met.pobj, met.dobj, met.gap_rel, met.res_primal, met.res_dual, tau, kappa, met.res_primal_inf
                );
            }
            iterations += 1;
            let rt = kkt::dot(d.q, &self.x) + kkt::dot(d.b, &self.z) + kappa;

            // factorisation at the scaling of the current iterate (computed after the last step)
            if !self.kkt.factor(&d, &mut self.cones, st, &mut phase) {
                fail!(&met, "Schur complement factorisation failed");
            }
            let tp = Instant::now();
            self.kkt.prepare(&d, &mut self.cones);
            kkt::scale(&mut self.cones, true, &self.rz, &mut self.wrz);
            let mu = (kkt::dot(&self.s, &self.z) + tau * kappa) / nu;
            let kt = kappa / tau;

            // affine direction: d_s = −λ∘λ, d_κ = −τκ
            for c in self.cones.iter() {
                let (o, dim) = (c.offset(), c.dim());
                c.lambda_sq(&mut self.lam2[o..o + dim]);
            }
            for v in self.lam2.iter_mut() {
                *v = -*v;
            }
            self.lambda_inv_circ(false);
            let dkappa_rhs = -tau * kappa;
            let (mut dtau_a, mut dkappa_a) = self.direction(&d, st, 1.0, dkappa_rhs, rt, kt, tau, kappa);
            if st.verbose {
                eprintln!("      affine kkt res {:.1e} level {}", self.kkt.last_relative_residual(), self.kkt.level());
            }
            // a direction the refinement could not make accurate: the factorisation is escalated
            // (static regularisation, then the pivoted Cholesky factorisation) and it is solved again
            while !self.kkt.last_solve_accurate() && self.kkt.escalate(st, &mut phase) {
                self.kkt.prepare(&d, &mut self.cones);
                (dtau_a, dkappa_a) = self.direction(&d, st, 1.0, dkappa_rhs, rt, kt, tau, kappa);
            }
            phase[3] += tp.elapsed().as_secs_f64();
            let tp = Instant::now();
            let alpha_aff = self.step_length(dtau_a, dkappa_a, tau, kappa, step_cap);
            phase[4] += tp.elapsed().as_secs_f64();
            if alpha_aff.is_nan() {
                fail!(&met, "affine step length not finite");
            }
            let sigma = (1.0 - alpha_aff.min(1.0)).powi(3);

            // combined direction: d_s = −λ∘λ + σμe − ds̃ₐ∘dz̃ₐ, d_κ = −τκ + σμ − Δτₐ Δκₐ
            let tp = Instant::now();
            for ci in 0..self.cones.len() {
                let (o, dim) = (self.cones[ci].offset(), self.cones[ci].dim());
                let (ds, dz, out) = (&self.dst[o..o + dim], &self.dzt[o..o + dim], &mut self.corr[o..o + dim]);
                self.cones[ci].circ(ds, dz, out);
            }
            for i in 0..self.corr.len() {
                self.corr[i] = self.lam2[i] - self.corr[i];
            }
            Self::add_e(&self.cones, &mut self.corr, sigma * mu);
            self.lambda_inv_circ(true);
            let dkappa_rhs = -tau * kappa + sigma * mu - dtau_a * dkappa_a;
            let (dtau, dkappa) = self.direction(&d, st, 1.0 - sigma, dkappa_rhs, rt, kt, tau, kappa);
            phase[3] += tp.elapsed().as_secs_f64();
            let tp = Instant::now();
            let amax = self.step_length(dtau, dkappa, tau, kappa, step_cap);
            phase[4] += tp.elapsed().as_secs_f64();
            if amax.is_nan() {
                fail!(&met, "combined step length not finite");
            }
            let alpha = (st.max_step_fraction * amax).min(1.0);
            if st.verbose {
                eprintln!(
                    "      alpha_aff {alpha_aff:.3e} sigma {sigma:.2e} alpha {alpha:.3e} mu {mu:.2e} dynreg {} level {} kkt res {:.1e}",
                    self.kkt.dynamic_pivots,
                    self.kkt.level(),
                    self.kkt.last_relative_residual()
                );
            }
            if alpha < st.min_step_length {
                fail!(&met, "step shorter than min_step_length");
            }
            // step, then the scaling of the new iterate; if it does not factor (an ill-conditioned
            // block just inside the boundary), halve the step, at most 10 times
            self.x0.copy_from_slice(&self.x);
            self.s0.copy_from_slice(&self.s);
            self.z0.copy_from_slice(&self.z);
            let (tau0, kappa0) = (tau, kappa);
            let mut alpha = alpha;
            let mut interior = false;
            let tp = Instant::now();
            for _ in 0..10 {
                for i in 0..self.x.len() {
                    self.x[i] = self.x0[i] + alpha * self.dx[i];
                }
                for i in 0..self.s.len() {
                    self.s[i] = self.s0[i] + alpha * self.ds[i];
                    self.z[i] = self.z0[i] + alpha * self.dz[i];
                }
                tau = tau0 + alpha * dtau;
                kappa = kappa0 + alpha * dkappa;
                // τ below 1e-200: the embedding has lost the scale of (x, s, z); stop before it underflows
                if tau > 1e-200 && kappa > 0.0 && tau.is_finite() && kappa.is_finite() && self.update_scaling() {
                    interior = true;
                    break;
                }
                alpha *= 0.5;
            }
            phase[2] += tp.elapsed().as_secs_f64();
            if !interior {
                // back to the last interior iterate (its scaling) before the end game
                self.x.copy_from_slice(&self.x0);
                self.s.copy_from_slice(&self.s0);
                self.z.copy_from_slice(&self.z0);
                (tau, kappa) = (tau0, kappa0);
                self.update_scaling();
                fail!(&met, "iterate left the cone (scaling failed)");
            }
        }
    }

    /// Solves one Newton direction: linear residuals scaled by `eta`, complementarity through
    /// `self.u = λ \ d_s` (already set) and `d_κ`. Leaves `dx`, `dz`, `ds` and the scaled
    /// `dz̃ = W dz`, `ds̃ = W⁻ᵀ ds`; returns `(Δτ, Δκ)`.
    ///
    /// `Δs` is taken from the primal equation `A Δx + Δs − b Δτ = −η r_z` itself, so the linear
    /// residuals fall by exactly `(1 − α η)` whatever the rounding in the scaling.
    #[allow(clippy::too_many_arguments)]
    fn direction(
        &mut self,
        d: &Data<'_>,
        st: &Settings,
        eta: f64,
        dkappa_rhs: f64,
        rt: f64,
        kt: f64,
        tau: f64,
        kappa: f64,
    ) -> (f64, f64) {
        // r_x' = −η r_x;  r̂ = W⁻ᵀ(−η r_z) − u;  r_τ' = −η r_τ − d_κ/τ
        for i in 0..self.rx.len() {
            self.rhsx[i] = -eta * self.rx[i];
        }
        for i in 0..self.rz.len() {
            self.rhsz[i] = -eta * self.wrz[i] - self.u[i];
        }
        let rhs_t = -eta * rt - dkappa_rhs / tau;
        let dtau =
            self.kkt.solve(d, &mut self.cones, st, (&self.rhsx, &self.rhsz, rhs_t, kt), &mut self.dx, &mut self.dzt);
        // Δz = W⁻¹ dz̃: the refinement's last residual evaluation formed it at this very point
        // (the same bits), else it is formed here; then A Δx
        if let Some(wv) = self.kkt.products() {
            self.dz.copy_from_slice(wv);
        } else {
            kkt::scale(&mut self.cones, false, &self.dzt, &mut self.dz);
        }
        kkt::a_mul(d.pattern, d.a, &self.dx, &mut self.ds);
        // Δs = −η r_z − A Δx + b Δτ (the update) and its scaled image ds̃ = W⁻ᵀΔs for the step
        // length. (u − dz̃ equals ds̃ only to the refined residual of the scaled equation; near
        // convergence that difference alone cut steps to 1e-8 on a random problem of test_conic.)
        for i in 0..self.ds.len() {
            self.ds[i] = -eta * self.rz[i] - self.ds[i] + d.b[i] * dtau;
        }
        kkt::scale(&mut self.cones, true, &self.ds, &mut self.dst);
        let dkappa = (dkappa_rhs - kappa * dtau) / tau;
        (dtau, dkappa)
    }

    #[allow(clippy::too_many_arguments)]
    fn result(
        &mut self,
        status: Status,
        tau: f64,
        kappa: f64,
        iterations: u32,
        met: &Metrics,
        t0: Instant,
        phase_time: [f64; 5],
        d: &Data<'_>,
    ) -> Solution {
        let (n, m) = (self.x.len(), self.s.len());
        let (mut x, mut s, mut z) = (vec![0.0; n], vec![0.0; m], vec![0.0; m]);
        match status {
            Status::PrimalInfeasible => {
                let f = -1.0 / kkt::dot(d.b, &self.z);
                z.iter_mut().zip(&self.z).for_each(|(o, v)| *o = v * f);
            }
            Status::DualInfeasible => {
                let f = -1.0 / kkt::dot(d.q, &self.x);
                x.iter_mut().zip(&self.x).for_each(|(o, v)| *o = v * f);
                s.iter_mut().zip(&self.s).for_each(|(o, v)| *o = v * f);
            }
            _ => {
                // τ can vanish when an infeasibility is not recognised: then no scaled point
                let f = if tau > 0.0 && (1.0 / tau).is_finite() { 1.0 / tau } else { 0.0 };
                x.iter_mut().zip(&self.x).for_each(|(o, v)| *o = v * f);
                s.iter_mut().zip(&self.s).for_each(|(o, v)| *o = v * f);
                z.iter_mut().zip(&self.z).for_each(|(o, v)| *o = v * f);
            }
        }
        Solution {
            status,
            x,
            s,
            z,
            iterations,
            pobj: met.pobj,
            dobj: met.dobj,
            gap_abs: met.gap_abs,
            gap_rel: met.gap_rel,
            res_primal: met.res_primal,
            res_dual: met.res_dual,
            res_primal_inf: met.res_primal_inf,
            res_dual_inf: met.res_dual_inf,
            tau,
            kappa,
            solve_time: t0.elapsed().as_secs_f64(),
            phase_time,
            reason: "",
            warm: false,
            snapshot: None,
        }
    }
}
