//! Matrix exponential and zero-order-hold discretisation (paper eq. 27).
//!
//! * [`expm`]: scaling and squaring with diagonal Padé approximants of degree 3, 5, 7, 9 or 13,
//!   chosen by the 1-norm as in Higham, "The scaling and squaring method for the matrix
//!   exponential revisited", SIAM J. Matrix Anal. Appl. 26 (2005).
//! * [`zoh`]: `[Ad Bd; 0 I] = exp([A B; 0 0] Ts)` — exact for any `A`, no inversion.
//! * [`paper_zoh`]: the paper's printed form `Bd = A⁻¹(e^{A Ts} − I) B`, which needs an invertible,
//!   well-conditioned `A`.

use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, DimMin, Matrix, OMatrix, SMatrix, Storage};

use crate::error::{check_finite, check_positive, FjmsError, Result};

/// Smallest reciprocal 1-norm condition number of `A` that [`paper_zoh`] accepts.
pub const PAPER_ZOH_MIN_RCOND: f64 = 1e-10;

#[allow(clippy::excessive_precision)] // Higham's published values
const THETA: [(usize, f64); 4] =
    [(3, 1.495585217958292e-2), (5, 2.539398330063230e-1), (7, 9.504178996162932e-1), (9, 2.097847961257068e0)];
const THETA13: f64 = 5.371920351148152e0;

const B3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const B5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const B7: [f64; 8] = [17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0];
const B9: [f64; 10] =
    [17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0, 110880.0, 3960.0, 90.0, 1.0];
const B13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];

/// Square matrices of any dimension type: `Dyn` in general, `Const<N>` (stack-allocated,
/// unrolled) for the sizes the FJMS uses, see [`expm`].
trait SquareDim: Dim + DimMin<Self, Output = Self> {}
impl<D: Dim + DimMin<D, Output = D>> SquareDim for D {}

fn norm1<R: Dim, C: Dim, S: Storage<f64, R, C>>(a: &Matrix<f64, R, C, S>) -> f64 {
    a.column_iter().map(|c| c.iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max)
}

fn check_square(name: &str, a: &DMatrix<f64>) -> Result<()> {
    if a.nrows() != a.ncols() {
        return Err(FjmsError::shape(name, "(n, n)", format!("({}, {})", a.nrows(), a.ncols())));
    }
    check_finite(name, a.as_slice())
}

/// Padé pair `(U, V)` of degree 3–9 (`r_m = (V − U)⁻¹(V + U)`), powers A², A⁴, … built directly.
fn pade_low<D: SquareDim>(a: &OMatrix<f64, D, D>, b: &[f64]) -> (OMatrix<f64, D, D>, OMatrix<f64, D, D>)
where
    DefaultAllocator: Allocator<D, D>,
{
    let (n, _) = a.shape_generic();
    let a2 = a * a;
    let mut power = OMatrix::<f64, D, D>::identity_generic(n, n);
    let mut u_even = OMatrix::<f64, D, D>::zeros_generic(n, n);
    let mut v = OMatrix::<f64, D, D>::zeros_generic(n, n);
    for j in 0..b.len() / 2 {
        if j > 0 {
            power = &power * &a2;
        }
        u_even += &power * b[2 * j + 1];
        v += &power * b[2 * j];
    }
    (a * u_even, v)
}

fn pade13<D: SquareDim>(a: &OMatrix<f64, D, D>) -> (OMatrix<f64, D, D>, OMatrix<f64, D, D>)
where
    DefaultAllocator: Allocator<D, D>,
{
    let (n, _) = a.shape_generic();
    let b = &B13;
    let ident = OMatrix::<f64, D, D>::identity_generic(n, n);
    let a2 = a * a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let inner_u = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9]);
    let u = a * (inner_u + &a6 * b[7] + &a4 * b[5] + &a2 * b[3] + &ident * b[1]);
    let inner_v = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8]);
    let v = inner_v + &a6 * b[6] + &a4 * b[4] + &a2 * b[2] + &ident * b[0];
    (u, v)
}

type PadePair<D> = (OMatrix<f64, D, D>, OMatrix<f64, D, D>, i32);

/// Degree choice and scaling of Higham (2005): the Padé pair `(U, V)` of `M / 2^s` and `s`.
fn pade_scaled<D: SquareDim>(m: &OMatrix<f64, D, D>) -> Result<PadePair<D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    let norm = norm1(m);
    for (deg, theta) in THETA {
        if norm <= theta {
            let coeffs: &[f64] = match deg {
                3 => &B3,
                5 => &B5,
                7 => &B7,
                _ => &B9,
            };
            let (u, v) = pade_low(m, coeffs);
            return Ok((u, v, 0));
        }
    }
    let s = (norm / THETA13).log2().ceil().max(0.0);
    if s > 1100.0 {
        return Err(overflow(norm));
    }
    let s = s as i32;
    let (u, v) = pade13(&(m * 2f64.powi(-s)));
    Ok((u, v, s))
}

