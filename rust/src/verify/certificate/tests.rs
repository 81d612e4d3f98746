//! Unit tests of the certificate check and the null-space projection (no Python): every reason,
//! every data error, the sparse products in both compressions, the two projections.

use super::*;

/// Uniform numbers in [-1, 1) from a 64-bit linear congruential generator seeded with `seed`
/// (Knuth's MMIX constants): the tests' own reproducible source, no dependency.
fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// The compressed arrays of the dense `d` (its nonzero entries), by columns or by rows.
fn sparse(d: &DMatrix<f64>, major: Compressed) -> SparseA<'static> {
    let (m, n) = d.shape();
    let (outer, inner) = if major == Compressed::Columns { (n, m) } else { (m, n) };
    let (mut indptr, mut indices, mut data) = (vec![0], Vec::new(), Vec::new());
    for o in 0..outer {
        for i in 0..inner {
            let v = if major == Compressed::Columns { d[(i, o)] } else { d[(o, i)] };
            if v != 0.0 {
                indices.push(i);
                data.push(v);
            }
        }
        indptr.push(indices.len());
    }
    SparseA::new((m, n), major, indptr, indices, data).expect("valid")
}

/// Clarabel's triangle of the symmetric k×k `s` (inverse of `smat`).
fn svec(s: &DMatrix<f64>) -> Vec<f64> {
    let k = s.nrows();
    let mut v = Vec::new();
    for r in 0..k {
        for c in 0..=r {
            v.push(if r == c { s[(r, r)] } else { s[(r, c)] * 2f64.sqrt() });
        }
    }
    v
}

/// A certificate problem: z ∈ K (an orthant of 3, PSD blocks of order 4 and 1, an orthant of 2),
/// A (m, 5) with Aᵀz = 0 (random columns with their z-component removed), b with bᵀz = −2.
fn problem(seed: u64) -> (DMatrix<f64>, Vec<f64>, Vec<f64>, Vec<Cone>) {
    problem_with(seed, |_| ())
}

/// [`problem`] of the z that `edit` makes of its z (A and b are built for the edited z).
fn problem_with(seed: u64, edit: impl FnOnce(&mut Vec<f64>)) -> (DMatrix<f64>, Vec<f64>, Vec<f64>, Vec<Cone>) {
    let mut rnd = uniform(seed);
    let cones = vec![Cone::Nonneg(3), Cone::Psd(4), Cone::Psd(1), Cone::Nonneg(2)];
    let mut z: Vec<f64> = (0..3).map(|_| rnd().abs() + 0.1).collect();
    let g = DMatrix::from_fn(4, 4, |_, _| rnd());
    z.extend(svec(&(&g * g.transpose())));
    z.push(0.7);
    z.extend([0.0, 1.5]);
    edit(&mut z);
    let m = z.len();
    let zv = nalgebra::DVector::from_vec(z.clone());
    let mut a = DMatrix::from_fn(m, 5, |_, _| rnd());
    for j in 0..5 {
        let c = a.column(j).dot(&zv) / zv.norm_squared();
        let col = a.column(j) - &zv * c;
        a.set_column(j, &col);
    }
    let mut b: Vec<f64> = (0..m).map(|_| rnd()).collect();
    let bz: f64 = b.iter().zip(&z).map(|(p, q)| p * q).sum();
    b[0] -= (bz + 2.0) / z[0]; // now bᵀz = −2
    (a, b, z, cones)
}

fn check(a: &DMatrix<f64>, b: &[f64], z: &[f64], cones: &[Cone]) -> CertificateCheck {
    check_certificate(&sparse(a, Compressed::Columns), b, z, cones).expect("valid data")
}

#[test]
fn a_certificate_passes_in_both_compressions() {
    for seed in 1..6 {
        let (a, b, z, cones) = problem(seed);
        let c = check(&a, &b, &z, &cones);
        assert!(c.passed, "{c:?}");
        assert_eq!((c.bz, c.reason.as_str()), (-1.0, ""));
        let zn = z.iter().fold(0.0_f64, |m, v| m.max(v.abs())) / 2.0;
        assert!((c.z_norm - zn).abs() <= 1e-15 * zn);
        assert!(c.atz <= 1e-14 * zn, "{}", c.atz);
        // the orthant's 0.0 is the smallest entry; the PSD blocks are ⪰ 0
        assert_eq!(c.min_eig, 0.0);
        let r = check_certificate(&sparse(&a, Compressed::Rows), &b, &z, &cones).unwrap();
        assert_eq!((r.passed, r.reason.as_str()), (true, ""));
        assert!((r.atz - c.atz).abs() <= 1e-15 * zn && r.z_norm == c.z_norm && r.min_eig == c.min_eig);
    }
}

