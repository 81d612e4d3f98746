//! Verification of a candidate answer of (51) or (59) before it may be applied: the checks of
//! `fjms.lmi.verify` (python/fjms/lmi/verification.py, the numpy reference), with its tolerances,
//! in Rust. It shares no code with the solver (`crate::conic`): its own LMI evaluation
//! ([`blocks`], transcribed from `fjms.lmi.formulation.lmi_blocks`) and its own eigenvalue kernels
//! ([`eig`]). [`certificate`] holds the other check of a solver's claim: that of an infeasibility
//! (Farkas) certificate, `fjms.lmi.certificate`, and the projection of a kept one onto new data.
//!
//! The checks, in the order their reasons are reported:
//!
//! 1. N ≻ 0 (Cholesky of ½(N + Nᵀ), a pivot ≤ 0 refuses it, as numpy's `cholesky` decides),
//!    T_c > 0, V_c > 0 (paper form);
//! 2. every LMI ⪰ 0 as λ_min(M)/‖M‖₂ ≥ −[`MIN_EIG_REL_TOL`] in the physical coordinates, and again
//!    after the congruence x = L x̃ with L = chol(N) (Ñ ≈ I, channel scales s balancing
//!    ‖L⁻¹E1‖ and ‖F1 L‖) — only where N ≻ 0;
//! 3. RCMHHC: ρ ≤ ρ_f(1+σ) (60), x'N⁻¹x ≤ ρ (55) and ≤ c_k (56) directly;
//! 4. Schur stability (spectral radius < [`SCHUR_TOL`]) of Ad + Bud K + E1d δ (F1d + F2d K) at the
//!    2^nq vertices of δ (eq. 28) and of the exact-ZOH closed loops Ad(δ) + Bud(δ) K given for
//!    the δ grid ([`schur`]);
//! 5. RCHC: the ellipsoid bound max over {xᵀN⁻¹x ≤ ρ_f} of |z∞,i| ≤ 1 + 1e-6.
//!
//! Numerical trouble in the candidate (NaN, ±∞, overflow, a decomposition that does not converge)
//! fails a check; it is never an error. Errors ([`FjmsError`]) are for malformed input only:
//! shapes that do not fit the model, a missing value, step data outside its range.

// `!(a <= b)` on purpose throughout: a NaN must fail every check, as `not a <= b` does in numpy.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod blocks;
pub mod certificate;
pub mod eig;
mod pyfmt;
mod scaled;
mod schur;

use nalgebra::{DMatrix, DVector};

use crate::error::{check_finite, FjmsError, Result};
use blocks::{lmi_blocks, Values};

/// Relative tolerance of the LMI check: λ_min(M) ≥ −MIN_EIG_REL_TOL·‖M‖₂.
pub const MIN_EIG_REL_TOL: f64 = 1e-7;
/// Spectral-radius bound of the Schur checks (strictly inside the unit circle).
pub const SCHUR_TOL: f64 = 1.0 - 1e-9;
/// Relative slack of the RCHC ellipsoid bound |z∞,i| ≤ 1.
pub const ELLIPSOID_SLACK: f64 = 1e-6;
/// Most uncertainty channels nq accepted (the LFT check visits 2^nq vertices).
pub const MAX_CHANNELS: usize = 16;

/// Which problem: (51) or (59).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Fixed gain, (42) + (50).
    Rchc,
    /// Moving horizon, (53)–(56), (60).
    Rcmhhc,
}

/// Which form of (54) (and (56)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    /// (54) as a Schur complement on N; (56) the scalar c_k − ρ ≥ 0.
    Reduced,
    /// (54) with the multipliers V_c; (56) bordered by x.
    Paper,
}

/// The problem a candidate answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Problem {
    /// (51) or (59).
    pub kind: Kind,
    /// Form of (54), (56).
    pub form: Form,
    /// (56) included (RCMHHC at k ≥ 1; ignored for RCHC).
    pub with_56: bool,
}

