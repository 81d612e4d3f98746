//! Primal-feasible warm starts: a blend of the previous answer with an interior point, and one
//! scalar variable moved inside the interval that keeps its blocks in their cones, checked to lie
//! strictly inside every cone. The Rust side of `fjms.lmi.backends.feasible_start` (that module
//! finds the interior point and says what the blend is for); here only the per-step arithmetic,
//! which is on the hot path of every warm solve under a deadline.
//!
//! For `x0 = (1 − θ) x_prev + θ x_c` (θ from a given list, first that works) the slack is
//! `s0 = b − A x0`. The scalar variable `j` enters
//!
//! * non-negative rows `r` with coefficients `a_rj`: `s_r = s⁰_r − a_rj x_j > 0` bounds `x_j`
//!   from above (`a_rj > 0`) or below (`a_rj < 0`);
//! * PSD blocks at one diagonal entry `(p, p)` with coefficient `−d`, `d > 0` (the slack grows
//!   with `x_j`): the block `S⁰ + d x_j e_p e_pᵀ` is inside exactly when the rest `S⁰_rr` is and
//!   `x_j > (S⁰_rpᵀ S⁰_rr⁻¹ S⁰_rp − S⁰_pp)/d` (its Schur complement), `S⁰` the block at `x_j = 0`.
//!
//! `x_j` goes to `lo + fraction·w` of that open interval (where both ends are finite; `w` its
//! width, at most the variable's scale near `lo`, see `inside_interval`),
//! then every block of `s0` is checked: orthant rows `> 0`, a PSD block `S` with
//! `S − margin·‖svec S‖₂ I` Cholesky-factorable.

use super::cones::kernels::smat as kernels_smat;
use super::cones::Cone;
use super::dense;
use super::kkt;
use super::problem::CscPattern;

/// How the scalar variable enters one block (see the module's docs).
#[derive(Debug, Clone)]
enum Entry {
    /// Orthant rows and coefficients.
    Rows(Vec<(usize, f64)>),
    /// A PSD block (first row, order k) at diagonal entry p with coefficient −d.
    Diagonal { offset: usize, k: usize, p: usize, d: f64 },
}

/// Where column `j` enters the cones, or None where a PSD block is entered otherwise than at one
/// diagonal entry with a negative coefficient (the interval is then not in closed form).
fn entries(pattern: &CscPattern, a: &[f64], cones: &[Cone], j: usize) -> Option<Vec<Entry>> {
    let (lo, hi) = (pattern.indptr[j], pattern.indptr[j + 1]);
    let col: Vec<(usize, f64)> = pattern.indices[lo..hi].iter().copied().zip(a[lo..hi].iter().copied()).collect();
    let mut out = Vec::new();
    for c in cones {
        let (o, dim) = (c.offset(), c.dim());
        let here: Vec<(usize, f64)> = col.iter().copied().filter(|(r, _)| *r >= o && *r < o + dim).collect();
        if here.is_empty() {
            continue;
        }
        match c {
            Cone::Nonneg(_) => out.push(Entry::Rows(here)),
            Cone::Psd(_) => {
                let k = c.degree();
                let q = here[0].0 - o;
                // svec (upper triangle by columns): the diagonal entry (p, p) is at p(p+1)/2 + p
                let p = (0..k).find(|&p| p * (p + 1) / 2 + p == q)?;
                if here.len() != 1 || here[0].1.is_nan() || here[0].1 >= 0.0 {
                    return None;
                }
                out.push(Entry::Diagonal { offset: o, k, p, d: -here[0].1 });
            }
        }
    }
    Some(out)
}

/// Can [`feasible_blend`] place column `j`'s variable (see [`entries`])? False also for `j` out of
/// range.
pub fn supports(pattern: &CscPattern, a: &[f64], cones: &[Cone], j: usize) -> bool {
    j < pattern.ncols && entries(pattern, a, cones, j).is_some()
}

