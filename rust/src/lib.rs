//! Core of **fjms**: the nonlinear two-link flexible-joint manipulator of Li et al.,
//! "Robust Model Predictive Control for Two-DOF Flexible-Joint Manipulator System",
//! Mathematics 2023, 11, 3593 (eq. 3–4), RK4 integration with zero-order-held inputs, batched
//! parallel closed-loop runs, and the zero-order-hold discretisation of eq. (27).
//!
//! The crate knows nothing of Python; the bindings live in `py/` behind the `python` feature.

pub mod batch;
pub mod conic;
pub mod discretize;
pub mod error;
pub mod integrate;
pub mod params;
pub mod plant;
mod trig;
pub mod types;
pub mod verify;

#[cfg(feature = "python")]
mod py;

pub use error::{FjmsError, Result};
pub use params::Params;
pub use plant::Plant;
