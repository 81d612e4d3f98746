//! Solver settings: names and meaning follow Clarabel's (`tol_gap_abs`, `tol_feas`, …) so that a
//! user who knows Clarabel reads them the same way; the defaults are documented beside each field.

use crate::error::{FjmsError, Result};

/// Settings of the interior-point method ([`super::ConicSolver::solve`]).
///
/// Termination (see [`super::ipm`] for the exact residual definitions):
/// *optimal* when (`gap_abs ≤ tol_gap_abs` or `gap_rel ≤ tol_gap_rel`) and both normalised
/// residuals are ≤ `tol_feas`; *primal infeasible* when the dual iterate `z` is a Farkas
/// certificate to `tol_infeas_rel` (`‖Aᵀz‖∞ ≤ tol_infeas_rel · (−bᵀz)` and
/// `−bᵀz ≥ tol_infeas_abs · ‖z‖∞`); *dual infeasible* likewise for `x`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Absolute duality gap `|pobj − dobj|` (default 1e-8).
    pub tol_gap_abs: f64,
    /// Relative duality gap `|pobj − dobj| / max(1, min(|pobj|, |dobj|))` (default 1e-8).
    pub tol_gap_rel: f64,
    /// Normalised primal and dual residuals (default 1e-8).
    pub tol_feas: f64,
    /// Minimum `−bᵀz / ‖z‖∞` (or `−qᵀx / ‖x‖∞`) of an infeasibility certificate (default 1e-8).
    pub tol_infeas_abs: f64,
    /// Maximum `‖Aᵀz‖∞ / (−bᵀz)` (or `‖Ax + s‖∞ / (−qᵀx)`) of a certificate (default 1e-8).
    pub tol_infeas_rel: f64,
    /// Reduced-accuracy exit (Clarabel's `reduced_tol_*`, same defaults): when the method cannot
    /// go on (the factorisation fails after regularisation has been escalated, the step length
    /// collapses, progress stalls, or `max_iter` is reached) the best iterate seen is returned
    /// as `AlmostOptimal` if its gap and residuals meet these looser tolerances and `κ/τ ≤
    /// reduced_tol_ktratio`, as `AlmostPrimalInfeasible` / `AlmostDualInfeasible` if its
    /// certificate meets `reduced_tol_infeas_*` (and passes the certificate check at those
    /// tolerances); `NumericalError` (or `MaxIterations`) only where none is met.
    /// Absolute gap of an almost optimal point (default 5e-5).
    pub reduced_tol_gap_abs: f64,
    /// Relative gap of an almost optimal point (default 5e-5).
    pub reduced_tol_gap_rel: f64,
    /// Normalised residuals of an almost optimal point (default 1e-4).
    pub reduced_tol_feas: f64,
    /// `−bᵀz / ‖z‖∞` (or `−qᵀx / ‖x‖∞`) of an almost-infeasibility certificate (default 5e-5).
    pub reduced_tol_infeas_abs: f64,
    /// `‖Aᵀz‖∞ / (−bᵀz)` (or `‖Ax + s‖∞ / (−qᵀx)`) of an almost-infeasibility certificate
    /// (default 5e-5).
    pub reduced_tol_infeas_rel: f64,
    /// Largest `κ/τ` of an almost optimal point (default 1e-4).
    pub reduced_tol_ktratio: f64,
    /// Ruiz equilibration of the data before the solve (default true; Clarabel's
    /// `equilibrate_enable`): `Ã = D A E` with `D` one positive scalar per PSD block (so the
    /// cone is kept) and per row of the orthant, `E` per column, then `b̃ = D b / β`, `q̃ = E q / γ`
    /// with `β = ‖D b‖∞`, `γ = ‖E q‖∞` (1 where zero). Scaling `q`, `b` or a column of `A` then
    /// changes the iterates only by rounding, and the answer is returned in the given units.
    /// Off: `D = E = I`, `β = γ = 1`.
    pub equilibrate_enable: bool,
    /// Ruiz passes (default 10).
    pub equilibrate_max_iter: u32,
    /// Smallest scaling factor of one pass (default 1e-4).
    pub equilibrate_min_scaling: f64,
    /// Largest scaling factor of one pass (default 1e4).
    pub equilibrate_max_scaling: f64,
    /// Iteration limit (default 200, Clarabel's).
    pub max_iter: u32,
    /// Fraction of the maximum step to the cone boundary (default 0.99).
    pub max_step_fraction: f64,
    /// Static regularisation added to the Jacobi-scaled Schur complement `D H D` (unit diagonal;
    /// default 0: `H` is positive definite when `A` has full column rank, and a shift costs
    /// accuracy late in the solve, where `cond(H) ~ 1/μ²`).
    pub static_regularization_constant: f64,
    /// A Cholesky pivot of `D H D` at or below `dynamic_regularization_eps` … (default 1e-13)
    pub dynamic_regularization_eps: f64,
    /// … is replaced by `dynamic_regularization_delta` (default 1e-8; iterative refinement
    /// removes the perturbation). Late in a solve `cond(H) ~ 1/μ²` reaches `1/ε`; these values
    /// solved 1,740 random problems with a known optimum (tests/test_conic.py) and every per-step
    /// problem of benches/data, where pivots replaced by 1e-15 stalled 1.5 % of the random ones.
    pub dynamic_regularization_delta: f64,
    /// Iterative refinement steps per linear solve at most (default 10).
    pub iterative_refinement_max_iter: u32,
    /// Refinement stops when the residual is ≤ this times the right-hand side's norm (default 1e-13).
    pub iterative_refinement_reltol: f64,
    /// Refinement stops when a step shrinks the residual by less than this factor (default 2; at 5,
    /// as Clarabel, it stopped early on a paper-scenario step whose dual residual then stalled at
    /// 3e-8 while the gap was 6e-15).
    pub iterative_refinement_stop_ratio: f64,
    /// Steps shorter than this end the solve with `NumericalError` (default 1e-8).
    pub min_step_length: f64,
    /// Wall-clock limit in seconds (default infinity); reached → `MaxTime`. An iteration is not
    /// begun when the time so far plus the mean time of the iterations so far would exceed it.
    pub time_limit: f64,
    /// Weight `λ` of the given point in a warm start, `λ·start + (1 − λ)·(0, e_s, e_z, 1, 1)`
    /// (default 0.8, in [0, 1); 0 is the unit point; `e_s, e_z` scaled on the non-negative rows by
    /// `max(1, |b_i|)`, see `ipm::Start`; the measurements below are from before that scaling). Measured on the warm closed loops of
    /// `benches/warm_bench.py --blend` (five runs, 350 steps, 512 solves): solver iterations in all
    /// 6277 / 5865 / 5679 / 5624 / 6253 for λ = 0.5 / 0.7 / 0.8 / 0.9 / 0.99 (cold: 11488); 0.8 and
    /// 0.9 are within 1 % of each other (0.9 the fewer here, 0.8 at `tol_gap_rel` 1e-9).
    /// The bare previous optimum (λ = 1, on the cone's boundary to rounding) failed on half the
    /// steps.
    pub warm_blend: f64,
    /// Which iterate an optimal solve keeps as its warm-start [`super::Solution::snapshot`]: 0
    /// (default) the final one; `g > 0` the first iterate with the relative gap and both
    /// normalised residuals at most `g` (and `κ ≤ τ`), a point near the central path from which
    /// the next, nearby problem starts with the blend `warm_blend` (the final iterate if none
    /// qualified).
    pub warm_snapshot_gap: f64,
    /// One line per iteration on standard error (default false).
    pub verbose: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
            tol_infeas_abs: 1e-8,
            tol_infeas_rel: 1e-8,
            reduced_tol_gap_abs: 5e-5,
            reduced_tol_gap_rel: 5e-5,
            reduced_tol_feas: 1e-4,
            reduced_tol_infeas_abs: 5e-5,
            reduced_tol_infeas_rel: 5e-5,
            reduced_tol_ktratio: 1e-4,
            equilibrate_enable: true,
            equilibrate_max_iter: 10,
            equilibrate_min_scaling: 1e-4,
            equilibrate_max_scaling: 1e4,
            max_iter: 200,
            max_step_fraction: 0.99,
            static_regularization_constant: 0.0,
            dynamic_regularization_eps: 1e-13,
            dynamic_regularization_delta: 1e-8,
            iterative_refinement_max_iter: 10,
            iterative_refinement_reltol: 1e-13,
            iterative_refinement_stop_ratio: 2.0,
            min_step_length: 1e-8,
            time_limit: f64::INFINITY,
            warm_blend: 0.8,
            warm_snapshot_gap: 0.0,
            verbose: false,
        }
    }
}