/// The open interval of `x_j` that keeps every block `j` enters inside its cone, the other
/// variables fixed; `s0` the slack at `x_j = 0`. None where it is empty (or a block stays outside
/// whatever `x_j` is).
fn interval(entries: &[Entry], s0: &[f64], work: &mut Vec<f64>, rest: &mut Vec<f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for e in entries {
        match e {
            Entry::Rows(rows) => {
                for &(r, coef) in rows {
                    let bound = s0[r] / coef;
                    if coef > 0.0 {
                        hi = hi.min(bound);
                    } else if coef < 0.0 {
                        lo = lo.max(bound);
                    }
                }
            }
            &Entry::Diagonal { offset, k, p, d } => {
                work.resize(k * k, 0.0);
                kernels_smat(k, &s0[offset..offset + k * (k + 1) / 2], work);
                let km = k - 1;
                rest.resize(km * km + km, 0.0);
                let (m, col) = rest.split_at_mut(km * km);
                let idx = |i: usize| if i < p { i } else { i + 1 };
                for i in 0..km {
                    for l in 0..km {
                        m[i * km + l] = work[idx(i) * k + idx(l)];
                    }
                    col[i] = work[idx(i) * k + p];
                }
                if !dense::cholesky(km, m) {
                    return None;
                }
                let c0: Vec<f64> = col.to_vec();
                dense::cholesky_solve(km, m, col);
                let quad: f64 = c0.iter().zip(col.iter()).map(|(a, b)| a * b).sum();
                lo = lo.max((quad - work[p * k + p]) / d);
            }
        }
    }
    (lo < hi).then_some((lo, hi))
}

/// A point inside the open interval: `lo + fraction·w` where both ends are finite, `w` the width
/// `hi − lo` but at most `max(|lo|, |current − lo|, 1e-6)` (the scale of the variable near its
/// lower end, where the previous answer is: a loose upper bound, `hi` = 1e6 against `lo` ≈ 1e3
/// near rest, put ρ at 1e5 and the solve never converged in the deadline), else 10 % of the
/// finite end's magnitude (at least 1e-6) inside it; `current` where neither is.
fn inside_interval(lo: f64, hi: f64, fraction: f64, current: f64) -> f64 {
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) => {
            let scale = lo.abs().max((current - lo).abs()).max(1e-6);
            lo + fraction * (hi - lo).min(scale)
        }
        (true, false) => lo + (0.1 * lo.abs()).max(1e-6),
        (false, true) => hi - (0.1 * hi.abs()).max(1e-6),
        (false, false) => current,
    }
}

/// Every block of `s` strictly inside its cone: finite, orthant rows `> 0`, PSD blocks with
/// `S − margin·‖svec S‖₂ I` positive definite (Cholesky).
pub fn inside(cones: &[Cone], s: &[f64], margin: f64, work: &mut Vec<f64>) -> bool {
    if s.iter().any(|v| !v.is_finite()) {
        return false;
    }
    for c in cones {
        let (o, dim) = (c.offset(), c.dim());
        let v = &s[o..o + dim];
        match c {
            Cone::Nonneg(_) => {
                if !v.iter().all(|x| *x > 0.0) {
                    return false;
                }
            }
            Cone::Psd(_) => {
                let k = c.degree();
                work.resize(k * k, 0.0);
                kernels_smat(k, v, work);
                let shift = margin * v.iter().map(|x| x * x).sum::<f64>().sqrt();
                for i in 0..k {
                    work[i * k + i] -= shift;
                }
                if !dense::cholesky(k, work) {
                    return false;
                }
            }
        }
    }
    true
}

/// A primal-feasible start: `x`, its slack `s = b − A x` (inside every cone) and the θ it took.
#[derive(Debug, Clone)]
pub struct FeasibleStart {
    pub x: Vec<f64>,
    pub s: Vec<f64>,
    pub theta: f64,
}

/// The arguments of [`feasible_blend`] beyond the problem's values.
#[derive(Debug, Clone, Copy)]
pub struct Blend<'a> {
    /// The previous answer's `x` (already divided by its τ).
    pub x_prev: &'a [f64],
    /// A point with `b − A x_c` inside the blocks `j` does not enter.
    pub x_c: &'a [f64],
    /// The scalar variable placed in its interval.
    pub j: usize,
    /// Weights of `x_c` tried in order.
    pub thetas: &'a [f64],
    /// Where in the interval `x_j` goes.
    pub fraction: f64,
    /// Relative margin of the PSD blocks' check ([`inside`]).
    pub margin: f64,
}

