//! The end game of the interior-point loop ([`super`]): the best iterate and the watch on
//! progress ([`Best`]), the reduced-accuracy exit, the certificate checks made before any
//! infeasibility claim, and the map of a solution back to the given units.

use super::super::equilibrate::Equilibration;
use super::super::kkt::{self, Data};
use super::super::settings::Settings;
use super::{Ipm, Metrics, Solution, Status};

/// Iterations without progress after which a solve ends ("insufficient progress"): progress is
/// a fall of the best of the optimality and infeasibility measures of `Best::offer`, or of `μ`,
/// below [`STALL_FACTOR`] times its value at the last progress (a solve whose iterate still
/// travels towards a distant optimum lowers `μ` while its relative gap stays put).
pub const STALL_ITERATIONS: u32 = 15;
/// See [`STALL_ITERATIONS`].
pub const STALL_FACTOR: f64 = 0.9;

/// The iterate with the smallest reduced-optimality measure seen in a solve, and the watch on
/// progress.
#[derive(Debug, Clone)]
pub(super) struct Best {
    x: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    tau: f64,
    kappa: f64,
    /// `max(min(gap_abs / reduced_tol_gap_abs, gap_rel / reduced_tol_gap_rel), res_primal /
    /// reduced_tol_feas, res_dual / reduced_tol_feas, (κ/τ) / reduced_tol_ktratio)` of the kept
    /// iterate: ≤ 1 meets the reduced tolerances.
    q: f64,
    mark: f64,
    mu_mark: f64,
    since: u32,
}

impl Best {
    pub(super) fn new(n: usize, m: usize) -> Self {
        Best {
            x: vec![0.0; n],
            s: vec![0.0; m],
            z: vec![0.0; m],
            tau: 1.0,
            kappa: 1.0,
            q: f64::INFINITY,
            mark: f64::INFINITY,
            mu_mark: f64::INFINITY,
            since: 0,
        }
    }

    pub(super) fn reset(&mut self) {
        self.q = f64::INFINITY;
        self.mark = f64::INFINITY;
        self.mu_mark = f64::INFINITY;
        self.since = 0;
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn offer(&mut self, met: &Metrics, tau: f64, kappa: f64, mu: f64, st: &Settings, x: &[f64], s: &[f64], z: &[f64]) {
        let gap = (met.gap_abs / st.reduced_tol_gap_abs).min(met.gap_rel / st.reduced_tol_gap_rel);
        let q = gap
            .max(met.res_primal / st.reduced_tol_feas)
            .max(met.res_dual / st.reduced_tol_feas)
            .max(kappa / tau / st.reduced_tol_ktratio);
        if q.is_finite() && q < self.q {
            self.q = q;
            self.x.copy_from_slice(x);
            self.s.copy_from_slice(s);
            self.z.copy_from_slice(z);
            (self.tau, self.kappa) = (tau, kappa);
        }
        let p = q
            .min(met.res_primal_inf / st.reduced_tol_infeas_rel)
            .min(met.res_dual_inf / st.reduced_tol_infeas_rel);
        let mut progress = false;
        if p < STALL_FACTOR * self.mark {
            self.mark = p;
            progress = true;
        }
        if mu < STALL_FACTOR * self.mu_mark {
            self.mu_mark = mu;
            progress = true;
        }
        self.since = if progress { 0 } else { self.since + 1 };
    }

    pub(super) fn stalled(&self) -> bool {
        self.since >= STALL_ITERATIONS
    }

    pub(super) fn meets_reduced(&self) -> bool {
        self.q <= 1.0
    }
}

impl Ipm {
    /// The end game when the method cannot go on with `status` (`NumericalError` or
    /// `MaxIterations`): the best iterate seen if it meets the reduced optimality tolerances
    /// (`AlmostOptimal`); else the current iterate's certificate of primal or dual infeasibility
    /// at the reduced tolerances, checked (`Almost…Infeasible`); else `status` at the current
    /// iterate. Returns the status, `τ`, `κ` and the metrics of the iterate left in place.
    pub(super) fn reduced_exit(&mut self, d: &Data<'_>, st: &Settings, status: Status, tau: f64, kappa: f64) -> (Status, f64, f64, Metrics) {
        if self.best.meets_reduced() {
            self.x.copy_from_slice(&self.best.x);
            self.s.copy_from_slice(&self.best.s);
            self.z.copy_from_slice(&self.best.z);
            let (t, k) = (self.best.tau, self.best.kappa);
            let met = self.metrics(d, t, st);
            return (Status::AlmostOptimal, t, k, met);
        }
        let (ra, rr) = (st.reduced_tol_infeas_abs, st.reduced_tol_infeas_rel);
        if tau < kappa && kkt::dot(d.b, &self.z) < 0.0 {
            if self.certify_primal(d, ra, rr, false) {
                let met = self.metrics(d, tau, st);
                return (Status::AlmostPrimalInfeasible, tau, kappa, met);
            }
            if self.proj.certificate(d, &mut self.cones, &self.z, rr, rr) && self.certify_projected(d, st, true) {
                let met = self.metrics(d, tau, st);
                return (Status::AlmostPrimalInfeasible, tau, kappa, met);
            }
        }
        if tau < kappa && kkt::dot(d.q, &self.x) < 0.0 && self.certify_dual(d, ra, rr) {
            let met = self.metrics(d, tau, st);
            return (Status::AlmostDualInfeasible, tau, kappa, met);
        }
        let met = self.metrics(d, tau, st);
        (status, tau, kappa, met)
    }