/// Names accepted by [`Settings::set`], in declaration order.
pub const SETTING_NAMES: &[&str] = &[
    "tol_gap_abs",
    "tol_gap_rel",
    "tol_feas",
    "tol_infeas_abs",
    "tol_infeas_rel",
    "reduced_tol_gap_abs",
    "reduced_tol_gap_rel",
    "reduced_tol_feas",
    "reduced_tol_infeas_abs",
    "reduced_tol_infeas_rel",
    "reduced_tol_ktratio",
    "equilibrate_enable",
    "equilibrate_max_iter",
    "equilibrate_min_scaling",
    "equilibrate_max_scaling",
    "max_iter",
    "max_step_fraction",
    "static_regularization_constant",
    "dynamic_regularization_eps",
    "dynamic_regularization_delta",
    "iterative_refinement_max_iter",
    "iterative_refinement_reltol",
    "iterative_refinement_stop_ratio",
    "min_step_length",
    "time_limit",
    "warm_blend",
    "warm_snapshot_gap",
    "verbose",
];

fn positive(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(FjmsError::param(name, "finite and > 0", v))
    }
}

fn nonneg(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(FjmsError::param(name, "finite and >= 0", v))
    }
}

fn boolean(name: &str, v: f64) -> Result<bool> {
    if v != 0.0 && v != 1.0 {
        return Err(FjmsError::param(name, "0 or 1 (false or true)", v));
    }
    Ok(v == 1.0)
}