impl Problem {
    /// From the names Python uses: kind "rchc" | "rcmhhc", form "reduced" | "paper".
    pub fn from_names(kind: &str, form: &str, with_56: bool) -> Result<Problem> {
        let kind = match kind {
            "rchc" => Kind::Rchc,
            "rcmhhc" => Kind::Rcmhhc,
            _ => return Err(choice_err("kind", "one of ('rchc', 'rcmhhc')", kind)),
        };
        let form = match form {
            "reduced" => Form::Reduced,
            "paper" => Form::Paper,
            _ => return Err(choice_err("form", "one of ('reduced', 'paper')", form)),
        };
        Ok(Problem { kind, form, with_56: with_56 && kind == Kind::Rcmhhc })
    }
}

fn choice_err(name: &str, bound: &str, got: &str) -> FjmsError {
    FjmsError::Parameter { name: name.into(), bound: bound.into(), value: format!("{got:?}") }
}

/// The twelve matrices of eq. (27) in one set of coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Mats {
    /// Ad (n, n)
    pub ad: DMatrix<f64>,
    /// Bud (n, nu)
    pub bud: DMatrix<f64>,
    /// Bwd (n, nw)
    pub bwd: DMatrix<f64>,
    /// E1d (n, nq)
    pub e1d: DMatrix<f64>,
    /// F1d (nq, n)
    pub f1d: DMatrix<f64>,
    /// F2d (nq, nu)
    pub f2d: DMatrix<f64>,
    /// C2d (nz, n)
    pub c2d: DMatrix<f64>,
    /// D2d (nz, nu)
    pub d2d: DMatrix<f64>,
    /// D2wd (nz, nw)
    pub d2wd: DMatrix<f64>,
    /// E2d (nz, nq)
    pub e2d: DMatrix<f64>,
    /// Cinfd (ni, n)
    pub cinfd: DMatrix<f64>,
    /// Dinfd (ni, nu)
    pub dinfd: DMatrix<f64>,
}

/// Block sizes of a model, read from its matrices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// States.
    pub n: usize,
    /// Inputs.
    pub nu: usize,
    /// Disturbances ω.
    pub nw: usize,
    /// Uncertainty channels (δ).
    pub nq: usize,
    /// Performance outputs z₂.
    pub nz: usize,
    /// Constrained outputs z∞.
    pub ni: usize,
}

fn shape_str(r: usize, c: usize) -> String {
    format!("({r}, {c})")
}

fn want(name: &str, m: &DMatrix<f64>, r: usize, c: usize) -> Result<()> {
    if m.shape() == (r, c) {
        Ok(())
    } else {
        Err(FjmsError::shape(name, shape_str(r, c), shape_str(m.nrows(), m.ncols())))
    }
}

impl Mats {
    /// The block sizes, after checking that the twelve shapes fit together and every entry is
    /// finite (errors name `{prefix}Ad` … with the expected shape).
    pub fn dims(&self, prefix: &str) -> Result<Dims> {
        let n = self.ad.nrows();
        let d = Dims {
            n,
            nu: self.bud.ncols(),
            nw: self.bwd.ncols(),
            nq: self.e1d.ncols(),
            nz: self.c2d.nrows(),
            ni: self.cinfd.nrows(),
        };
        let p = |k: &str| format!("{prefix}{k}");
        if n == 0 {
            return Err(FjmsError::shape(p("Ad"), "(n, n) with n >= 1", shape_str(n, self.ad.ncols())));
        }
        want(&p("Ad"), &self.ad, n, n)?;
        want(&p("Bud"), &self.bud, n, d.nu)?;
        want(&p("Bwd"), &self.bwd, n, d.nw)?;
        want(&p("E1d"), &self.e1d, n, d.nq)?;
        want(&p("F1d"), &self.f1d, d.nq, n)?;
        want(&p("F2d"), &self.f2d, d.nq, d.nu)?;
        want(&p("C2d"), &self.c2d, d.nz, n)?;
        want(&p("D2d"), &self.d2d, d.nz, d.nu)?;
        want(&p("D2wd"), &self.d2wd, d.nz, d.nw)?;
        want(&p("E2d"), &self.e2d, d.nz, d.nq)?;
        want(&p("Cinfd"), &self.cinfd, d.ni, n)?;
        want(&p("Dinfd"), &self.dinfd, d.ni, d.nu)?;
        if d.nq > MAX_CHANNELS {
            return Err(FjmsError::shape(p("E1d"), format!("(n, nq) with nq <= {MAX_CHANNELS}"), shape_str(n, d.nq)));
        }
        for (k, m) in self.named() {
            check_finite(&p(k), m.as_slice())?;
        }
        Ok(d)
    }