#[test]
fn min_eig_is_the_smallest_block_eigenvalue() {
    let (a, b, mut z, cones) = problem(7);
    for i in [0, 1, 2, 14, 15] {
        z[i] = 1.0; // orthants well inside: λ_min of the 4×4 block decides
    }
    z[13] = 5.0; // the 1×1 block
    let c = check(&a, &b, &z, &cones);
    let bz: f64 = b.iter().zip(&z).map(|(p, q)| p * q).sum();
    let zc: Vec<f64> = z.iter().map(|v| v / -bz).collect();
    let want = smat(&zc[3..13], 4).symmetric_eigenvalues().min();
    assert!((c.min_eig - want).abs() <= 1e-15 * c.z_norm, "{} {want}", c.min_eig);
}

#[test]
fn each_failure_has_the_references_reason() {
    let (a, b, z, cones) = problem(3);
    // A'z too large
    let mut a2 = a.clone();
    a2[(0, 0)] += 1.0;
    let c = check(&a2, &b, &z, &cones);
    assert_eq!((c.passed, c.reason.as_str(), c.bz), (false, "A'z too large", -1.0));
    assert!(c.atz > ATZ_TOL);
    // an orthant entry below −CONE_TOL·‖z‖∞; a PSD block with a negative eigenvalue
    let (a2, b2, z2, _) = problem_with(3, |z| z[1] = -1e-6);
    assert_eq!(check(&a2, &b2, &z2, &cones).reason, "z outside the cone");
    let (a3, b3, z3, _) = problem_with(3, |z| z[3] = -1.0); // the (0, 0) entry of the 4×4 block
    let c = check(&a3, &b3, &z3, &cones);
    assert_eq!(c.reason, "z outside the cone");
    assert!(c.min_eig < -0.1 * c.z_norm);
    // just inside the tolerance passes (‖z‖∞ ≥ 1.5 before the normalisation by |bᵀz| = 2)
    let (a4, b4, z4, _) = problem_with(3, |z| z[14] = -0.5e-9 * 1.5);
    let c = check(&a4, &b4, &z4, &cones);
    assert!(c.passed && c.min_eig < 0.0, "{c:?}");
    // b'z >= 0: the raw b'z, nothing normalised
    let nb: Vec<f64> = b.iter().map(|v| -v).collect();
    let c = check(&a, &nb, &z, &cones);
    assert_eq!((c.passed, c.reason.as_str()), (false, NOT_NEGATIVE));
    assert!((c.bz - 2.0).abs() < 1e-14 && c.atz.is_nan() && c.z_norm.is_nan() && c.min_eig.is_nan());
    let c = check(&a, &b, &vec![0.0; z.len()], &cones);
    assert_eq!((c.reason.as_str(), c.bz), (NOT_NEGATIVE, 0.0));
    // z not finite: b'z of it; z of the wrong length: NaN
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut z5 = z.clone();
        z5[4] = bad;
        let c = check(&a, &b, &z5, &cones);
        assert_eq!((c.passed, c.reason.as_str()), (false, NOT_FINITE));
        assert!(c.atz.is_nan() && c.z_norm.is_nan() && c.min_eig.is_nan());
    }
    let c = check(&a, &b, &z[1..], &cones);
    assert_eq!(c.reason, NOT_FINITE);
    assert!(c.bz.is_nan());
    // an unsupported cone stops the check where it stands: residuals, no min_eig
    let mut other = cones.clone();
    other[1] = Cone::Other("SecondOrderConeT".into());
    let c = check(&a, &b, &z, &other);
    assert_eq!((c.passed, c.reason.as_str(), c.bz), (false, "unsupported cone 'SecondOrderConeT'", -1.0));
    assert!(c.atz.is_finite() && c.z_norm.is_finite() && c.min_eig.is_nan());
    // cones that cover fewer rows, or more
    let c = check(&a, &b, &z, &cones[..3]);
    assert_eq!((c.passed, c.reason.as_str()), (false, "cones do not cover z"));
    assert!(c.min_eig.is_finite());
    let mut more = cones.clone();
    more.push(Cone::Psd(3));
    assert_eq!(check(&a, &b, &z, &more).reason, "cones do not cover z");
    more.push(Cone::Nonneg(usize::MAX));
    more.push(Cone::Psd(usize::MAX));
    assert_eq!(check(&a, &b, &z, &more).reason, "cones do not cover z");
}