fn count(name: &str, v: f64, min: f64, max: f64) -> Result<u32> {
    if v.is_finite() && v.fract() == 0.0 && v >= min && v <= max {
        Ok(v as u32)
    } else {
        Err(FjmsError::param(name, format!("an integer in [{min}, {max}]"), v))
    }
}

impl Settings {
    /// Sets one setting by name; unknown names and out-of-range values are errors naming them.
    pub fn set(&mut self, name: &str, v: f64) -> Result<()> {
        match name {
            "tol_gap_abs" => self.tol_gap_abs = positive(name, v)?,
            "tol_gap_rel" => self.tol_gap_rel = positive(name, v)?,
            "tol_feas" => self.tol_feas = positive(name, v)?,
            "tol_infeas_abs" => self.tol_infeas_abs = positive(name, v)?,
            "tol_infeas_rel" => self.tol_infeas_rel = positive(name, v)?,
            "reduced_tol_gap_abs" => self.reduced_tol_gap_abs = positive(name, v)?,
            "reduced_tol_gap_rel" => self.reduced_tol_gap_rel = positive(name, v)?,
            "reduced_tol_feas" => self.reduced_tol_feas = positive(name, v)?,
            "reduced_tol_infeas_abs" => self.reduced_tol_infeas_abs = positive(name, v)?,
            "reduced_tol_infeas_rel" => self.reduced_tol_infeas_rel = positive(name, v)?,
            "reduced_tol_ktratio" => self.reduced_tol_ktratio = positive(name, v)?,
            "equilibrate_enable" => self.equilibrate_enable = boolean(name, v)?,
            "equilibrate_max_iter" => self.equilibrate_max_iter = count(name, v, 0.0, 100.0)?,
            "equilibrate_min_scaling" => {
                if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                    return Err(FjmsError::param(name, "in (0, 1]", v));
                }
                self.equilibrate_min_scaling = v;
            }
            "equilibrate_max_scaling" => {
                if !(v.is_finite() && v >= 1.0) {
                    return Err(FjmsError::param(name, "finite and >= 1", v));
                }
                self.equilibrate_max_scaling = v;
            }
            "max_iter" => self.max_iter = count(name, v, 1.0, 1e6)?,
            "max_step_fraction" => {
                if !(v.is_finite() && v > 0.0 && v < 1.0) {
                    return Err(FjmsError::param(name, "in (0, 1)", v));
                }
                self.max_step_fraction = v;
            }
            "static_regularization_constant" => self.static_regularization_constant = nonneg(name, v)?,
            "dynamic_regularization_eps" => self.dynamic_regularization_eps = nonneg(name, v)?,
            "dynamic_regularization_delta" => self.dynamic_regularization_delta = positive(name, v)?,
            "iterative_refinement_max_iter" => self.iterative_refinement_max_iter = count(name, v, 0.0, 100.0)?,
            "iterative_refinement_reltol" => self.iterative_refinement_reltol = positive(name, v)?,
            "iterative_refinement_stop_ratio" => {
                if !(v.is_finite() && v >= 1.0) {
                    return Err(FjmsError::param(name, "finite and >= 1", v));
                }
                self.iterative_refinement_stop_ratio = v;
            }
            "min_step_length" => self.min_step_length = positive(name, v)?,
            "warm_blend" => {
                if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                    return Err(FjmsError::param(name, "in [0, 1)", v));
                }
                self.warm_blend = v;
            }
            "time_limit" => {
                if v.is_nan() || v <= 0.0 {
                    return Err(FjmsError::param(name, "> 0 (inf for none)", v));
                }
                self.time_limit = v;
            }
            "warm_snapshot_gap" => self.warm_snapshot_gap = nonneg(name, v)?,
            "verbose" => self.verbose = boolean(name, v)?,
            _ => {
                return Err(FjmsError::Parameter {
                    name: "settings".into(),
                    bound: format!("one of {}", SETTING_NAMES.join(", ")),
                    value: format!("{name:?}"),
                })
            }
        }
        Ok(())
    }
}