    fn named(&self) -> [(&'static str, &DMatrix<f64>); 12] {
        [
            ("Ad", &self.ad),
            ("Bud", &self.bud),
            ("Bwd", &self.bwd),
            ("E1d", &self.e1d),
            ("F1d", &self.f1d),
            ("F2d", &self.f2d),
            ("C2d", &self.c2d),
            ("D2d", &self.d2d),
            ("D2wd", &self.d2wd),
            ("E2d", &self.e2d),
            ("Cinfd", &self.cinfd),
            ("Dinfd", &self.dinfd),
        ]
    }
}

/// A candidate answer in the physical coordinates.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// N (n, n); symmetrised before use.
    pub n: DMatrix<f64>,
    /// R (nu, n).
    pub r: DMatrix<f64>,
    /// λ².
    pub lam2: f64,
    /// T_c (nq,).
    pub tc: DVector<f64>,
    /// V_c (ni, nq), paper form only.
    pub vc: Option<DMatrix<f64>>,
    /// ρ_k, RCMHHC only.
    pub rho: Option<f64>,
    /// K (nu, n); `None`: R N⁻¹.
    pub k: Option<DMatrix<f64>>,
}

/// The data the candidate was computed for.
#[derive(Debug, Clone, Default)]
pub struct StepData {
    /// The (1,1) entry z²_max/ρ of (54); finite, ≥ 0.
    pub inv_rho54: f64,
    /// x(k) (n,), RCMHHC.
    pub x: Option<DVector<f64>>,
    /// ρ_f(1+σ) of (60), RCMHHC; finite, ≥ 0.
    pub rho_bound: Option<f64>,
    /// c_k of (56), with (56); finite, ≥ 0.
    pub ck: Option<f64>,
    /// ρ_f of the RCHC ellipsoid bound; finite, > 0.
    pub rho_f: Option<f64>,
}

/// The outcome of [`Verifier::check`]; the fields of `fjms.lmi.Verification`.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Every check passed.
    pub passed: bool,
    /// min over the LMIs of λ_min(M)/‖M‖₂, physical coordinates.
    pub min_eig: f64,
    /// The same in the N-scaled coordinates (−∞ where N is not positive definite).
    pub min_eig_scaled: f64,
    /// Per LMI (in order) its λ_min(M)/‖M‖₂, physical coordinates.
    pub lmi_min_eig: Vec<(String, f64)>,
    /// Largest spectral radius at the δ vertices of the LFT model.
    pub rho_lft: f64,
    /// Largest spectral radius of the exact-ZOH closed loops.
    pub rho_exact: f64,
    /// RCHC: max over the ellipsoid of |z∞,i| (ni,).
    pub zinf_bound: Option<Vec<f64>>,
    /// Why it failed, in the reference's words and order.
    pub reasons: Vec<String>,
}

/// The named LMI matrices of [`lmi_blocks`], in its order.
type Blocks = Vec<(String, DMatrix<f64>)>;

/// The checks of one model: its matrices and the exact-ZOH (Ad(δ), Bud(δ)) on the δ grid, fixed.
#[derive(Debug, Clone)]
pub struct Verifier {
    m: Mats,
    dims: Dims,
    exact: Vec<(DMatrix<f64>, DMatrix<f64>)>,
    x_abs_max: f64,
}

fn nonneg(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(FjmsError::param(name, "finite and >= 0", v))
    }
}

fn want_vec(name: &str, v: &DVector<f64>, n: usize) -> Result<()> {
    if v.len() == n {
        Ok(())
    } else {
        Err(FjmsError::shape(name, format!("({n},)"), format!("({},)", v.len())))
    }
}