#[test]
fn an_overflowing_normalisation_fails() {
    let a = DMatrix::from_column_slice(2, 1, &[1.0, -1.0]);
    let cones = [Cone::Nonneg(2)];
    // z/|b'z| = inf in the second entry
    let c = check(&a, &[-1.0, 0.0], &[1e-300, 1e300], &cones);
    assert_eq!((c.passed, c.reason.as_str()), (false, OVERFLOW));
    assert_eq!(c.bz, -1e-300);
    // b'z = −inf: z/|b'z| would be 0, no certificate at all
    let c = check(&a, &[-1e10, -1e10], &[1e300, 1e300], &cones);
    assert_eq!((c.reason.as_str(), c.bz), (OVERFLOW, f64::NEG_INFINITY));
}

#[test]
fn edge_cases_empty_orthant_1x1_block_no_columns() {
    // an empty orthant and a PSD block of order 0 cover no row; a 1×1 block is its entry
    let a = DMatrix::from_column_slice(2, 1, &[1.0, 1.0]);
    let z = [0.5, 0.5];
    let b = [-1.0, -1.0];
    let cones = [Cone::Nonneg(0), Cone::Psd(1), Cone::Psd(0), Cone::Nonneg(1)];
    let c = check(&a, &b, &z, &cones);
    assert_eq!((c.passed, c.reason.as_str()), (false, "A'z too large"));
    let a = DMatrix::from_column_slice(2, 1, &[1.0, -1.0]);
    let c = check(&a, &b, &z, &cones);
    assert!(c.passed && c.min_eig == 0.5 && c.z_norm == 0.5 && c.atz == 0.0, "{c:?}");
    let a = DMatrix::from_column_slice(2, 1, &[1.0, -1.5]);
    let c = check(&a, &b, &[0.6, 0.4], &[Cone::Psd(1), Cone::Psd(1)]);
    assert!(c.passed && c.min_eig == 0.4);
    // no cone rows at all: min_eig +inf (and the cones cover the empty z of an empty problem)
    let c = check(&DMatrix::zeros(0, 2), &[], &[], &[Cone::Nonneg(0)]);
    assert_eq!(c.reason, NOT_NEGATIVE);
    // A without columns: A'z is empty, ‖A'z‖ = 0
    let c = check(&DMatrix::zeros(2, 0), &b, &z, &[Cone::Nonneg(2)]);
    assert!(c.passed && c.atz == 0.0);
}

#[test]
fn malformed_data_is_an_error_naming_it() {
    let d = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 2.0, 3.0]);
    let name = |r: Result<SparseA<'_>>| match r {
        Err(FjmsError::Shape { name, .. }) | Err(FjmsError::Parameter { name, .. }) => name,
        Ok(_) => "ok".into(),
    };
    let csc = |p: Vec<usize>, i: Vec<usize>, x: Vec<f64>| SparseA::new((2, 2), Compressed::Columns, p, i, x);
    assert_eq!(name(csc(vec![0, 2, 3], vec![0, 1, 1], vec![1.0, 2.0, 3.0])), "ok");
    assert_eq!(name(csc(vec![0, 2], vec![0, 1], vec![1.0, 2.0])), "A.indptr");
    assert_eq!(name(csc(vec![1, 2, 3], vec![0, 1, 1], vec![1.0, 2.0, 3.0])), "A.indptr[0]");
    assert_eq!(name(csc(vec![0, 2, 1], vec![0, 1], vec![1.0, 2.0])), "A.indptr[2]");
    assert_eq!(name(csc(vec![0, 2, 3], vec![0, 1], vec![1.0, 2.0, 3.0])), "A.indices");
    assert_eq!(name(csc(vec![0, 2, 3], vec![0, 1, 1], vec![1.0, 2.0])), "A.data");
    assert_eq!(name(csc(vec![0, 2, 3], vec![0, 2, 1], vec![1.0, 2.0, 3.0])), "A.indices[1]");
    assert_eq!(name(csc(vec![0, 2, 3], vec![0, 1, 1], vec![1.0, f64::NAN, 3.0])), "A.data[1]");
    let csr = SparseA::new((2, 3), Compressed::Rows, vec![0, 1, 1], vec![2], vec![1.0]);
    assert_eq!(name(csr), "ok");
    let a = sparse(&d, Compressed::Columns);
    let err = |r: Result<CertificateCheck>| r.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(err(check_certificate(&a, &[1.0], &[1.0, 1.0], &[Cone::Nonneg(2)])).starts_with("b must have shape (2,)"));
    assert!(err(check_certificate(&a, &[1.0, f64::NAN], &[1.0, 1.0], &[Cone::Nonneg(2)])).starts_with("b[1] must be finite"));
    let e = Cone::from_names(&[("l".into(), 2), ("s".into(), -1)]).unwrap_err();
    assert!(e.to_string().starts_with("cones[1] must be of size >= 0"), "{e}");
    let ok = Cone::from_names(&[("l".into(), 2), ("s".into(), 3), ("ExpConeT".into(), 3)]).unwrap();
    assert_eq!(ok, vec![Cone::Nonneg(2), Cone::Psd(3), Cone::Other("ExpConeT".into())]);
}