impl Settings {
    /// The value of a setting by name (booleans as 0/1), `None` for an unknown name.
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "tol_gap_abs" => self.tol_gap_abs,
            "tol_gap_rel" => self.tol_gap_rel,
            "tol_feas" => self.tol_feas,
            "tol_infeas_abs" => self.tol_infeas_abs,
            "tol_infeas_rel" => self.tol_infeas_rel,
            "reduced_tol_gap_abs" => self.reduced_tol_gap_abs,
            "reduced_tol_gap_rel" => self.reduced_tol_gap_rel,
            "reduced_tol_feas" => self.reduced_tol_feas,
            "reduced_tol_infeas_abs" => self.reduced_tol_infeas_abs,
            "reduced_tol_infeas_rel" => self.reduced_tol_infeas_rel,
            "reduced_tol_ktratio" => self.reduced_tol_ktratio,
            "equilibrate_enable" => f64::from(u8::from(self.equilibrate_enable)),
            "equilibrate_max_iter" => self.equilibrate_max_iter as f64,
            "equilibrate_min_scaling" => self.equilibrate_min_scaling,
            "equilibrate_max_scaling" => self.equilibrate_max_scaling,
            "max_iter" => self.max_iter as f64,
            "max_step_fraction" => self.max_step_fraction,
            "static_regularization_constant" => self.static_regularization_constant,
            "dynamic_regularization_eps" => self.dynamic_regularization_eps,
            "dynamic_regularization_delta" => self.dynamic_regularization_delta,
            "iterative_refinement_max_iter" => self.iterative_refinement_max_iter as f64,
            "iterative_refinement_reltol" => self.iterative_refinement_reltol,
            "iterative_refinement_stop_ratio" => self.iterative_refinement_stop_ratio,
            "min_step_length" => self.min_step_length,
            "time_limit" => self.time_limit,
            "warm_blend" => self.warm_blend,
            "warm_snapshot_gap" => self.warm_snapshot_gap,
            "verbose" => f64::from(u8::from(self.verbose)),
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_validates() {
        let mut s = Settings::default();
        s.set("tol_feas", 1e-9).unwrap();
        assert_eq!(s.tol_feas, 1e-9);
        assert!(s.set("tol_feas", 0.0).is_err());
        assert!(s.set("tol_feas", f64::NAN).is_err());
        assert!(s.set("max_iter", 0.0).is_err());
        assert!(s.set("max_iter", 2.5).is_err());
        assert!(s.set("max_step_fraction", 1.0).is_err());
        assert!(s.set("warm_blend", 1.0).is_err());
        assert!(s.set("warm_blend", -0.1).is_err());
        assert!(s.set("bogus", 1.0).is_err());
        for name in SETTING_NAMES {
            let v = match *name {
                "max_step_fraction" | "warm_blend" | "equilibrate_min_scaling" => 0.5,
                "verbose" | "equilibrate_enable" => 1.0,
                _ => 2.0,
            };
            s.set(name, v).unwrap();
            assert_eq!(s.get(name), Some(v), "{name}");
        }
        assert_eq!(s.get("bogus"), None);
    }
}