    /// Is the current `z` a certificate of primal infeasibility? Normalised to `ẑ = z / (−bᵀz)`:
    /// `bᵀz < 0`, `−bᵀz ≥ tol_abs ‖z‖∞`, `‖Aᵀẑ‖∞ ≤ tol_rel` and, block by block, the cone
    /// violation `−λ_min(ẑ)` (or `−min ẑᵢ`) at most `tol_rel ‖ẑ‖∞` (`z` is interior unless it
    /// comes from the projection, `projected`). Computed from `z` and the data alone, both on the
    /// equilibrated data the iterations see (a problem normalised to `‖b‖∞ = ‖q‖∞ = 1`, where the
    /// test means the same whatever the scale of `q`, `b` or a column of `A`) and for the
    /// certificate in the given units (`‖Aᵀẑ‖∞ ≤ tol_rel` with `bᵀẑ = −1`, what a user checks).
    pub(super) fn certify_primal(&mut self, d: &Data<'_>, tol_abs: f64, tol_rel: f64, projected: bool) -> bool {
        let bz = kkt::dot(d.b, &self.z);
        let nz = kkt::norm_inf(&self.z);
        if bz.is_nan() || bz >= 0.0 || -bz < tol_abs * nz || !nz.is_finite() {
            return false;
        }
        kkt::at_mul(d.pattern, d.a, &self.z, &mut self.tmpn);
        let atz = kkt::norm_inf(&self.tmpn) / -bz;
        // and in the given units: z = D z̃ gives Aᵀz = E⁻¹ Ãᵀz̃ and bᵀz = β b̃ᵀz̃
        let atz_given = self.tmpn.iter().zip(&self.col_scale).fold(0.0f64, |m, (v, e)| m.max((v / e).abs()));
        if atz.is_nan() || atz_given.is_nan() || atz > tol_rel || atz_given > tol_rel * self.beta * -bz {
            return false;
        }
        if projected {
            for c in self.cones.iter_mut() {
                let (o, dim) = (c.offset(), c.dim());
                let t = c.max_shift(&self.z[o..o + dim]);
                if t.is_nan() || t > tol_rel * nz {
                    return false;
                }
            }
        }
        true
    }

    /// The projected point `Projector::y` in place of `z` if it passes `Ipm::certify_primal`
    /// (at the reduced tolerances if `reduced`); else `z` is left as it was.
    pub(super) fn certify_projected(&mut self, d: &Data<'_>, st: &Settings, reduced: bool) -> bool {
        let (ta, tr) = if reduced {
            (st.reduced_tol_infeas_abs, st.reduced_tol_infeas_rel)
        } else {
            (st.tol_infeas_abs, st.tol_infeas_rel)
        };
        self.z0.copy_from_slice(&self.z);
        self.z.copy_from_slice(&self.proj.y);
        if self.certify_primal(d, ta, tr, true) {
            return true;
        }
        self.z.copy_from_slice(&self.z0);
        false
    }

    /// Is the current `(x, s)` a certificate of dual infeasibility (unboundedness)? With
    /// `qᵀx < 0`: `−qᵀx ≥ tol_abs ‖x‖∞` and `‖A x + s‖∞ ≤ tol_rel (−qᵀx)`, on the equilibrated
    /// data and in the given units alike (as `Ipm::certify_primal`); `s` is interior.
    pub(super) fn certify_dual(&mut self, d: &Data<'_>, tol_abs: f64, tol_rel: f64) -> bool {
        let qx = kkt::dot(d.q, &self.x);
        let nx = kkt::norm_inf(&self.x);
        if qx.is_nan() || qx >= 0.0 || -qx < tol_abs * nx || !nx.is_finite() {
            return false;
        }
        kkt::a_mul(d.pattern, d.a, &self.x, &mut self.tmpm);
        for i in 0..self.tmpm.len() {
            self.tmpm[i] += self.s[i];
        }
        // and in the given units: x = E x̃, s = D⁻¹ s̃ give A x + s = D⁻¹(Ã x̃ + s̃), qᵀx = γ q̃ᵀx̃
        let given = self.tmpm.iter().zip(&self.row_scale).fold(0.0f64, |m, (v, d)| m.max((v / d).abs()));
        kkt::norm_inf(&self.tmpm) <= tol_rel * -qx && given <= tol_rel * self.gamma * -qx
    }
}

/// The solution of the equilibrated problem in the given units (see [`super::equilibrate`]):
/// points, certificates (normalised again to `bᵀz = −1`, `qᵀx = −1`) and snapshot (objective
/// values and gaps are in the given units already; the residuals stay those the termination
/// tested, on the equilibrated data).
pub(super) fn unscale(sol: &mut Solution, eq: &Equilibration) {
    let bg = eq.obj_scale();
    match sol.status {
        Status::PrimalInfeasible | Status::AlmostPrimalInfeasible => eq.z_out(&mut sol.z, 1.0 / bg),
        Status::DualInfeasible | Status::AlmostDualInfeasible => {
            eq.x_out(&mut sol.x, 1.0 / bg);
            eq.s_out(&mut sol.s, 1.0 / bg);
        }
        _ => {
            eq.x_out(&mut sol.x, 1.0);
            eq.s_out(&mut sol.s, 1.0);
            eq.z_out(&mut sol.z, 1.0);
        }
    }
    if let Some(p) = sol.snapshot.as_mut() {
        eq.x_out(&mut p.x, 1.0);
        eq.s_out(&mut p.s, 1.0);
        eq.z_out(&mut p.z, 1.0);
        p.kappa *= bg;
    }
}
