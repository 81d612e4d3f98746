//! The crate's single error type. Every fallible public function returns [`Result`];
//! nothing panics on user input. The Python bindings map each variant to a class of
//! `fjms.errors` in one place (`py/mod.rs`).

use thiserror::Error;

/// Errors of the fjms core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FjmsError {
    /// A scalar argument or parameter is outside its admissible set.
    #[error("{name} must be {bound}, got {value}")]
    Parameter {
        /// Argument or field name, e.g. `"Params.m1"` or `"k[1]"`.
        name: String,
        /// Human-readable bound, e.g. `"finite and > 0"`.
        bound: String,
        /// The offending value, as text.
        value: String,
    },
    /// An array argument has the wrong shape.
    #[error("{name} must have shape {expected}, got {got}")]
    Shape {
        /// Argument name.
        name: String,
        /// Expected shape, e.g. `"(B, 8)"`.
        expected: String,
        /// Given shape.
        got: String,
    },
}

impl FjmsError {
    /// A [`FjmsError::Parameter`] for a numeric value.
    pub fn param(name: impl Into<String>, bound: impl Into<String>, value: f64) -> Self {
        FjmsError::Parameter { name: name.into(), bound: bound.into(), value: format!("{value}") }
    }

    /// A [`FjmsError::Shape`].
    pub fn shape(name: impl Into<String>, expected: impl Into<String>, got: impl Into<String>) -> Self {
        FjmsError::Shape { name: name.into(), expected: expected.into(), got: got.into() }
    }
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, FjmsError>;

/// Checks that every entry of `values` is finite; the error names `name[i]`.
pub fn check_finite(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(FjmsError::param(format!("{name}[{i}]"), "finite", values[i])),
    }
}

/// Checks `0 < value < inf`.
pub fn check_positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(FjmsError::param(name, "finite and > 0", value))
    }
}
