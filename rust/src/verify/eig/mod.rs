//! The eigenvalue kernels of the verification: extreme eigenvalues of a symmetric matrix
//! (Householder tridiagonalisation, then Sturm-sequence trisection, which always terminates) and
//! the spectral radius of a general square matrix (real Schur form, bounded iterations).
//!
//! Both refuse nothing: a matrix that is not finite, or a Schur iteration that does not converge,
//! gives the value that fails the check (−∞ for λ_min/‖M‖₂, NaN for λ_min, +∞ for a spectral
//! radius).
//!
//! `symmetric` holds the first (λ_min/‖M‖₂ of the LMIs, λ_min of a certificate's PSD blocks) and
//! the Cholesky factorisation of the N ≻ 0 check, `general` the second.

mod general;
mod symmetric;
#[cfg(test)]
mod tests;

pub use general::{spectral_radius, RadiusWork};
#[cfg(test)]
pub(crate) use symmetric::extreme_eigenvalues;
pub use symmetric::{cholesky, cholesky_solve, min_eig_ratio, min_eig_ratios, min_eigenvalues};
