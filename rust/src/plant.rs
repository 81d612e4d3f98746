//! The nonlinear two-DOF flexible-joint manipulator, Spong's model (paper eq. 3–4).
//!
//! ```text
//! M(q) q̈ + C(q, q̇) q̇ + G(q) = k (θ − q)
//! J θ̈ + k (θ − q) = τ
//! ```
//! with `x = [q1, q̇1, q2, q̇2, θ1, θ̇1, θ2, θ̇2]`, `u = τ`, and a disturbance entering as `Bω ω`:
//! `ẋ = f(x, u; k) + Bω ω`.

use crate::error::{check_finite, check_positive, Result};
use crate::params::Params;
use crate::trig;
use crate::types::{Input, InputMatrix, State, Stiffness};

/// Parameters pre-processed for fast evaluation of the dynamics (α's of eq. 4, 1/J).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    params: Params,
    a: [f64; 5],
    inv_j1: f64,
    inv_j2: f64,
}

impl Plant {
    /// Validates `params` and precomputes the α's.
    pub fn new(params: &Params) -> Result<Self> {
        params.validate()?;
        Ok(Plant { params: *params, a: params.alphas(), inv_j1: 1.0 / params.J1, inv_j2: 1.0 / params.J2 })
    }

    /// The parameters this plant was built from.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// `f(x, u; k) + d`, where `d` is an additive state-derivative term (the held `Bω ω`).
    ///
    /// No validation: callers check finiteness and `k > 0` once per sample.
    #[inline(always)]
    pub fn rhs(&self, x: &State, u: &Input, k: &Stiffness, d: &State) -> State {
        let [a1, a2, a3, a4, a5] = self.a;
        let (q1, dq1, q2, dq2) = (x[0], x[1], x[2], x[3]);
        let (th1, dth1, th2, dth2) = (x[4], x[5], x[6], x[7]);
        let (s1, c1) = trig::sin_cos(q1);
        let (s2, c2) = trig::sin_cos(q2);
        let s12 = s1 * c2 + c1 * s2; // sin(q1 + q2)
        // Spring torques k (θ − q).
        let t1 = k[0] * (th1 - q1);
        let t2 = k[1] * (th2 - q2);
        // C(q, q̇) q̇ of eq. (4).
        let h = a3 * s2;
        let cq1 = -h * dq2 * dq1 - h * (dq1 + dq2) * dq2;
        let cq2 = h * dq1 * dq1;
        // G(q) of eq. (4).
        let g1 = -a4 * s1 - a5 * s12;
        let g2 = -a5 * s12;
        let r1 = t1 - cq1 - g1;
        let r2 = t2 - cq2 - g2;
        // M(q) q̈ = r, solved in closed form: det M = α1 α2 − α3² cos² q2 > 0.
        let m11 = a1 + a2 + 2.0 * a3 * c2;
        let m12 = a2 + a3 * c2;
        let m22 = a2;
        let inv_det = 1.0 / (m11 * m22 - m12 * m12);
        let ddq1 = (m22 * r1 - m12 * r2) * inv_det;
        let ddq2 = (m11 * r2 - m12 * r1) * inv_det;
        let ddth1 = (u[0] - t1) * self.inv_j1;
        let ddth2 = (u[1] - t2) * self.inv_j2;
        State::from([
            dq1 + d[0],
            ddq1 + d[1],
            dq2 + d[2],
            ddq2 + d[3],
            dth1 + d[4],
            ddth1 + d[5],
            dth2 + d[6],
            ddth2 + d[7],
        ])
    }

    /// The state derivative `ẋ = f(x, u; k) + Bω ω` (eq. 3–4), validated.
    ///
    /// # Errors
    /// Non-finite `x`, `u`, `w` or `bw`, or a stiffness that is not finite and > 0.
    pub fn dynamics(&self, x: &State, u: &Input, w: &Input, k: &Stiffness, bw: &InputMatrix) -> Result<State> {
        check_sample_inputs(x, u, w, k, bw)?;
        Ok(self.rhs(x, u, k, &(bw * w)))
    }
}