impl Verifier {
    /// Checks the model (shapes fit, finite), the exact-ZOH pairs (each (n, n) and (n, nu),
    /// finite) and `x_abs_max` (> 0, the largest |x_i| of a state: beyond it the quadratic forms
    /// overflow).
    pub fn new(m: Mats, exact: Vec<(DMatrix<f64>, DMatrix<f64>)>, x_abs_max: f64) -> Result<Verifier> {
        let dims = m.dims("dmodel.")?;
        for (i, (a, b)) in exact.iter().enumerate() {
            want(&format!("exact_ad[{i}]"), a, dims.n, dims.n)?;
            want(&format!("exact_bud[{i}]"), b, dims.n, dims.nu)?;
            check_finite(&format!("exact_ad[{i}]"), a.as_slice())?;
            check_finite(&format!("exact_bud[{i}]"), b.as_slice())?;
        }
        if !(x_abs_max > 0.0) {
            return Err(FjmsError::param("x_abs_max", "> 0", x_abs_max));
        }
        Ok(Verifier { m, dims, exact, x_abs_max })
    }

    /// Block sizes of the model.
    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// Number of exact-ZOH closed loops checked.
    pub fn n_exact(&self) -> usize {
        self.exact.len()
    }

    fn check_input(&self, p: &Problem, c: &Candidate, d: &StepData) -> Result<()> {
        let Dims { n, nu, nq, ni, .. } = self.dims;
        want("values['N']", &c.n, n, n)?;
        want("values['R']", &c.r, nu, n)?;
        want_vec("values['tc']", &c.tc, nq)?;
        if p.form == Form::Paper {
            match &c.vc {
                None => return Err(FjmsError::param("values['vc']", "given in the paper form", f64::NAN)),
                Some(vc) => want("values['vc']", vc, ni, nq)?,
            }
        }
        if let Some(k) = &c.k {
            want("values['K']", k, nu, n)?;
        }
        nonneg("data['inv_rho54']", d.inv_rho54)?;
        match p.kind {
            Kind::Rcmhhc => {
                if c.rho.is_none() {
                    return Err(FjmsError::param("values['rho']", "given for kind 'rcmhhc'", f64::NAN));
                }
                let x = d.x.as_ref().ok_or_else(|| FjmsError::param("data['x']", "given for kind 'rcmhhc'", f64::NAN))?;
                want_vec("data['x']", x, n)?;
                check_finite("data['x']", x.as_slice())?;
                let amax = x.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
                if amax > self.x_abs_max {
                    return Err(FjmsError::param(
                        "data['x']",
                        format!("|data['x']_i| <= {:e} (the LMIs' quadratic forms overflow)", self.x_abs_max),
                        amax,
                    ));
                }
                let rb = d.rho_bound.ok_or_else(|| FjmsError::param("data['rho_bound']", "given", f64::NAN))?;
                nonneg("data['rho_bound']", rb)?;
                if p.with_56 {
                    let ck = d.ck.ok_or_else(|| FjmsError::param("data['ck']", "given with (56)", f64::NAN))?;
                    nonneg("data['ck']", ck)?;
                }
            }
            Kind::Rchc => {
                let rf = d.rho_f.unwrap_or(f64::NAN);
                if !(rf.is_finite() && rf > 0.0) {
                    return Err(FjmsError::param("rho_f", "finite and > 0", rf));
                }
            }
        }
        Ok(())
    }

    /// The LMIs of `lmi_blocks` at the candidate (physical coordinates), after the input checks
    /// of [`Verifier::check`]; for tests that compare them with the Python formulation.
    pub fn blocks(&self, p: &Problem, c: &Candidate, d: &StepData) -> Result<Vec<(String, DMatrix<f64>)>> {
        self.check_input(p, c, d)?;
        Ok(lmi_blocks(&self.m, &self.values(c, d), p))
    }

    fn values(&self, c: &Candidate, d: &StepData) -> Values {
        Values {
            n: (&c.n + c.n.transpose()) * 0.5,
            r: c.r.clone(),
            lam2: c.lam2,
            tc: c.tc.clone(),
            vc: c.vc.clone(),
            inv_rho54: d.inv_rho54,
            rho: c.rho.unwrap_or(f64::NAN),
            x: d.x.clone(),
            ck: d.ck,
        }
    }