/// `e^M` (`minus_identity = false`) or `e^M − I` for a validated square matrix of any dimension type.
fn exp_generic<D: SquareDim>(m: &OMatrix<f64, D, D>, minus_identity: bool) -> Result<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (n, _) = m.shape_generic();
    let (u, v, squarings) = pade_scaled(m)?;
    let q = &v - &u;
    let rhs = if minus_identity { u * 2.0 } else { v + u };
    let mut r = q.lu().solve(&rhs).ok_or_else(singular_pade)?;
    for _ in 0..squarings {
        if minus_identity {
            // e^{2Y} − I = E (E + 2I)
            let e_plus_2i = &r + OMatrix::<f64, D, D>::identity_generic(n, n) * 2.0;
            r = &r * e_plus_2i;
        } else {
            r = &r * &r;
        }
    }
    if r.iter().all(|v| v.is_finite()) {
        Ok(r)
    } else {
        Err(overflow(norm1(m)))
    }
}

/// Dispatches to a stack-allocated `SMatrix<N, N>` for the FJMS sizes (8: the plant, 10: plant +
/// 2 inputs, 12, 14, 16: plant + several input blocks), else to `DMatrix`.
fn exp_dispatch(m: &DMatrix<f64>, minus_identity: bool) -> Result<DMatrix<f64>> {
    macro_rules! fixed {
        ($n:literal) => {{
            let sm = SMatrix::<f64, $n, $n>::from_column_slice(m.as_slice());
            let e = exp_generic(&sm, minus_identity)?;
            Ok(DMatrix::from_column_slice($n, $n, e.as_slice()))
        }};
    }
    match m.nrows() {
        0 => Ok(DMatrix::zeros(0, 0)),
        8 => fixed!(8),
        10 => fixed!(10),
        12 => fixed!(12),
        14 => fixed!(14),
        16 => fixed!(16),
        _ => exp_generic(m, minus_identity),
    }
}

fn overflow(norm: f64) -> FjmsError {
    FjmsError::param("M", "of 1-norm small enough that exp(M) is representable", norm)
}

fn singular_pade() -> FjmsError {
    FjmsError::param("M", "a matrix whose Padé denominator is invertible", f64::NAN)
}

/// The matrix exponential `e^M` of a square, finite matrix.
///
/// # Errors
/// [`FjmsError::Shape`] for a non-square matrix, [`FjmsError::Parameter`] for a non-finite entry
/// or a norm so large that `e^M` overflows.
pub fn expm(m: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    check_square("M", m)?;
    exp_dispatch(m, false)
}

/// `e^M − I`, evaluated without the cancellation of forming `e^M` first.
///
/// With the Padé approximant `r(M) = (V − U)⁻¹(V + U)`, `r(M) − I = (V − U)⁻¹ 2U`, and each
/// squaring `e^{2Y} − I = E (E + 2I)` with `E = e^Y − I`. For small `‖M‖` the result keeps its
/// relative accuracy, where `expm(M) − I` keeps only about `eps / ‖M‖`. (For strongly decaying
/// `M` use [`expm`]: there `e^M = I + E` would cancel instead.)
///
/// # Errors
/// As [`expm`].
pub fn expm_minus_identity(m: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    check_square("M", m)?;
    exp_dispatch(m, true)
}

fn check_zoh_args(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> Result<()> {
    check_square("A", a)?;
    if b.nrows() != a.nrows() {
        let n = a.nrows();
        return Err(FjmsError::shape(
            "B",
            format!("({n}, m) to match A of shape ({n}, {n})"),
            format!("({}, {})", b.nrows(), b.ncols()),
        ));
    }
    check_finite("B", b.as_slice())?;
    check_positive("Ts", ts)
}

/// Zero-order-hold discretisation `(Ad, Bd)` with `exp([A B; 0 0] Ts) = [Ad Bd; 0 I]`.
///
/// `B` may hold several input blocks side by side (e.g. `[Bu Bω E1]`): they are discretised together.
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    check_zoh_args(a, b, ts)?;
    let (n, m) = (a.nrows(), b.ncols());
    let mut aug = DMatrix::<f64>::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * ts));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * ts));
    let e = expm(&aug).map_err(|_| FjmsError::param("A", "such that exp(A Ts) is representable", norm1(a) * ts))?;
    Ok((e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, m)).into_owned()))
}