/// Validation shared by every single-sample entry point.
pub(crate) fn check_sample_inputs(x: &State, u: &Input, w: &Input, k: &Stiffness, bw: &InputMatrix) -> Result<()> {
    check_finite("x", x.as_slice())?;
    check_finite("u", u.as_slice())?;
    check_finite("w", w.as_slice())?;
    check_stiffness("k", k)?;
    check_finite("Bw", bw.as_slice())
}

/// `k[i]` finite and > 0.
pub(crate) fn check_stiffness(name: &str, k: &Stiffness) -> Result<()> {
    check_positive(&format!("{name}[0]"), k[0])?;
    check_positive(&format!("{name}[1]"), k[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Mat8;

    fn plant() -> Plant {
        Plant::new(&Params::default()).unwrap()
    }

    #[test]
    fn equilibrium_is_zero() {
        let p = plant();
        let f = p.rhs(&State::zeros(), &Input::zeros(), &Stiffness::new(1000.0, 1000.0), &State::zeros());
        assert_eq!(f, State::zeros());
    }

    /// The Jacobian at 0 reproduces the paper's link rows (eq. 11–12) and the motor rows corrected in `docs/paper_errata.md`.
    #[test]
    fn jacobian_matches_paper_a() {
        let p = plant();
        let prm = Params::default();
        let [a1, a2, a3, a4, a5] = prm.alphas();
        let (k1, k2) = (prm.k1, prm.k2);
        let den = a1 * a2 - a3 * a3;
        let mut a = Mat8::zeros();
        a[(0, 1)] = 1.0;
        a[(2, 3)] = 1.0;
        a[(4, 5)] = 1.0;
        a[(6, 7)] = 1.0;
        a[(1, 0)] = (a2 * a4 - a3 * a5 - k1 * a2) / den;
        a[(1, 2)] = (-a3 * a5 + k2 * (a2 + a3)) / den;
        a[(1, 4)] = k1 * a2 / den;
        a[(1, 6)] = -k2 * (a2 + a3) / den;
        a[(3, 0)] = (a1 * a5 - a3 * a4 - a2 * a4 + a3 * a5 + k1 * (a2 + a3)) / den;
        a[(3, 2)] = ((a1 + a3) * a5 - k2 * (a1 + a2 + 2.0 * a3)) / den;
        a[(3, 4)] = -k1 * (a2 + a3) / den;
        a[(3, 6)] = k2 * (a1 + a2 + 2.0 * a3) / den;
        a[(5, 0)] = k1 / prm.J1;
        a[(5, 4)] = -k1 / prm.J1;
        a[(7, 2)] = k2 / prm.J2;
        a[(7, 6)] = -k2 / prm.J2;
        let k = Stiffness::new(k1, k2);
        let eps = 1e-6;
        for j in 0..8 {
            let mut xp = State::zeros();
            xp[j] = eps;
            let col = (p.rhs(&xp, &Input::zeros(), &k, &State::zeros())
                - p.rhs(&(-xp), &Input::zeros(), &k, &State::zeros()))
                / (2.0 * eps);
            for i in 0..8 {
                let err = (col[i] - a[(i, j)]).abs();
                assert!(err <= 1e-6 * a.abs().max(), "A[{i},{j}]: {} vs {}", col[i], a[(i, j)]);
            }
        }
    }

    #[test]
    fn dynamics_validates() {
        let p = plant();
        let bw = InputMatrix::zeros();
        let z = State::zeros();
        let e = p.dynamics(&z, &Input::zeros(), &Input::zeros(), &Stiffness::new(1.0, 0.0), &bw).unwrap_err();
        assert!(e.to_string().contains("k[1]"), "{e}");
        let mut x = z;
        x[3] = f64::INFINITY;
        let e = p.dynamics(&x, &Input::zeros(), &Input::zeros(), &Stiffness::new(1.0, 1.0), &bw).unwrap_err();
        assert!(e.to_string().contains("x[3]"), "{e}");
    }
}