    /// Runs every check on the candidate `c` of problem `p` for the data `d`.
    ///
    /// # Errors
    /// [`FjmsError::Shape`] for a value whose shape does not fit the model (named
    /// `values['N']`, `data['x']`, …), [`FjmsError::Parameter`] for missing values or step data
    /// out of range (`data['inv_rho54']`, `data['rho_bound']`, `data['ck']` finite and ≥ 0; x
    /// finite within `x_abs_max`; RCHC `rho_f` finite and > 0). Never for the candidate's
    /// numbers.
    pub fn check(&self, p: &Problem, c: &Candidate, d: &StepData) -> Result<Report> {
        self.check_input(p, c, d)?;
        let Dims { n, nu, .. } = self.dims;
        let mut reasons = Vec::new();
        let v = self.values(c, d);
        let nsym = &v.n;
        let n_finite = nsym.iter().all(|x| x.is_finite());
        // as numpy's cholesky decides it (a NaN pivot is not refused): the reasons then read alike
        let chol = eig::cholesky(nsym);
        let n_pd = chol.is_some();
        if !n_pd {
            reasons.push("N not positive definite".to_string());
        }
        if c.tc.iter().any(|t| *t <= 0.0) {
            reasons.push("T_c not positive".to_string());
        }
        if p.form == Form::Paper && c.vc.as_ref().is_some_and(|vc| vc.iter().any(|t| *t <= 0.0)) {
            reasons.push("V_c not positive".to_string());
        }
        // the LMIs in both coordinates first, so that their eigenvalue searches run together
        let scaled = if n_pd && n_finite { Some(self.scaled(&v)) } else { None };
        let mut sets = vec![(&v, lmi_blocks(&self.m, &v, p))];
        if let Some(Ok((ms, vs))) = &scaled {
            sets.push((vs, lmi_blocks(ms, vs, p)));
        }
        let mut pers = Self::min_eigs(&sets).into_iter();
        let per = pers.next().unwrap_or_default();
        let worst = per.iter().fold(f64::INFINITY, |a, (_, r)| a.min(*r));
        for (key, rel) in &per {
            if !(*rel >= -MIN_EIG_REL_TOL) {
                reasons.push(format!(
                    "LMI ({key}) min eig/norm = {} < -{}",
                    pyfmt::e(*rel, 3),
                    pyfmt::g(MIN_EIG_REL_TOL, 6)
                ));
            }
        }
        let mut worst_scaled = f64::NEG_INFINITY;
        match scaled {
            None => {}
            Some(Ok(_)) => {
                let per_s = pers.next().unwrap_or_default();
                worst_scaled = per_s.iter().fold(f64::INFINITY, |a, (_, r)| a.min(*r));
                for (key, rel) in &per_s {
                    if !(*rel >= -MIN_EIG_REL_TOL) {
                        reasons.push(format!("LMI ({key}) in N-scaled coordinates: min eig/norm = {}", pyfmt::e(*rel, 3)));
                    }
                }
            }
            Some(Err(why)) => reasons.push(why),
        }
        if p.kind == Kind::Rcmhhc {
            let rb = d.rho_bound.unwrap_or(f64::NAN);
            let rho = v.rho;
            if !(rho <= rb * (1.0 + 1e-9)) {
                reasons.push(format!("rho = {} > rho_f(1+sigma) = {} (60)", pyfmt::g(rho, 6), pyfmt::g(rb, 6)));
            }
            if let (Some(ch), Some(x)) = (&chol, &d.x) {
                let xc = DMatrix::from_column_slice(n, 1, x.as_slice());
                let xnx = x.dot(&eig::cholesky_solve(ch, &xc).column(0));
                let slack = 1e-9 * rb;
                if !(xnx <= rho + 1e-6 * rho.abs().max(xnx) + slack) {
                    reasons.push(format!("(55): x'N^-1x = {} > rho = {}", pyfmt::g(xnx, 6), pyfmt::g(rho, 6)));
                }
                if p.with_56 {
                    let ck = d.ck.unwrap_or(f64::NAN);
                    if !(xnx <= ck * (1.0 + 1e-6) + slack) {
                        reasons.push(format!("(56): x'N^-1x = {} > c_k = {}", pyfmt::g(xnx, 6), pyfmt::g(ck, 6)));
                    }
                }
            }
        }
        let k = match (&c.k, &chol) {
            (Some(k), _) => k.clone(),
            (None, Some(ch)) => eig::cholesky_solve(ch, &c.r.transpose()).transpose(),
            (None, None) => DMatrix::from_element(nu, n, f64::NAN),
        };
        let mut zinf = None;
        let (r_lft, r_ex);
        if k.iter().all(|x| x.is_finite()) {
            (r_lft, r_ex) = self.schur_radii(&k);
            if !(r_lft < SCHUR_TOL) {
                reasons.push(format!(
                    "LFT closed loop not Schur stable at a δ vertex (spectral radius {})",
                    pyfmt::f(r_lft, 9)
                ));
            }
            if !(r_ex < SCHUR_TOL) {
                reasons.push(format!(
                    "exact-ZOH closed loop not Schur stable on the δ grid (spectral radius {})",
                    pyfmt::f(r_ex, 9)
                ));
            }
            if p.kind == Kind::Rchc {
                let zb = self.ellipsoid_bounds(nsym, &k, d.rho_f.unwrap_or(f64::NAN));
                let zmax = zb.iter().fold(f64::NEG_INFINITY, |a, v| a.max(*v));
                if zb.iter().any(|z| *z > 1.0 + ELLIPSOID_SLACK) {
                    reasons.push(format!("ellipsoid bound max|z_inf| = {} > 1", pyfmt::g(zmax, 6)));
                }
                zinf = Some(zb);
            }
        } else {
            r_lft = f64::INFINITY;
            r_ex = f64::INFINITY;
            reasons.push("gain not finite".to_string());
        }
        Ok(Report {
            passed: reasons.is_empty(),
            min_eig: worst,
            min_eig_scaled: worst_scaled,
            lmi_min_eig: per,
            rho_lft: r_lft,
            rho_exact: r_ex,
            zinf_bound: zinf,
            reasons,
        })
    }

