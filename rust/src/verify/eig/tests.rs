//! Unit tests of the eigenvalue kernels (against nalgebra and the straightforward versions).

use super::general::*;
use super::symmetric::*;
use nalgebra::DMatrix;

/// Uniform numbers in [-1, 1) from a 64-bit linear congruential generator seeded with `seed`
/// (Knuth's MMIX constants): the tests' own reproducible source, no dependency.
fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

#[test]
fn min_eig_ratio_of_diagonal_and_rotated_matrices() {
    let m = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![3.0, -0.5, 2.0, 7.0]));
    assert!((min_eig_ratio(&m) - (-0.5 / 7.0)).abs() < 1e-15);
    // Q diag Qᵀ with a Householder Q: same eigenvalues
    let v = nalgebra::DVector::from_vec(vec![1.0, 2.0, -1.0, 0.5]);
    let q: DMatrix<f64> = DMatrix::identity(4, 4) - (&v * v.transpose()) * (2.0 / v.norm_squared());
    let r = &q * &m * q.transpose();
    assert!((min_eig_ratio(&r) - (-0.5 / 7.0)).abs() < 1e-14);
    let big = &r * 1e300;
    assert!((min_eig_ratio(&big) - (-0.5 / 7.0)).abs() < 1e-14);
    assert_eq!(min_eig_ratio(&DMatrix::zeros(3, 3)), 0.0);
    let mut bad = r.clone();
    bad[(1, 1)] = f64::NAN;
    assert_eq!(min_eig_ratio(&bad), f64::NEG_INFINITY);
    assert_eq!(min_eig_ratio(&DMatrix::from_element(1, 1, -2.0)), -1.0);
    // a column whose part below the diagonal squares to a subnormal: finite, the diagonal's ratio
    let mut tiny = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, -0.5, 2.0]));
    tiny[(2, 0)] = 1e-160;
    tiny[(0, 2)] = 1e-160;
    assert!((min_eig_ratio(&tiny) - (-0.25)).abs() < 1e-15);
}

