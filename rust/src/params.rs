//! Physical parameters of the two-DOF FJMS (paper Table 2) and their validation.

use crate::error::{FjmsError, Result};

/// Nominal parameters of the two-link flexible-joint manipulator, SI units (paper Table 2).
///
/// Table 2 lost a label; following `docs/paper_errata.md`, `J1, J2 = 6.183, 0.858 kg·m²` are the motor
/// rotor inertias and `I1, I2 = 5.6, 2.8 kg·m²` the link inertias. `k1, k2` are the *nominal*
/// stiffnesses k̄ of eq. (13); the real stiffness of a simulation is a separate argument.
///
/// Construct with [`Params::new`] (validates) or start from [`Params::default`] and call
/// [`Params::validate`].
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Link lengths [m].
    pub L1: f64,
    /// Link length [m].
    pub L2: f64,
    /// Joint-to-centre-of-mass distance of link 1 [m], `0 < Lc1 <= L1`.
    pub Lc1: f64,
    /// Joint-to-centre-of-mass distance of link 2 [m], `0 < Lc2 <= L2`.
    pub Lc2: f64,
    /// Link masses [kg].
    pub m1: f64,
    /// Link mass [kg].
    pub m2: f64,
    /// Link inertias [kg·m²] as they enter α1, α2 of eq. (4).
    pub I1: f64,
    /// Link inertia [kg·m²].
    pub I2: f64,
    /// Motor rotor inertias [kg·m²] (eq. 3).
    pub J1: f64,
    /// Motor rotor inertia [kg·m²].
    pub J2: f64,
    /// Nominal joint stiffness k̄1 [N·m/rad].
    pub k1: f64,
    /// Nominal joint stiffness k̄2 [N·m/rad].
    pub k2: f64,
    /// Gravitational acceleration [m/s²], `>= 0`.
    pub g: f64,
}

impl Default for Params {
    /// Table 2 of the paper.
    fn default() -> Self {
        Params {
            L1: 0.5,
            L2: 0.5,
            Lc1: 0.25,
            Lc2: 0.25,
            m1: 20.0,
            m2: 10.0,
            I1: 5.6,
            I2: 2.8,
            J1: 6.183,
            J2: 0.858,
            k1: 1000.0,
            k2: 1000.0,
            g: 9.81,
        }
    }
}

impl Params {
    /// Field names in declaration order (the order of the Python dataclass).
    pub const FIELDS: [&'static str; 13] =
        ["L1", "L2", "Lc1", "Lc2", "m1", "m2", "I1", "I2", "J1", "J2", "k1", "k2", "g"];

    /// Builds and validates parameters from the 13 values in [`Params::FIELDS`] order.
    #[allow(non_snake_case, clippy::too_many_arguments)]
    pub fn new(
        L1: f64,
        L2: f64,
        Lc1: f64,
        Lc2: f64,
        m1: f64,
        m2: f64,
        I1: f64,
        I2: f64,
        J1: f64,
        J2: f64,
        k1: f64,
        k2: f64,
        g: f64,
    ) -> Result<Self> {
        let p = Params { L1, L2, Lc1, Lc2, m1, m2, I1, I2, J1, J2, k1, k2, g };
        p.validate()?;
        Ok(p)
    }

    /// Checks every mass, length, inertia and stiffness finite and > 0, `0 < Lc_i <= L_i`,
    /// and `g` finite and `>= 0`. The error names the field and the bound.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("L1", self.L1),
            ("L2", self.L2),
            ("Lc1", self.Lc1),
            ("Lc2", self.Lc2),
            ("m1", self.m1),
            ("m2", self.m2),
            ("I1", self.I1),
            ("I2", self.I2),
            ("J1", self.J1),
            ("J2", self.J2),
            ("k1", self.k1),
            ("k2", self.k2),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(FjmsError::param(format!("Params.{name}"), "finite and > 0", v));
            }
        }
        if self.Lc1 > self.L1 {
            return Err(FjmsError::param("Params.Lc1", format!("<= Params.L1 = {}", self.L1), self.Lc1));
        }
        if self.Lc2 > self.L2 {
            return Err(FjmsError::param("Params.Lc2", format!("<= Params.L2 = {}", self.L2), self.Lc2));
        }
        if !(self.g.is_finite() && self.g >= 0.0) {
            return Err(FjmsError::param("Params.g", "finite and >= 0", self.g));
        }
        Ok(())
    }

    /// `(α1, α2, α3, α4, α5)` of eq. (4): α1 = m1 Lc1² + m2 L1² + I1, α2 = m2 Lc2² + I2,
    /// α3 = m2 L1 Lc2, α4 = (m1 Lc1 + m2 L1) g, α5 = m2 g Lc2.
    pub fn alphas(&self) -> [f64; 5] {
        [
            self.m1 * self.Lc1 * self.Lc1 + self.m2 * self.L1 * self.L1 + self.I1,
            self.m2 * self.Lc2 * self.Lc2 + self.I2,
            self.m2 * self.L1 * self.Lc2,
            (self.m1 * self.Lc1 + self.m2 * self.L1) * self.g,
            self.m2 * self.g * self.Lc2,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_table_2() {
        let p = Params::default();
        p.validate().unwrap();
        assert_eq!((p.J1, p.J2, p.I1, p.I2), (6.183, 0.858, 5.6, 2.8));
        let a = p.alphas();
        assert!((a[0] - (20.0 * 0.0625 + 10.0 * 0.25 + 5.6)).abs() < 1e-15);
        assert!((a[2] - 1.25).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_fields_by_name() {
        let bad = Params { m2: f64::NAN, ..Params::default() };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("Params.m2") && e.contains("> 0"), "{e}");
        let bad = Params { Lc1: 0.6, ..Params::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("Params.Lc1"));
        let bad = Params { g: -1.0, ..Params::default() };
        assert!(bad.validate().unwrap_err().to_string().contains(">= 0"));
        Params { g: 0.0, ..Params::default() }.validate().unwrap();
    }
}