    /// λ_min/‖M‖₂ of every LMI of each set (its blocks and the values they were evaluated at); the
    /// scalar (56) of the reduced form as (c_k − ρ)/max(|c_k|, |ρ|). The matrices of all sets go to
    /// [`eig::min_eig_ratios`] together (those of one order are searched side by side).
    fn min_eigs(sets: &[(&Values, Blocks)]) -> Vec<Vec<(String, f64)>> {
        let mats: Vec<&DMatrix<f64>> = sets.iter().flat_map(|(_, bs)| bs.iter().map(|(_, b)| b)).filter(|b| b.nrows() != 1).collect();
        let mut ratios = eig::min_eig_ratios(&mats).into_iter();
        sets.iter()
            .map(|(v, bs)| {
                bs.iter()
                    .map(|(key, b)| {
                        let r = if b.nrows() == 1 {
                            let a = b[(0, 0)];
                            let nrm = v.ck.unwrap_or(0.0).abs().max(v.rho.abs());
                            if !a.is_finite() {
                                f64::NEG_INFINITY
                            } else if nrm > 0.0 {
                                a / nrm
                            } else {
                                0.0
                            }
                        } else {
                            ratios.next().unwrap_or(f64::NEG_INFINITY)
                        };
                        (key.clone(), r)
                    })
                    .collect()
            })
            .collect()
    }

    /// sqrt(ρ · c_i N c_iᵀ) with c_i = e_iᵀ(C∞d + D∞d K) (ni,); NaN and overflow give +∞.
    pub fn ellipsoid_bounds(&self, n: &DMatrix<f64>, k: &DMatrix<f64>, rho: f64) -> Vec<f64> {
        let kc = &self.m.cinfd + &self.m.dinfd * k;
        (0..kc.nrows())
            .map(|i| {
                let ci = kc.row(i);
                let q = (ci * n * ci.transpose())[(0, 0)];
                let out = (q.max(0.0) * rho).sqrt();
                if out.is_nan() || q.is_nan() {
                    f64::INFINITY
                } else {
                    out
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests;