/// The bisection `extreme_eigenvalues` did before the trisection: the k-th smallest eigenvalue
/// to the same width, from the same bracket.
fn bisection(d: &[f64], e: &[f64], k: usize) -> f64 {
    let Bracket { e2, mut lo, mut hi, width, pivmin } = gershgorin_bracket(d, e);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if hi - lo <= width || mid <= lo || mid >= hi {
            break;
        }
        if count_below(d, &e2, mid, pivmin) >= k {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn min_eig_ratio_agrees_with_nalgebra_eigenvalues() {
    let mut rnd = uniform(4242);
    for n in 2..=26 {
        for scale in [1e-5, 1.0, 1e5] {
            let b = DMatrix::from_fn(n, n, |_, _| rnd() * scale);
            let mut s = &b + b.transpose();
            if n > 4 {
                // a block already tridiagonal in its first columns, and a near-singular direction
                for i in 3..n {
                    s[(i, 0)] = 0.0;
                    s[(0, i)] = 0.0;
                }
            }
            let ev = s.clone().symmetric_eigenvalues();
            let lo = ev.iter().fold(f64::INFINITY, |a, v| a.min(*v));
            let nrm = ev.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let got = min_eig_ratio(&s);
            assert!((got - lo / nrm).abs() < 1e-13, "{n} {scale}: {got} {}", lo / nrm);
        }
    }
}

#[test]
fn min_eig_ratios_are_min_eig_ratio_bit_for_bit() {
    // matrices of several orders in mixed order (pairs of one order are searched together, an odd
    // one alone), with the ones that need no search between them
    let mut rnd = uniform(99);
    let mut ms = Vec::new();
    for i in 0..23 {
        let n = [9, 24, 9, 3, 9, 1, 24, 2][i % 8];
        let b = DMatrix::from_fn(n, n, |_, _| rnd() * 10f64.powi((i % 5) as i32 - 2));
        let mut s = &b + b.transpose();
        if i % 4 == 0 && n > 2 {
            s[(0, 0)] = s[(1, 1)]; // a near-singular direction
        }
        ms.push(s);
    }
    ms.insert(4, DMatrix::zeros(9, 9));
    let mut bad = ms[0].clone();
    bad[(2, 3)] = f64::NAN;
    ms.insert(7, bad);
    ms.insert(9, DMatrix::zeros(0, 0));
    let refs: Vec<&DMatrix<f64>> = ms.iter().collect();
    let together = min_eig_ratios(&refs);
    assert_eq!(together.len(), ms.len());
    for (m, r) in ms.iter().zip(&together) {
        assert_eq!(r.to_bits(), min_eig_ratio(m).to_bits(), "order {}", m.nrows());
    }
}

#[test]
fn trisection_agrees_with_bisection() {
    let mut rnd = uniform(777);
    for n in 1..=30 {
        for scale in [1e-6, 1.0, 1e6] {
            let d: Vec<f64> = (0..n).map(|_| rnd() * scale).collect();
            let mut e: Vec<f64> = (0..n - 1).map(|_| rnd() * scale).collect();
            if n > 3 {
                e[n / 2] = 0.0; // a split: repeated and clustered eigenvalues
            }
            let (lo, hi) = extreme_eigenvalues(&d, &e);
            let tn = d.iter().chain(&e).fold(0.0_f64, |a, v| a.max(v.abs())) * 3.0;
            assert!((lo - bisection(&d, &e, 1)).abs() <= 4.0 * f64::EPSILON * tn, "{n} {scale}");
            assert!((hi - bisection(&d, &e, n)).abs() <= 4.0 * f64::EPSILON * tn, "{n} {scale}");
        }
    }
}

#[test]
fn extreme_eigenvalues_of_a_known_tridiagonal() {
    // tridiag(-1, 2, -1) of order n: 2 - 2 cos(kπ/(n+1))
    let n = 24;
    let d = vec![2.0; n];
    let e = vec![-1.0; n - 1];
    let (lo, hi) = extreme_eigenvalues(&d, &e);
    let pi = std::f64::consts::PI;
    assert!((lo - (2.0 - 2.0 * (pi / (n as f64 + 1.0)).cos())).abs() < 1e-14);
    assert!((hi - (2.0 - 2.0 * (n as f64 * pi / (n as f64 + 1.0)).cos())).abs() < 1e-14);
}

#[test]
fn spectral_radius_of_rotations_and_bad_input() {
    let c = 0.3_f64.cos() * 0.9;
    let s = 0.3_f64.sin() * 0.9;
    let a = DMatrix::from_row_slice(3, 3, &[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 0.5]);
    assert!((spectral_radius(a) - 0.9).abs() < 1e-15);
    let mut b = DMatrix::<f64>::identity(2, 2);
    b[(0, 1)] = f64::INFINITY;
    assert_eq!(spectral_radius(b), f64::INFINITY);
    assert_eq!(spectral_radius(DMatrix::zeros(0, 0)), 0.0);
    assert_eq!(spectral_radius(DMatrix::from_element(1, 1, -0.7)), 0.7);
}

#[test]
fn spectral_radius_agrees_with_nalgebra_schur_on_many_matrices() {
    let mut rnd = uniform(12345);
    for n in 1..=12 {
        for scale in [1e-3, 1.0, 1e3] {
            let a = DMatrix::from_fn(n, n, |_, _| rnd() * scale);
            let want = nalgebra::linalg::Schur::new(a.clone())
                .complex_eigenvalues()
                .iter()
                .fold(0.0_f64, |m, z| m.max(z.norm()));
            let got = spectral_radius(a);
            assert!((got - want).abs() <= 1e-12 * want.max(1e-300), "{n} {scale}: {got} {want}");
        }
    }
    // a Jordan-like block and a rotation with a zero diagonal
    let mut j = DMatrix::<f64>::identity(4, 4) * 0.5;
    for i in 0..3 {
        j[(i, i + 1)] = 1.0;
    }
    assert!((spectral_radius(j) - 0.5).abs() < 1e-3);
    let r = DMatrix::from_row_slice(2, 2, &[0.0, -2.0, 2.0, 0.0]);
    assert!((spectral_radius(r) - 2.0).abs() < 1e-15);
    // a huge finite matrix: finite radius, scaled back
    let big = DMatrix::from_row_slice(2, 2, &[3e306, 0.0, 0.0, -5e306]);
    assert!((spectral_radius(big) / 5e306 - 1.0).abs() < 1e-15);
}

#[test]
fn cholesky_refuses_non_positive_pivots_only() {
    let a = DMatrix::from_row_slice(3, 3, &[4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0]);
    let l = cholesky(&a).unwrap();
    assert!((&l * l.transpose() - &a).abs().max() < 1e-15);
    let b = DMatrix::from_row_slice(3, 1, &[1.0, -2.0, 0.5]);
    let y = cholesky_solve(&l, &b);
    assert!((&a * y - b).abs().max() < 1e-14);
    let mut c = a.clone();
    c[(2, 2)] = 0.0;
    assert!(cholesky(&c).is_none());
    assert!(cholesky(&DMatrix::from_element(2, 2, f64::NAN)).is_some());
}

#[test]
fn min_eigenvalues_agree_with_nalgebra_and_with_the_ratios() {
    let mut rnd = uniform(2718);
    let mut ms = Vec::new();
    for i in 0..14 {
        let n = [24, 9, 1, 9, 3, 2, 24][i % 7];
        let b = DMatrix::from_fn(n, n, |_, _| rnd() * 10f64.powi((i % 5) as i32 - 2));
        ms.push(&b * b.transpose() - DMatrix::identity(n, n) * 1e-3 * (i as f64));
    }
    ms.push(DMatrix::zeros(4, 4));
    let refs: Vec<&DMatrix<f64>> = ms.iter().collect();
    let lo = min_eigenvalues(&refs);
    let ratios = min_eig_ratios(&refs);
    for ((m, got), r) in ms.iter().zip(&lo).zip(&ratios) {
        let ev = m.clone().symmetric_eigenvalues();
        let want = ev.min();
        let nrm = ev.amax();
        assert!((got - want).abs() <= 1e-14 * nrm.max(1e-300), "order {}: {got} {want}", m.nrows());
        // the same search: λ_min / ‖M‖₂ is the ratio
        assert!(nrm == 0.0 && *r == 0.0 || (got / nrm - r).abs() <= 1e-14);
    }
    assert_eq!(min_eigenvalues(&[&DMatrix::zeros(0, 0)]), vec![f64::INFINITY]);
    assert!(min_eigenvalues(&[&DMatrix::from_element(2, 2, f64::NAN)])[0].is_nan());
    assert_eq!(min_eigenvalues(&[&DMatrix::from_element(1, 1, -2.5)]), vec![-2.5]);
}

/// The Cholesky factorisation and solve as they were written first (element by element, L's rows
/// strided): the order of every sum the contiguous versions keep.
fn cholesky_by_entries(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let mut l = DMatrix::zeros(n, n);
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d <= 0.0 {
            return None;
        }
        let ljj = d.sqrt();
        l[(j, j)] = ljj;
        for i in (j + 1)..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / ljj;
        }
    }
    Some(l)
}