/// The paper's form of eq. (27): `Ad = e^{A Ts}`, `Bd = A⁻¹ (e^{A Ts} − I) B`.
///
/// `e^{A Ts} − I` comes from [`expm_minus_identity`] (no cancellation for small `A Ts`), and
/// `A⁻¹(·)` is an LU solve, not an explicit inverse.
///
/// # Errors
/// Besides the argument checks of [`zoh`], refuses `A` whose reciprocal 1-norm condition number is
/// below [`PAPER_ZOH_MIN_RCOND`] (the formula then loses every digit); use [`zoh`] instead.
pub fn paper_zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    check_zoh_args(a, b, ts)?;
    if a.nrows() == 0 {
        // An empty system is trivially invertible; its discretisation is empty, as for zoh.
        return Ok((DMatrix::zeros(0, 0), DMatrix::zeros(0, b.ncols())));
    }
    let lu = a.clone().lu();
    let rcond = match lu.try_inverse() {
        Some(inv) => 1.0 / (norm1(a) * norm1(&inv)),
        None => 0.0,
    };
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // also refuses NaN
    if !(rcond >= PAPER_ZOH_MIN_RCOND) {
        return Err(FjmsError::param(
            "A",
            format!("invertible with reciprocal condition number >= {PAPER_ZOH_MIN_RCOND:e} for the paper's A^-1(e^(A Ts) - I) form (use zoh)"),
            rcond,
        ));
    }
    let not_representable = |_| FjmsError::param("A", "such that exp(A Ts) is representable", norm1(a) * ts);
    let ad = expm(&(a * ts)).map_err(not_representable)?;
    let rhs = expm_minus_identity(&(a * ts)).map_err(not_representable)? * b;
    let bd = a.clone().lu().solve(&rhs).ok_or_else(|| FjmsError::param("A", "invertible", rcond))?;
    Ok((ad, bd))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).norm() / b.norm()
    }

    #[test]
    fn exp_of_diagonal_and_rotation() {
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-3.0, 0.5, 20.0]));
        let e = expm(&d).unwrap();
        for (i, v) in [-3.0f64, 0.5, 20.0].iter().enumerate() {
            let err = (e[(i, i)] / v.exp() - 1.0).abs();
            assert!(err < 1e-13, "{v}: {err:e}");
        }
        let w = 7.3;
        let rot = DMatrix::from_row_slice(2, 2, &[0.0, w, -w, 0.0]);
        let e = expm(&rot).unwrap();
        let exact = DMatrix::from_row_slice(2, 2, &[w.cos(), w.sin(), -w.sin(), w.cos()]);
        assert!(rel(&e, &exact) < 1e-14, "{}", rel(&e, &exact));
    }

    #[test]
    fn fixed_size_path_equals_dynamic_path() {
        for n in [8usize, 10, 12, 14, 16] {
            let m = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin() * 3.0 - 0.2 * i as f64);
            for minus_identity in [false, true] {
                let fixed = exp_dispatch(&m, minus_identity).unwrap();
                let dynamic = exp_generic(&m, minus_identity).unwrap();
                assert!(rel(&fixed, &dynamic) < 1e-13, "n = {n}: {}", rel(&fixed, &dynamic));
            }
        }
    }

    #[test]
    fn nilpotent_is_exact_polynomial() {
        let n = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 5.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0]);
        let exact = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 5.0 + 3.0, 0.0, 1.0, 3.0, 0.0, 0.0, 1.0]);
        assert!(rel(&expm(&n).unwrap(), &exact) < 1e-15);
    }

    #[test]
    fn expm_minus_identity_keeps_relative_accuracy() {
        for x in [-1e-10f64, 3e-7, -0.2, 4.0, 30.0] {
            let e = expm_minus_identity(&DMatrix::from_element(1, 1, x)).unwrap()[(0, 0)];
            let err = (e / x.exp_m1() - 1.0).abs();
            assert!(err < 5e-15 * x.abs().max(1.0), "x = {x}: {err:e}");
        }
    }

    #[test]
    fn zoh_of_scalar_and_paper_form_agree() {
        let a = DMatrix::from_row_slice(2, 2, &[-1.0, 2.0, 0.3, -4.0]);
        let b = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.5, 2.0]);
        let (ad, bd) = zoh(&a, &b, 0.01).unwrap();
        let (ad2, bd2) = paper_zoh(&a, &b, 0.01).unwrap();
        assert!(rel(&ad, &ad2) < 1e-14);
        assert!(rel(&bd, &bd2) < 1e-12);
        // Scalar: bd = (e^{a T} − 1)/a · b.
        let (ad, bd) = zoh(&DMatrix::from_element(1, 1, -2.0), &DMatrix::from_element(1, 1, 3.0), 0.5).unwrap();
        assert!((ad[(0, 0)] - (-1.0f64).exp()).abs() < 1e-15);
        assert!((bd[(0, 0)] - 3.0 * (1.0 - (-1.0f64).exp()) / 2.0).abs() < 1e-15);
    }

    #[test]
    fn errors_not_panics() {
        assert!(matches!(expm(&DMatrix::zeros(2, 3)), Err(FjmsError::Shape { .. })));
        assert!(expm(&DMatrix::from_element(2, 2, f64::NAN)).is_err());
        assert!(expm(&DMatrix::from_element(2, 2, 1e300)).is_err());
        let singular = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let e = paper_zoh(&singular, &DMatrix::identity(2, 2), 0.01).unwrap_err().to_string();
        assert!(e.contains("reciprocal condition"), "{e}");
        assert!(zoh(&singular, &DMatrix::identity(3, 1), 0.01).is_err());
        assert!(zoh(&singular, &DMatrix::identity(2, 1), -0.01).is_err());
        assert_eq!(expm(&DMatrix::zeros(0, 0)).unwrap().nrows(), 0);
        let (ad, bd) = paper_zoh(&DMatrix::zeros(0, 0), &DMatrix::zeros(0, 1), 0.01).unwrap();
        assert_eq!((ad.nrows(), bd.nrows(), bd.ncols()), (0, 0, 1));
    }
}
