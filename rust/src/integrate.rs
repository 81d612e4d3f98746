//! Classical fourth-order Runge–Kutta with substeps and zero-order-held inputs.

use crate::error::{check_positive, FjmsError, Result};
use crate::plant::{check_sample_inputs, Plant};
use crate::types::{Input, InputMatrix, State, Stiffness};

/// Largest accepted number of RK4 substeps per sample (guards against accidental hangs).
pub const MAX_SUBSTEPS: usize = 1_000_000;

/// Integration settings: sample period `Ts` [s] split into `substeps` RK4 steps of `h = Ts / substeps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4 {
    ts: f64,
    substeps: usize,
    h: f64,
}

impl Rk4 {
    /// Validates `0 < Ts < inf` and `1 <= substeps <= MAX_SUBSTEPS`.
    pub fn new(ts: f64, substeps: usize) -> Result<Self> {
        check_positive("Ts", ts)?;
        if !(1..=MAX_SUBSTEPS).contains(&substeps) {
            return Err(FjmsError::param("substeps", format!(">= 1 and <= {MAX_SUBSTEPS}"), substeps as f64));
        }
        Ok(Rk4 { ts, substeps, h: ts / substeps as f64 })
    }

    /// Sample period [s].
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// RK4 substeps per sample.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// One RK4 step of length `h` with `u`, `k` and the additive term `d` held.
    #[inline(always)]
    pub fn step(plant: &Plant, x: &State, u: &Input, k: &Stiffness, d: &State, h: f64) -> State {
        let k1 = plant.rhs(x, u, k, d);
        let k2 = plant.rhs(&(x + k1 * (0.5 * h)), u, k, d);
        let k3 = plant.rhs(&(x + k2 * (0.5 * h)), u, k, d);
        let k4 = plant.rhs(&(x + k3 * h), u, k, d);
        x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
    }

    /// One sample: `substeps` RK4 steps with `u`, `k` and `d = Bω ω` held (zero-order hold).
    /// No validation (callers check once).
    #[inline]
    pub fn sample_unchecked(&self, plant: &Plant, x: &State, u: &Input, k: &Stiffness, d: &State) -> State {
        let mut x = *x;
        for _ in 0..self.substeps {
            x = Self::step(plant, &x, u, k, d, self.h);
        }
        x
    }

    /// One validated sample `x(k) → x(k+1)`.
    pub fn sample(
        &self,
        plant: &Plant,
        x: &State,
        u: &Input,
        w: &Input,
        k: &Stiffness,
        bw: &InputMatrix,
    ) -> Result<State> {
        check_sample_inputs(x, u, w, k, bw)?;
        Ok(self.sample_unchecked(plant, x, u, k, &(bw * w)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    #[test]
    fn rejects_bad_settings() {
        assert!(Rk4::new(0.0, 10).unwrap_err().to_string().contains("Ts"));
        assert!(Rk4::new(f64::NAN, 10).is_err());
        assert!(Rk4::new(0.01, 0).unwrap_err().to_string().contains("substeps"));
    }

    /// Halving h divides the one-sample error by about 16 (fourth order), against a fine reference.
    #[test]
    fn fourth_order() {
        let plant = Plant::new(&Params::default()).unwrap();
        let x0 = State::from_column_slice(&[0.02, -0.1, -0.03, 0.2, 0.01, 0.3, -0.02, -0.25]);
        let u = Input::new(20.0, -10.0);
        let k = Stiffness::new(900.0, 1100.0);
        let d = State::zeros();
        let reference = Rk4::new(0.01, 2000).unwrap().sample_unchecked(&plant, &x0, &u, &k, &d);
        let err = |n| (Rk4::new(0.01, n).unwrap().sample_unchecked(&plant, &x0, &u, &k, &d) - reference).norm();
        let ratio = err(10) / err(20);
        assert!((ratio / 16.0 - 1.0).abs() < 0.2, "ratio {ratio}");
    }
}
