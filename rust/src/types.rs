//! Fixed-size linear-algebra types of the FJMS, aliased once for the whole crate.
//!
//! State order (paper, before eq. 9): `x = [q1, q̇1, q2, q̇2, θ1, θ̇1, θ2, θ̇2]`; input `u = [τ1, τ2]`.

use nalgebra::{SMatrix, SVector};

/// Number of states of the FJMS.
pub const NX: usize = 8;
/// Number of inputs (motor torques) and of disturbance inputs.
pub const NU: usize = 2;

/// Plant state `x = [q1, q̇1, q2, q̇2, θ1, θ̇1, θ2, θ̇2]` [rad, rad/s].
pub type State = SVector<f64, NX>;
/// Motor torques `u = [τ1, τ2]` [N·m], or a disturbance vector `ω` (same size).
pub type Input = SVector<f64, NU>;
/// Real joint stiffnesses `(k1, k2)` [N·m/rad].
pub type Stiffness = SVector<f64, NU>;
/// State-feedback gain `K` (2×8), `u = K x`.
pub type Gain = SMatrix<f64, NU, NX>;
/// Disturbance input matrix `Bω` (8×2).
pub type InputMatrix = SMatrix<f64, NX, NU>;
/// 8×8 matrix.
pub type Mat8 = SMatrix<f64, NX, NX>;
/// 2×2 matrix (link inertia `M(q)`).
pub type Mat2 = SMatrix<f64, NU, NU>;
