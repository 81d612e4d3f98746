//! The cones of `K`: a file per cone, one enum that dispatches to them. Every method acts on
//! the cone's own rows (slices already cut by the caller).

pub mod kernels;
pub mod nonneg;
pub mod psd;

pub use nonneg::NonnegCone;
pub use psd::PsdCone;

/// NT scaling of every block at `(s, z)` (the whole vectors; each block reads its own rows),
/// as [`Cone::update_scaling`] block by block, except that the Jacobi SVDs of the small PSD blocks
/// of one order (the five 9×9 blocks of the per-step problem; up to
/// [`kernels::JACOBI_MULTI`], order at most [`kernels::JACOBI_MULTI_MAX_ORDER`]) run side by
/// side ([`kernels::jacobi_rows_multi`], the same bits as one at a time). Every block is updated
/// even if another fails; false if any failed.
pub fn update_scalings(cones: &mut [Cone], s: &[f64], z: &[f64]) -> bool {
    // the order of the batch: that of the first small block of order ≥ 2
    let batch_k = cones.iter().find_map(|c| match c {
        Cone::Psd(p) if (2..=kernels::JACOBI_MULTI_MAX_ORDER).contains(&p.order) => Some(p.order),
        _ => None,
    });
    let mut ok = true;
    let mut in_batch = [false; 64];
    let mut count = 0;
    for (ci, c) in cones.iter_mut().enumerate() {
        let (o, d) = (c.offset(), c.dim());
        let (sc, zc) = (&s[o..o + d], &z[o..o + d]);
        match c {
            Cone::Psd(p) if Some(p.order) == batch_k && count < kernels::JACOBI_MULTI && ci < in_batch.len() => {
                // a block that does not factor is not scaled (as update_scaling)
                in_batch[ci] = p.scaling_begin(sc, zc);
                ok &= in_batch[ci];
                count += usize::from(in_batch[ci]);
            }
            _ => ok &= c.update_scaling(sc, zc),
        }
    }
    if count == 0 {
        return ok;
    }
    let k = batch_k.unwrap_or(0);
    let mut bufs: [&mut [f64]; kernels::JACOBI_MULTI] = Default::default();
    let mut sigs: [&mut [f64]; kernels::JACOBI_MULTI] = Default::default();
    let mut converged = [false; kernels::JACOBI_MULTI];
    let mut nb = 0;
    for (ci, c) in cones.iter_mut().enumerate() {
        if let Cone::Psd(p) = c {
            if ci < in_batch.len() && in_batch[ci] {
                (bufs[nb], sigs[nb]) = p.jacobi_buffers();
                nb += 1;
            }
        }
    }
    kernels::jacobi_rows_multi(k, &mut bufs[..nb], &mut sigs[..nb], &mut converged[..nb]);
    let mut b = 0;
    for (ci, c) in cones.iter_mut().enumerate() {
        if let Cone::Psd(p) = c {
            if ci < in_batch.len() && in_batch[ci] {
                ok &= p.scaling_end(converged[b]);
                b += 1;
            }
        }
    }
    ok
}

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