#[test]
fn sparse_products_agree_with_the_dense_matrix() {
    let mut rnd = uniform(11);
    let d = DMatrix::from_fn(7, 4, |i, j| if (i + 2 * j) % 3 == 0 { 0.0 } else { rnd() });
    let z: Vec<f64> = (0..7).map(|_| rnd()).collect();
    let y: Vec<f64> = (0..4).map(|_| rnd()).collect();
    let atz = d.transpose() * nalgebra::DVector::from_vec(z.clone());
    let ay = &d * nalgebra::DVector::from_vec(y.clone());
    for major in [Compressed::Columns, Compressed::Rows] {
        let a = sparse(&d, major);
        assert!((nalgebra::DVector::from_vec(a.t_mul(&z)) - &atz).amax() < 1e-15);
        assert!((nalgebra::DVector::from_vec(a.mul(&y)) - &ay).amax() < 1e-15);
        assert!((a.gram() - d.transpose() * &d).amax() < 1e-14);
        assert_eq!(a.dense(), d);
    }
    // entries repeated at one position add up (scipy's convention)
    let a = SparseA::new((2, 1), Compressed::Columns, vec![0, 3], vec![0, 1, 0], vec![1.0, 2.0, 0.5]).unwrap();
    assert_eq!(a.dense(), DMatrix::from_column_slice(2, 1, &[1.5, 2.0]));
    assert_eq!(a.gram()[(0, 0)], 1.5 * 1.5 + 4.0);
    assert_eq!(a.t_mul(&[1.0, 1.0]), vec![3.5]);
    // rows out of column order, with repeated positions, by rows and by columns
    let d = DMatrix::from_row_slice(2, 3, &[1.5, 0.0, -2.0, 0.0, 3.0, 1.0]);
    let csr = SparseA::new((2, 3), Compressed::Rows, vec![0, 4, 6], vec![2, 0, 2, 0, 2, 1], vec![-1.0, 1.0, -1.0, 0.5, 1.0, 3.0])
        .unwrap();
    let csc = SparseA::new((2, 3), Compressed::Columns, vec![0, 2, 3, 6], vec![0, 0, 1, 1, 0, 0], vec![1.0, 0.5, 3.0, 1.0, -1.0, -1.0])
        .unwrap();
    for a in [csr, csc] {
        assert_eq!(a.dense(), d);
        assert!((a.gram() - d.transpose() * &d).amax() < 1e-15);
    }
}

/// z − A (AᵀA)⁻¹ Aᵀ z in nalgebra (the dense reference of a full-rank A).
fn dense_projection(a: &DMatrix<f64>, z: &[f64]) -> nalgebra::DVector<f64> {
    let zv = nalgebra::DVector::from_vec(z.to_vec());
    let y = (a.transpose() * a).cholesky().expect("full rank").solve(&(a.transpose() * &zv));
    zv - a * y
}