fn cholesky_solve_by_entries(l: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let n = l.nrows();
    let mut y = b.clone();
    for c in 0..y.ncols() {
        for i in 0..n {
            let mut s = y[(i, c)];
            for k in 0..i {
                s -= l[(i, k)] * y[(k, c)];
            }
            y[(i, c)] = s / l[(i, i)];
        }
        for i in (0..n).rev() {
            let mut s = y[(i, c)];
            for k in (i + 1)..n {
                s -= l[(k, i)] * y[(k, c)];
            }
            y[(i, c)] = s / l[(i, i)];
        }
    }
    y
}

#[test]
fn cholesky_and_its_solve_are_the_entrywise_versions_bit_for_bit() {
    let mut rnd = uniform(1618);
    for n in [1, 2, 3, 8, 9, 24, 56, 61] {
        let g = DMatrix::from_fn(n, n + 2, |_, _| rnd());
        let a = &g * g.transpose();
        let l = cholesky(&a).expect("positive definite");
        let want = cholesky_by_entries(&a).unwrap();
        assert!(l.iter().zip(want.iter()).all(|(p, q)| p.to_bits() == q.to_bits()), "order {n}");
        let b = DMatrix::from_fn(n, 3, |_, _| rnd());
        let y = cholesky_solve(&l, &b);
        let yw = cholesky_solve_by_entries(&want, &b);
        assert!(y.iter().zip(yw.iter()).all(|(p, q)| p.to_bits() == q.to_bits()), "order {n}");
        // a zero pivot midway is refused by both
        let mut c = a.clone();
        for k in 0..n {
            c[(n / 2, k)] = 0.0;
            c[(k, n / 2)] = 0.0;
        }
        assert!(cholesky(&c).is_none() && cholesky_by_entries(&c).is_none());
    }
    assert_eq!(cholesky(&DMatrix::zeros(0, 0)).map(|l| l.nrows()), Some(0));
}
