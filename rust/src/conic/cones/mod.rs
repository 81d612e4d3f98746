//! The cones of `K`: a file per cone, one enum that dispatches to them. Every method acts on
//! the cone's own rows (slices already cut by the caller).

pub mod kernels;
pub mod nonneg;
pub mod psd;

pub use nonneg::NonnegCone;
pub use psd::PsdCone;

/// One block of the cone product `K`.
#[derive(Debug, Clone)]
pub enum Cone {
    /// Non-negative orthant.
    Nonneg(NonnegCone),
    /// PSD matrices, svec convention.
    Psd(Box<PsdCone>),
}

macro_rules! each {
    ($self:ident, $c:ident => $e:expr) => {
        match $self {
            Cone::Nonneg($c) => $e,
            Cone::Psd($c) => $e,
        }
    };
}

impl Cone {
    /// First row in `A`.
    pub fn offset(&self) -> usize {
        each!(self, c => c.offset)
    }
    /// Number of rows.
    pub fn dim(&self) -> usize {
        each!(self, c => c.dim)
    }
    /// Barrier degree (number of rows of the orthant, order of the PSD block).
    pub fn degree(&self) -> usize {
        each!(self, c => c.degree())
    }
    /// `W = I`, `λ = e`.
    pub fn identity_scaling(&mut self) {
        each!(self, c => c.identity_scaling())
    }
    /// NT scaling at `(s, z)`; false if either is not strictly inside the cone.
    pub fn update_scaling(&mut self, s: &[f64], z: &[f64]) -> bool {
        each!(self, c => c.update_scaling(s, z))
    }
    /// `λ∘λ`.
    pub fn lambda_sq(&self, out: &mut [f64]) {
        each!(self, c => c.lambda_sq(out))
    }
    /// `out += a e`.
    pub fn add_e(&self, out: &mut [f64], a: f64) {
        each!(self, c => c.add_e(out, a))
    }
    /// `λ \ v`.
    pub fn lambda_inv_circ(&self, v: &[f64], out: &mut [f64]) {
        each!(self, c => c.lambda_inv_circ(v, out))
    }
    /// Jordan product `a∘b`.
    pub fn circ(&mut self, a: &[f64], b: &[f64], out: &mut [f64]) {
        each!(self, c => c.circ(a, b, out))
    }
    /// `W⁻ᵀ v` (maps `s`-space to the scaled space: `W⁻ᵀ s = λ`).
    pub fn w_inv_t(&mut self, v: &[f64], out: &mut [f64]) {
        each!(self, c => c.w_inv_t(v, out))
    }
    /// `W⁻¹ v` (maps the scaled space to `z`-space: `W⁻¹ λ = z`); the adjoint of `W⁻ᵀ`.
    pub fn w_inv(&mut self, v: &[f64], out: &mut [f64]) {
        each!(self, c => c.w_inv(v, out))
    }
    /// Largest `α` with `λ + α d ∈ K` where it is below `bound` (a block may return infinity
    /// when it cannot bind below `bound`; `∞` asks for the exact value).
    pub fn step_length(&mut self, d: &[f64], bound: f64) -> f64 {
        each!(self, c => c.step_length(d, bound))
    }
    /// Smallest `t` with `v + t e ∈ K`.
    pub fn max_shift(&mut self, v: &[f64]) -> f64 {
        each!(self, c => c.max_shift(v))
    }
    /// Adds this block's part of `Aᵀ (WᵀW)⁻¹ A` to the upper triangle of `h`.
    pub fn schur_add(&mut self, data: &[f64], h: &mut [f64], n: usize) {
        each!(self, c => c.schur_add(data, h, n))
    }
}