#[test]
fn projection_lands_in_the_null_space_of_a_transpose() {
    let mut rnd = uniform(21);
    let d = DMatrix::from_fn(30, 6, |i, j| if (i * 7 + j) % 4 == 0 { rnd() * 3.0 } else { 0.0 } + if i == j { 1.0 } else { 0.0 });
    let z: Vec<f64> = (0..30).map(|_| rnd()).collect();
    for major in [Compressed::Columns, Compressed::Rows] {
        let g = CertificateGram::new(sparse(&d, major));
        assert!(g.factored() && g.rank() == 6 && g.shape() == (30, 6));
        let zr = g.project(&z).unwrap();
        let atz = d.transpose() * nalgebra::DVector::from_vec(zr.clone());
        assert!(atz.amax() < 1e-14, "{}", atz.amax());
        let want = dense_projection(&d, &z);
        assert!((nalgebra::DVector::from_vec(zr.clone()) - &want).amax() < 1e-13);
        // the pivoted QR gives the same projection
        let qr = PivotedQr::new(d.clone());
        assert_eq!(qr.rank(), 6);
        assert!((nalgebra::DVector::from_vec(qr.project(&z)) - &want).amax() < 1e-13);
        // a projected z projects onto itself
        let again = g.project(&zr).unwrap();
        assert!(again.iter().zip(&zr).all(|(p, q)| (p - q).abs() < 1e-14));
    }
    // NaN spreads, never panics; a z of another length is an error
    let g = CertificateGram::new(sparse(&d, Compressed::Columns));
    let mut bad = z.clone();
    bad[3] = f64::NAN;
    assert!(g.project(&bad).unwrap().iter().any(|v| v.is_nan()));
    assert!(g.project(&z[1..]).unwrap_err().to_string().starts_with("z must have shape (30,)"));
}

#[test]
fn rank_deficient_a_falls_back_to_the_pivoted_qr() {
    let mut rnd = uniform(31);
    let full = DMatrix::from_fn(12, 3, |_, _| rnd());
    // a zero column and a repeated one: rank 3 of 5 columns
    let mut d = DMatrix::zeros(12, 5);
    d.set_column(0, &full.column(0));
    d.set_column(1, &full.column(1));
    d.set_column(3, &full.column(2));
    d.set_column(4, &full.column(1));
    let z: Vec<f64> = (0..12).map(|_| rnd()).collect();
    let g = CertificateGram::new(sparse(&d, Compressed::Columns));
    assert!(!g.factored());
    assert_eq!(g.rank(), 3);
    let zr = g.project(&z).unwrap();
    let want = dense_projection(&full, &z);
    assert!((nalgebra::DVector::from_vec(zr) - want).amax() < 1e-14);
    // A = 0: nothing to remove; no columns: nothing either
    let g = CertificateGram::new(sparse(&DMatrix::zeros(4, 2), Compressed::Columns));
    assert!(!g.factored() && g.rank() == 0);
    assert_eq!(g.project(&[1.0, 2.0, 3.0, 4.0]).unwrap(), vec![1.0, 2.0, 3.0, 4.0]);
    let g = CertificateGram::new(sparse(&DMatrix::zeros(3, 0), Compressed::Columns));
    assert!(g.factored() && g.rank() == 0);
    assert_eq!(g.project(&[1.0, 2.0, 3.0]).unwrap(), vec![1.0, 2.0, 3.0]);
}

#[test]
fn a_previous_certificate_projected_onto_new_data_passes() {
    let (a, b, z, cones) = problem_with(5, |z| z[14] = 0.3); // inside K: a small move keeps it there
    // the next step's A: the same pattern, slightly other values (Aᵀz ≠ 0 now)
    let mut rnd = uniform(55);
    let a1 = a.map(|v| if v != 0.0 { v * (1.0 + 1e-3 * rnd()) } else { 0.0 });
    assert_eq!(check(&a1, &b, &z, &cones).reason, "A'z too large");
    let sa = sparse(&a1, Compressed::Columns);
    let g = CertificateGram::new(sa.clone());
    let c = check_projected(&g, &sa, &b, &z, &cones).unwrap();
    assert!(c.passed, "{c:?}");
    assert!(c.atz < 1e-14 * c.z_norm);
    // the same as checking the projection
    let direct = check_certificate(&sa, &b, &g.project(&z).unwrap(), &cones).unwrap();
    assert_eq!(c, direct);
    // a gram of another A of this shape can only fail the check; of another shape it is an error
    let other = CertificateGram::new(sparse(&a1.map(|v| v * v + 0.1), Compressed::Columns));
    assert!(!check_projected(&other, &sa, &b, &z, &cones).unwrap().passed);
    let small = CertificateGram::new(sparse(&a1.columns(0, 2).into_owned(), Compressed::Columns));
    let e = check_projected(&small, &sa, &b, &z, &cones).unwrap_err();
    assert!(e.to_string().starts_with("gram must have shape of A's shape"), "{e}");
    // z of the wrong length fails (as check_certificate), NaN fails
    assert_eq!(check_projected(&g, &sa, &b, &z[1..], &cones).unwrap().reason, NOT_FINITE);
    let mut bad = z.clone();
    bad[0] = f64::NAN;
    assert_eq!(check_projected(&g, &sa, &b, &bad, &cones).unwrap().reason, NOT_FINITE);
}