/// The first θ of `blend.thetas` whose blend, with `x_j` placed, is strictly inside every cone
/// (the module's docs); None where none is, or where [`supports`] is false. The caller checks
/// lengths and finiteness.
pub fn feasible_blend(pattern: &CscPattern, a: &[f64], b: &[f64], cones: &[Cone], blend: &Blend<'_>) -> Option<FeasibleStart> {
    let j = blend.j;
    let ent = entries(pattern, a, cones, j)?;
    let m = pattern.nrows;
    let (mut work, mut rest) = (Vec::new(), Vec::new());
    let mut s = vec![0.0; m];
    for &theta in blend.thetas {
        let mut x: Vec<f64> = blend.x_prev.iter().zip(blend.x_c).map(|(p, c)| (1.0 - theta) * p + theta * c).collect();
        let current = x[j];
        x[j] = 0.0;
        // s = b − A x at x_j = 0
        kkt::a_mul(pattern, a, &x, &mut s);
        for (si, bi) in s.iter_mut().zip(b) {
            *si = bi - *si;
        }
        let Some((lo, hi)) = interval(&ent, &s, &mut work, &mut rest) else {
            continue;
        };
        let xj = inside_interval(lo, hi, blend.fraction, current);
        x[j] = xj;
        for k in pattern.indptr[j]..pattern.indptr[j + 1] {
            s[pattern.indices[k]] -= a[k] * xj;
        }
        if inside(cones, &s, blend.margin, &mut work) {
            return Some(FeasibleStart { x, s, theta });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conic::{ConeSpec, ConicSolver};

    const R2: f64 = std::f64::consts::SQRT_2;

    /// Variables (ρ, y); rows: 5 − ρ ≥ 0, 1 − y ≥ 0, then [[ρ, c], [c, 1]] ⪰ 0 as svec (ρ enters the
    /// block's (0, 0) entry with coefficient −1). The interval of ρ is (c², 5).
    fn problem(c: f64) -> (ConicSolver, Vec<f64>, Vec<f64>) {
        problem_with_bound(c, 5.0)
    }

    /// [`problem`] with the row `hi − ρ ≥ 0` instead of `5 − ρ ≥ 0`.
    fn problem_with_bound(c: f64, hi: f64) -> (ConicSolver, Vec<f64>, Vec<f64>) {
        // CSC: column ρ: rows 0 (+1), 2 (−1); column y: row 1 (+1)
        let p = CscPattern::new(5, 2, vec![0, 2, 3], vec![0, 2, 1]).unwrap();
        let a = vec![1.0, -1.0, 1.0];
        let b = vec![hi, 1.0, 0.0, R2 * c, 1.0];
        (ConicSolver::new(p, &[ConeSpec::Nonneg(2), ConeSpec::Psd(2)]).unwrap(), a, b)
    }

    fn blend<'a>(x_prev: &'a [f64], x_c: &'a [f64], thetas: &'a [f64]) -> Blend<'a> {
        Blend { x_prev, x_c, j: 0, thetas, fraction: 0.1, margin: 0.0 }
    }

    #[test]
    fn rho_goes_a_tenth_into_the_interval_the_schur_complement_and_the_row_leave() {
        // interval (2.25, 5), the blend's ρ 3.5: the width used is min(5 − 2.25, max(2.25, 1.25))
        let (ws, a, b) = problem(1.5);
        let f = ws.feasible_blend(&a, &b, &blend(&[7.0, 0.5], &[0.0, 0.0], &[0.5])).unwrap().unwrap();
        let lo = 1.5f64 * 1.5;
        assert_eq!(f.theta, 0.5);
        assert!((f.x[0] - (lo + 0.1 * lo)).abs() < 1e-14, "{:?}", f.x);
        assert!((f.x[1] - 0.25).abs() < 1e-15);
        // s = b − A x
        let want = [5.0 - f.x[0], 1.0 - f.x[1], f.x[0], R2 * 1.5, 1.0];
        for (s, w) in f.s.iter().zip(want) {
            assert!((s - w).abs() < 1e-14, "{:?}", f.s);
        }
    }

    #[test]
    fn a_loose_upper_bound_does_not_pull_rho_away_from_its_scale() {
        // interval (2.25, 1e6): ρ goes a tenth of max(lo, |ρ_blend − lo|) in, not 1e5; and where the
        // interval is narrower than that scale, a tenth of the interval
        let (ws, a, b) = problem_with_bound(1.5, 1e6);
        let lo: f64 = 2.25;
        for (rho_prev, want) in [(7.0, lo + 0.1 * (3.5f64 - lo).max(lo)), (30.0, lo + 0.1 * (15.0 - lo))] {
            let f = ws.feasible_blend(&a, &b, &blend(&[rho_prev, 0.5], &[0.0, 0.0], &[0.5])).unwrap().unwrap();
            assert!((f.x[0] - want).abs() < 1e-12, "{rho_prev}: {:?} against {want}", f.x);
        }
        let (ws, a, b) = problem_with_bound(1.5, 2.5);
        let f = ws.feasible_blend(&a, &b, &blend(&[7.0, 0.5], &[0.0, 0.0], &[0.5])).unwrap().unwrap();
        assert!((f.x[0] - (lo + 0.1 * 0.25)).abs() < 1e-14, "{:?}", f.x);
    }

    #[test]
    fn an_empty_interval_or_a_blend_outside_tries_the_next_theta() {
        // c = 3: the interval (9, 5) is empty whatever the blend: nothing
        let (ws, a, b) = problem(3.0);
        assert!(ws.feasible_blend(&a, &b, &blend(&[1.0, 0.0], &[0.0, 0.0], &[0.1, 0.5])).unwrap().is_none());
        // y = 2 at θ = 0 is outside its row; θ = 0.6 gives y = 0.8
        let (ws, a, b) = problem(1.0);
        let f = ws.feasible_blend(&a, &b, &blend(&[1.0, 2.0], &[0.0, 0.0], &[0.0, 0.6])).unwrap().unwrap();
        assert_eq!(f.theta, 0.6);
        assert!((f.x[1] - 0.8).abs() < 1e-15);
    }

    #[test]
    fn a_block_entered_off_its_diagonal_has_no_closed_form() {
        // ρ enters the (0, 1) entry of the PSD block
        let p = CscPattern::new(3, 1, vec![0, 1], vec![1]).unwrap();
        let ws = ConicSolver::new(p, &[ConeSpec::Psd(2)]).unwrap();
        let a = [-1.0];
        assert!(!ws.supports_feasible_blend(&a, 0).unwrap());
        assert!(!ws.supports_feasible_blend(&a, 1).unwrap());
        let b = [1.0, 0.0, 1.0];
        assert!(ws.feasible_blend(&a, &b, &blend(&[0.0], &[0.0], &[0.5])).unwrap().is_none());
        // a positive coefficient at the diagonal (the slack shrinks with ρ): no closed form either
        let p = CscPattern::new(3, 1, vec![0, 1], vec![0]).unwrap();
        let ws = ConicSolver::new(p, &[ConeSpec::Psd(2)]).unwrap();
        assert!(!ws.supports_feasible_blend(&[1.0], 0).unwrap());
    }

    #[test]
    fn inside_asks_the_margin_of_psd_blocks_and_positive_rows() {
        let (ws, _, _) = problem(0.0);
        let cones = &ws.ipm.cones;
        let mut work = Vec::new();
        // diag(1e-12, 1) in svec: inside, but not by a margin of 1e-9 of its norm
        let s = [1.0, 1.0, 1e-12, 0.0, 1.0];
        assert!(inside(cones, &s, 0.0, &mut work));
        assert!(!inside(cones, &s, 1e-9, &mut work));
        assert!(!inside(cones, &[0.0, 1.0, 1.0, 0.0, 1.0], 0.0, &mut work)); // a zero row
        assert!(!inside(cones, &[1.0, 1.0, 1.0, f64::NAN, 1.0], 0.0, &mut work));
    }

    #[test]
    fn bad_arguments_are_errors_naming_them() {
        let (ws, a, b) = problem(1.0);
        let z = [0.0, 0.0];
        let cases: Vec<(Blend<'_>, &str)> = vec![
            (Blend { j: 2, ..blend(&z, &z, &[0.5]) }, "j"),
            (blend(&z, &z, &[1.5]), "thetas"),
            (blend(&[f64::NAN, 0.0], &z, &[0.5]), "x_prev[0]"),
            (blend(&z, &[0.0], &[0.5]), "x_c"),
            (Blend { fraction: 0.0, ..blend(&z, &z, &[0.5]) }, "fraction"),
            (Blend { margin: f64::INFINITY, ..blend(&z, &z, &[0.5]) }, "margin"),
        ];
        for (bl, name) in cases {
            let err = ws.feasible_blend(&a, &b, &bl).unwrap_err().to_string();
            assert!(err.starts_with(name), "{err}");
        }
        assert!(ws.feasible_blend(&a, &b[..4], &blend(&z, &z, &[0.5])).is_err());
    }
}
