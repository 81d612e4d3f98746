//! Problems with known answers: LPs and SDPs with a known optimum, infeasible and unbounded
//! problems with certificates, a problem without a strict interior, and the Schur complement
//! against its definition.

use super::cones::psd::{svec, svec_len};
use super::*;

/// Dense (row-major m × n) → CSC pattern + data, keeping explicit zeros out.
fn csc(m: usize, n: usize, dense: &[f64]) -> (CscPattern, Vec<f64>) {
    let (mut indptr, mut indices, mut data) = (vec![0], vec![], vec![]);
    for j in 0..n {
        for i in 0..m {
            let v = dense[i * n + j];
            if v != 0.0 {
                indices.push(i);
                data.push(v);
            }
        }
        indptr.push(indices.len());
    }
    (CscPattern::new(m, n, indptr, indices).unwrap(), data)
}

fn solve(m: usize, n: usize, a: &[f64], q: &[f64], b: &[f64], cones: &[ConeSpec]) -> Solution {
    let (p, data) = csc(m, n, a);
    let mut s = ConicSolver::new(p, cones).unwrap();
    s.solve(q, &data, b, &Settings::default()).unwrap()
}

#[test]
fn lp_known_optimum() {
    // min −x1 − x2  s.t.  x1 + 2x2 ≤ 4, 3x1 + x2 ≤ 6, x ≥ 0  →  x = (8/5, 6/5), −14/5
    let a = [1.0, 2.0, 3.0, 1.0, -1.0, 0.0, 0.0, -1.0];
    let sol = solve(4, 2, &a, &[-1.0, -1.0], &[4.0, 6.0, 0.0, 0.0], &[ConeSpec::Nonneg(4)]);
    assert_eq!(sol.status, Status::Optimal);
    assert!((sol.x[0] - 1.6).abs() < 1e-7 && (sol.x[1] - 1.2).abs() < 1e-7, "{:?}", sol.x);
    assert!((sol.pobj + 2.8).abs() < 1e-7);
    // dual: z ≥ 0 with Aᵀz + q = 0
    assert!(sol.z.iter().all(|&z| z >= 0.0));
    assert!((sol.z[0] - 0.4).abs() < 1e-7 && (sol.z[1] - 0.2).abs() < 1e-7, "{:?}", sol.z);
}

#[test]
fn sdp_max_eigenvalue() {
    // min t  s.t.  t I − M ⪰ 0  →  t = λ_max(M)
    let k = 3;
    let mm = [2.0, -1.0, 0.0, -1.0, 2.0, -1.0, 0.0, -1.0, 2.0];
    let mut eye = vec![0.0; 9];
    for i in 0..k {
        eye[i * k + i] = 1.0;
    }
    let (mut bm, mut ai) = (vec![0.0; 6], vec![0.0; 6]);
    svec(k, &mm, &mut bm);
    svec(k, &eye, &mut ai);
    let b: Vec<f64> = bm.iter().map(|v| -v).collect();
    let a: Vec<f64> = ai.iter().map(|v| -v).collect();
    let sol = solve(6, 1, &a, &[1.0], &b, &[ConeSpec::Psd(3)]);
    assert_eq!(sol.status, Status::Optimal);
    let exact = 2.0 + std::f64::consts::SQRT_2;
    assert!((sol.x[0] - exact).abs() < 1e-7, "{} vs {exact}", sol.x[0]);
    assert!(sol.iterations < 30);
}

#[test]
fn sdp_two_variables_and_mixed_cones() {
    // min x1 + x2  s.t.  [[x1, 1], [1, x2]] ⪰ 0, x1 ≤ 10  →  x = (1, 1), value 2
    let r2 = std::f64::consts::SQRT_2;
    // rows: l(1): 10 − x1 ≥ 0 ; s(2): svec = (x1, √2, x2)
    let a = [1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0];
    let sol = solve(4, 2, &a, &[1.0, 1.0], &[10.0, 0.0, r2, 0.0], &[ConeSpec::Nonneg(1), ConeSpec::Psd(2)]);
    assert_eq!(sol.status, Status::Optimal);
    // x enters to second order around the optimum (x1 x2 = 1): 1e-8 in the objective is ~1e-6 in x
    assert!((sol.x[0] - 1.0).abs() < 1e-5 && (sol.x[1] - 1.0).abs() < 1e-5, "{:?}", sol.x);
    assert!((sol.pobj - 2.0).abs() < 1e-7);
    assert!(sol.gap_rel <= 1e-8);
}

#[test]
fn primal_infeasible_certificate() {
    // x ≥ 1 and x ≤ 0
    let sol = solve(2, 1, &[-1.0, 1.0], &[1.0], &[-1.0, 0.0], &[ConeSpec::Nonneg(2)]);
    assert_eq!(sol.status, Status::PrimalInfeasible);
    let (z, b) = (&sol.z, [-1.0, 0.0]);
    let bz: f64 = z.iter().zip(&b).map(|(x, y)| x * y).sum();
    assert!((bz + 1.0).abs() < 1e-12);
    assert!((z[1] - z[0]).abs() <= 1e-8, "Aᵀz = {}", z[1] - z[0]);
    assert!(z.iter().all(|&v| v >= 0.0));
}

#[test]
fn sdp_infeasible_certificate() {
    // [[x, 1], [1, −x]] ⪰ 0 is empty (x ≥ 0 and −x ≥ 0 and −x² − 1 ≥ 0)
    let r2 = std::f64::consts::SQRT_2;
    let sol = solve(3, 1, &[-1.0, 0.0, 1.0], &[0.0], &[0.0, r2, 0.0], &[ConeSpec::Psd(2)]);
    assert_eq!(sol.status, Status::PrimalInfeasible, "{sol:?}");
    let atz = -sol.z[0] + sol.z[2];
    assert!(atz.abs() <= 1e-8);
    let bz = r2 * sol.z[1];
    assert!((bz + 1.0).abs() < 1e-12);
}

#[test]
fn dual_infeasible_certificate() {
    // min −x  s.t.  x ≥ 0 : unbounded
    let sol = solve(1, 1, &[-1.0], &[-1.0], &[0.0], &[ConeSpec::Nonneg(1)]);
    assert_eq!(sol.status, Status::DualInfeasible);
    assert!((sol.x[0] - 1.0).abs() < 1e-12);
    assert!((-sol.x[0] + sol.s[0]).abs() < 1e-8);
}

#[test]
fn no_strict_interior() {
    // [[1, x], [x, 0]] ⪰ 0 forces x = 0; min −x → 0
    let r2 = std::f64::consts::SQRT_2;
    let sol = solve(3, 1, &[0.0, -r2, 0.0], &[-1.0], &[1.0, 0.0, 0.0], &[ConeSpec::Psd(2)]);
    assert!(matches!(sol.status, Status::Optimal), "{sol:?}");
    assert!(sol.x[0].abs() < 1e-4, "{}", sol.x[0]);
}

#[test]
fn workspace_reuse_is_repeatable() {
    let a = [1.0, 2.0, 3.0, 1.0, -1.0, 0.0, 0.0, -1.0];
    let (p, data) = csc(4, 2, &a);
    let mut s = ConicSolver::new(p, &[ConeSpec::Nonneg(4)]).unwrap();
    let st = Settings::default();
    let one = s.solve(&[-1.0, -1.0], &data, &[4.0, 6.0, 0.0, 0.0], &st).unwrap();
    let _other = s.solve(&[1.0, -3.0], &data, &[4.0, 6.0, 0.0, 0.0], &st).unwrap();
    let two = s.solve(&[-1.0, -1.0], &data, &[4.0, 6.0, 0.0, 0.0], &st).unwrap();
    assert_eq!(one.x, two.x);
    assert_eq!(one.iterations, two.iterations);
}

#[test]
fn bad_input_is_an_error() {
    let (p, data) = csc(4, 2, &[1.0, 2.0, 3.0, 1.0, -1.0, 0.0, 0.0, -1.0]);
    assert!(ConicSolver::new(p.clone(), &[ConeSpec::Nonneg(3)]).is_err());
    assert!(ConicSolver::new(p.clone(), &[ConeSpec::Nonneg(4), ConeSpec::Psd(0)]).is_err());
    assert!(ConicSolver::new(p.clone(), &[]).is_err());
    let mut s = ConicSolver::new(p, &[ConeSpec::Nonneg(4)]).unwrap();
    let st = Settings::default();
    assert!(s.solve(&[1.0], &data, &[0.0; 4], &st).is_err());
    assert!(s.solve(&[1.0, f64::NAN], &data, &[0.0; 4], &st).is_err());
    assert!(s.solve(&[1.0, 1.0], &data[..3], &[0.0; 4], &st).is_err());
    assert!(CscPattern::new(2, 1, vec![0, 2], vec![1, 0]).is_err());
    assert!(CscPattern::new(2, 1, vec![0, 1], vec![2]).is_err());
    assert!(CscPattern::new(2, 1, vec![0], vec![]).is_err());
    assert!(CscPattern::new(2, 0, vec![0], vec![]).is_ok());
    assert!(ConicSolver::new(CscPattern::new(2, 0, vec![0], vec![]).unwrap(), &[ConeSpec::Nonneg(2)]).is_err());
}

#[test]
fn max_iterations_is_reported() {
    let a = [1.0, 2.0, 3.0, 1.0, -1.0, 0.0, 0.0, -1.0];
    let (p, data) = csc(4, 2, &a);
    let mut s = ConicSolver::new(p, &[ConeSpec::Nonneg(4)]).unwrap();
    let st = Settings { max_iter: 2, ..Default::default() };
    let sol = s.solve(&[-1.0, -1.0], &data, &[4.0, 6.0, 0.0, 0.0], &st).unwrap();
    assert_eq!(sol.status, Status::MaxIterations);
    assert_eq!(sol.iterations, 2);
}

#[test]
fn schur_complement_matches_definition() {
    // random-ish A over l(2) × s(3) × s(2): H from schur_add == Σ_j Aᵀ (WᵀW)⁻¹ A e_j
    let (m, n) = (2 + svec_len(3) + svec_len(2), 4);
    let a: Vec<f64> = (0..m * n).map(|q| if q % 3 == 0 { 0.0 } else { ((q * 37) % 17) as f64 / 17.0 - 0.5 }).collect();
    let (p, data) = csc(m, n, &a);
    let specs = [ConeSpec::Nonneg(2), ConeSpec::Psd(3), ConeSpec::Psd(2)];
    let mut solver = ConicSolver::new(p.clone(), &specs).unwrap();
    let cones = &mut solver.ipm.cones;
    // an interior (s, z): s = e + small, z = 2e + small
    let mut s = vec![0.0; m];
    let mut z = vec![0.0; m];
    for c in cones.iter() {
        let (o, d) = (c.offset(), c.dim());
        c.add_e(&mut s[o..o + d], 1.0);
        c.add_e(&mut z[o..o + d], 2.0);
    }
    for i in 0..m {
        s[i] += 0.05 * ((i * 7 % 5) as f64 - 2.0) / 2.0;
        z[i] += 0.07 * ((i * 3 % 4) as f64 - 1.5) / 1.5;
    }
    for c in cones.iter_mut() {
        let (o, d) = (c.offset(), c.dim());
        assert!(c.update_scaling(&s[o..o + d], &z[o..o + d]));
    }
    let mut h = vec![0.0; n * n];
    for c in cones.iter_mut() {
        c.schur_add(&data, &mut h, n);
    }
    let mut col = vec![0.0; m];
    let mut wcol = vec![0.0; m];
    let mut aw = vec![0.0; n];
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        kkt::a_mul(&p, &data, &e, &mut col);
        // (WᵀW)⁻¹ = W⁻¹ W⁻ᵀ
        let mut tmp = vec![0.0; m];
        kkt::scale(cones, true, &col, &mut tmp);
        kkt::scale(cones, false, &tmp, &mut wcol);
        kkt::at_mul(&p, &data, &wcol, &mut aw);
        for i in 0..=j {
            assert!(
                (h[i * n + j] - aw[i]).abs() < 1e-12 * (1.0 + aw[i].abs()),
                "H[{i},{j}] {} vs {}",
                h[i * n + j],
                aw[i]
            );
        }
    }
}

/// `min t  s.t.  t I − M ⪰ 0` for a symmetric `M` (k × k, row-major): the data `(a, b)` in svec.
fn max_eig_data(k: usize, mm: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut eye = vec![0.0; k * k];
    for i in 0..k {
        eye[i * k + i] = 1.0;
    }
    let (mut bm, mut ai) = (vec![0.0; svec_len(k)], vec![0.0; svec_len(k)]);
    svec(k, mm, &mut bm);
    svec(k, &eye, &mut ai);
    (ai.iter().map(|v| -v).collect(), bm.iter().map(|v| -v).collect())
}

#[test]
fn warm_start_reaches_the_cold_optimum_in_fewer_iterations() {
    let k = 4;
    let m0 = [2.0, -1.0, 0.3, 0.0, -1.0, 2.0, -1.0, 0.1, 0.3, -1.0, 2.0, -1.0, 0.0, 0.1, -1.0, 1.5];
    let (a, b0) = max_eig_data(k, &m0);
    let (p, data) = csc(svec_len(k), 1, &a);
    let mut s = ConicSolver::new(p, &[ConeSpec::Psd(k)]).unwrap();
    let st = Settings::default();
    let first = s.solve(&[1.0], &data, &b0, &st).unwrap();
    assert_eq!(first.status, Status::Optimal);
    let snap = first.snapshot.clone().expect("an optimal solve keeps a snapshot");
    assert_eq!(snap.tau, 1.0);
    // a nearby problem: M perturbed by 1 %
    let m1: Vec<f64> =
        m0.iter().enumerate().map(|(i, v)| v * (1.0 + 0.01 * ((i * 7 % 5) as f64 - 2.0) / 2.0)).collect();
    let m1: Vec<f64> = (0..k * k).map(|i| 0.5 * (m1[i] + m1[(i % k) * k + i / k])).collect();
    let (_, b1) = max_eig_data(k, &m1);
    let cold = s.solve(&[1.0], &data, &b1, &st).unwrap();
    let warm = s.solve_from(&[1.0], &data, &b1, &st, &snap).unwrap();
    assert_eq!((cold.status, warm.status), (Status::Optimal, Status::Optimal));
    assert!(warm.warm && !cold.warm);
    assert!((warm.x[0] - cold.x[0]).abs() < 1e-7, "{} vs {}", warm.x[0], cold.x[0]);
    assert!(warm.iterations < cold.iterations, "warm {} cold {}", warm.iterations, cold.iterations);
}

#[test]
fn warm_start_is_not_slowed_by_a_loose_bound() {
    // min x1 + 2 x2 s.t. x1 + x2 >= 1 (then 1.01), x <= big (loose), x >= 0: the warm start's unit
    // point on a row is (max(1, |b_i|), 1/max(1, |b_i|)), so a bound of 1e7 costs the warm solve
    // nothing against one of 100 (with (1, 1) there: 8 iterations against 5)
    let a = [-1.0, -1.0, 1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0, -1.0];
    let (p, data) = csc(5, 2, &a);
    let st = Settings::default();
    let mut warm_its = vec![];
    for big in [1e2, 1e7] {
        let mut s = ConicSolver::new(p.clone(), &[ConeSpec::Nonneg(5)]).unwrap();
        let b0 = [-1.0, big, big, 0.0, 0.0];
        let snap = s.solve(&[1.0, 2.0], &data, &b0, &st).unwrap().snapshot.unwrap();
        let b1 = [-1.01, big, big, 0.0, 0.0];
        let cold = s.solve(&[1.0, 2.0], &data, &b1, &st).unwrap();
        let warm = s.solve_from(&[1.0, 2.0], &data, &b1, &st, &snap).unwrap();
        assert_eq!((cold.status, warm.status), (Status::Optimal, Status::Optimal));
        assert!(warm.warm && (warm.x[0] - 1.01).abs() < 1e-7 && warm.x[1].abs() < 1e-7, "{:?}", warm.x);
        assert!(warm.iterations < cold.iterations, "big {big}: warm {} cold {}", warm.iterations, cold.iterations);
        warm_its.push(warm.iterations);
    }
    assert!(warm_its[1] <= warm_its[0], "{warm_its:?}");
}

#[test]
fn warm_start_checks_its_point_and_falls_back_to_cold() {
    let k = 3;
    let mm = [2.0, -1.0, 0.0, -1.0, 2.0, -1.0, 0.0, -1.0, 2.0];
    let (a, b) = max_eig_data(k, &mm);
    let (p, data) = csc(6, 1, &a);
    let mut s = ConicSolver::new(p, &[ConeSpec::Psd(k)]).unwrap();
    let st = Settings::default();
    let good = s.solve(&[1.0], &data, &b, &st).unwrap().snapshot.unwrap();
    // wrong lengths and non-finite values are errors naming the argument
    let mut short = good.clone();
    short.s.pop();
    assert!(s.solve_from(&[1.0], &data, &b, &st, &short).unwrap_err().to_string().contains("start.s"));
    let mut nan = good.clone();
    nan.z[2] = f64::NAN;
    assert!(s.solve_from(&[1.0], &data, &b, &st, &nan).unwrap_err().to_string().contains("start.z"));
    let mut inf_tau = good.clone();
    inf_tau.tau = f64::INFINITY;
    assert!(s.solve_from(&[1.0], &data, &b, &st, &inf_tau).unwrap_err().to_string().contains("start.tau"));
    // a point far outside the cone (and τ ≤ 0) is not used: the cold start, said so
    let mut outside = good.clone();
    outside.s.iter_mut().for_each(|v| *v = -100.0);
    let mut neg_tau = good;
    neg_tau.tau = -1.0;
    for bad in [outside, neg_tau] {
        let sol = s.solve_from(&[1.0], &data, &b, &st, &bad).unwrap();
        assert_eq!(sol.status, Status::Optimal);
        assert!(!sol.warm);
        assert!((sol.x[0] - (2.0 + std::f64::consts::SQRT_2)).abs() < 1e-7);
    }
}

#[test]
fn snapshot_for_an_optimum_or_a_time_out_only() {
    // infeasible: x ≥ 1 and x ≤ 0 → no snapshot
    let (p, data) = csc(2, 1, &[-1.0, 1.0]);
    let mut s = ConicSolver::new(p, &[ConeSpec::Nonneg(2)]).unwrap();
    let sol = s.solve(&[1.0], &data, &[-1.0, 0.0], &Settings::default()).unwrap();
    assert_eq!(sol.status, Status::PrimalInfeasible);
    assert!(sol.snapshot.is_none());
    // a time limit reached: the last iterate, scaled to τ = 1, to go on from
    let (a, b) = max_eig_data(3, &[2.0, -1.0, 0.0, -1.0, 2.0, -1.0, 0.0, -1.0, 2.0]);
    let (p, data) = csc(6, 1, &a);
    let mut s = ConicSolver::new(p, &[ConeSpec::Psd(3)]).unwrap();
    let st = Settings { time_limit: 1e-12, ..Settings::default() };
    let cut = s.solve(&[1.0], &data, &b, &st).unwrap();
    assert_eq!(cut.status, Status::MaxTime);
    let snap = cut.snapshot.expect("a time-out keeps its last iterate");
    assert_eq!(snap.tau, 1.0);
    let on = s.solve_from(&[1.0], &data, &b, &Settings::default(), &snap).unwrap();
    assert_eq!(on.status, Status::Optimal);
    assert!(on.warm && (on.x[0] - (2.0 + std::f64::consts::SQRT_2)).abs() < 1e-7);
}

#[test]
fn projected_certificate_recovers_a_perturbed_farkas_vector() {
    use super::cones::{Cone, NonnegCone};
    use super::kkt::Data;
    use super::projection::Projector;
    // x ≥ 1, x ≤ 0, and a free row 0·x ≤ 5: y = (1, 1, 0) certifies (Aᵀy = 0, bᵀy = −1)
    let (p, a) = csc(3, 1, &[-1.0, 1.0, 0.5]);
    let b = [-1.0, 0.0, 5.0];
    let d = Data { pattern: &p, a: &a, q: &[1.0], b: &b };
    let mut cones = vec![Cone::Nonneg(NonnegCone::new(0, 3, &p))];
    let mut pr = Projector::new(1, 3);
    // the certificate plus a multiple of A's column (what the projection removes): recovered
    let z = [1.0 - 0.3, 1.0 + 0.3, 0.15];
    assert!(pr.certificate(&d, &mut cones, &z, 1e-12, 1e-12));
    let ay: f64 = -pr.y[0] + pr.y[1] + 0.5 * pr.y[2];
    assert!(ay.abs() < 1e-14 && (pr.y.iter().zip(&b).map(|(y, b)| y * b).sum::<f64>() + 1.0).abs() < 1e-14);
    assert!(pr.y.iter().all(|&v| v >= -1e-14));
    // a point whose projection leaves the cone, or has bᵀy ≥ 0: no certificate
    assert!(!pr.certificate(&d, &mut cones, &[1.0, 1.0, -3.0], 1e-12, 1e-12));
    assert!(!pr.certificate(&d, &mut cones, &[0.0, 0.0, 1.0], 1e-12, 1e-12));
    assert!(!pr.certificate(&d, &mut cones, &[f64::NAN, 1.0, 0.0], 1e-12, 1e-12));
}

// ---------------------------------------------------------------------------------------------
// the end game (issue 15): reduced accuracy, stalls, scaled copies, certificate checks

fn solve_with(m: usize, n: usize, a: &[f64], q: &[f64], b: &[f64], cones: &[ConeSpec], st: &Settings) -> Solution {
    let (p, data) = csc(m, n, a);
    let mut s = ConicSolver::new(p, cones).unwrap();
    s.solve(q, &data, b, st).unwrap()
}

/// `lp_known_optimum`'s data: min −x1 − x2 s.t. x1 + 2x2 ≤ 4, 3x1 + x2 ≤ 6, x ≥ 0 (−14/5).
const LP_A: [f64; 8] = [1.0, 2.0, 3.0, 1.0, -1.0, 0.0, 0.0, -1.0];
const LP_B: [f64; 4] = [4.0, 6.0, 0.0, 0.0];

#[test]
fn unreachable_tolerances_end_almost_optimal_at_the_best_iterate() {
    // no_strict_interior's problem ([[1, x], [x, 0]] ⪰ 0, min −x → 0) with tolerances no iterate
    // meets (its gap falls like √μ and never reaches 0): the method runs until it cannot go on
    // (here max_iter) and returns the best iterate, which meets the reduced tolerances
    let r2 = std::f64::consts::SQRT_2;
    let st = Settings { tol_gap_abs: 1e-300, tol_gap_rel: 1e-300, tol_feas: 1e-300, max_iter: 60, ..Default::default() };
    let sol = solve_with(3, 1, &[0.0, -r2, 0.0], &[-1.0], &[1.0, 0.0, 0.0], &[ConeSpec::Psd(2)], &st);
    assert_eq!(sol.status, Status::AlmostOptimal, "{sol:?}");
    assert!(!sol.reason.is_empty());
    assert!(sol.x[0].abs() < 1e-6, "{}", sol.x[0]);
    assert!(sol.snapshot.is_some(), "an almost optimal point warm-starts the next problem");
    // the same with a limit too low for the reduced tolerances: max_iter, as before
    let st = Settings { max_iter: 1, ..st };
    let sol = solve_with(3, 1, &[0.0, -r2, 0.0], &[-1.0], &[1.0, 0.0, 0.0], &[ConeSpec::Psd(2)], &st);
    assert_eq!(sol.status, Status::MaxIterations, "{sol:?}");
}

#[test]
fn max_iter_with_the_reduced_tolerances_met_is_almost_optimal() {
    let sol0 = solve(4, 2, &LP_A, &[-1.0, -1.0], &LP_B, &[ConeSpec::Nonneg(4)]);
    assert_eq!(sol0.status, Status::Optimal);
    let mut found = false;
    for it in 1..sol0.iterations {
        let st = Settings { max_iter: it, ..Default::default() };
        let sol = solve_with(4, 2, &LP_A, &[-1.0, -1.0], &LP_B, &[ConeSpec::Nonneg(4)], &st);
        match sol.status {
            Status::AlmostOptimal => {
                found = true;
                assert!(sol.gap_abs <= 5e-5 || sol.gap_rel <= 5e-5, "{sol:?}");
                assert!(sol.res_primal <= 1e-4 && sol.res_dual <= 1e-4, "{sol:?}");
            }
            Status::MaxIterations => assert!(!found, "a later limit cannot be worse: {it}"),
            s => panic!("{s:?} at max_iter {it}"),
        }
    }
    assert!(found, "some iteration limit below {} meets the reduced tolerances", sol0.iterations);
}

#[test]
fn scaled_feasible_lp_is_never_called_infeasible() {
    // min 1ᵀx  s.t.  x ≥ 0, x1 + x2 ≥ t : optimal value t, for t from 1e-10 to 1e100
    for e in [-10i32, -5, 0, 5, 10, 20, 50, 100] {
        let t = 10f64.powi(e);
        let a = [-1.0, 0.0, 0.0, -1.0, -1.0, -1.0];
        let sol = solve(3, 2, &a, &[1.0, 1.0], &[0.0, 0.0, -t], &[ConeSpec::Nonneg(3)]);
        assert!(
            !matches!(
                sol.status,
                Status::PrimalInfeasible | Status::DualInfeasible | Status::AlmostPrimalInfeasible | Status::AlmostDualInfeasible
            ),
            "t = 1e{e}: {:?}",
            sol.status
        );
        if e.abs() <= 10 {
            assert_eq!(sol.status, Status::Optimal, "t = 1e{e}");
            assert!((sol.pobj - t).abs() <= 1e-7 * t + 1e-8, "t = 1e{e}: {} vs {t}", sol.pobj);
        }
    }
}

#[test]
fn huge_costs_are_not_unbounded() {
    // min c (x1 + x2) s.t. x ≥ 0: optimum 0 at x = 0 for every c > 0
    for e in [-10i32, 0, 10, 50, 100] {
        let c = 10f64.powi(e);
        let sol = solve(2, 2, &[-1.0, 0.0, 0.0, -1.0], &[c, c], &[0.0, 0.0], &[ConeSpec::Nonneg(2)]);
        assert_eq!(sol.status, Status::Optimal, "c = 1e{e}: {sol:?}");
        assert!(sol.x.iter().all(|v| v.abs() <= 1e-6), "c = 1e{e}: {:?}", sol.x);
    }
}

#[test]
fn column_scaled_copies_give_the_same_answer() {
    // the LP with x1 measured in another unit (column 1 of A and q1 times f): x1 / f, same value
    let base = solve(4, 2, &LP_A, &[-1.0, -1.0], &LP_B, &[ConeSpec::Nonneg(4)]);
    for f in [1e-10, 1e-4, 1e4, 1e10] {
        let mut a = LP_A;
        for i in 0..4 {
            a[i * 2] *= f;
        }
        let sol = solve(4, 2, &a, &[-f, -1.0], &LP_B, &[ConeSpec::Nonneg(4)]);
        assert_eq!(sol.status, Status::Optimal, "f = {f}");
        // to 1e-6 relative: the residuals are normalised by ‖x‖∞ (1.6e10 at f = 1e-10)
        assert!((sol.pobj - base.pobj).abs() < 1e-6 * base.pobj.abs(), "f = {f}: {}", sol.pobj);
        assert!((sol.x[0] * f - base.x[0]).abs() < 1e-5 && (sol.x[1] - base.x[1]).abs() < 1e-5, "f = {f}");
    }
}

#[test]
fn scaled_infeasible_problems_stay_certified_in_the_given_units() {
    // x ≥ 1 and x ≤ 0, with b scaled by 10^e: still infeasible, the certificate holds as returned
    for e in [-10i32, 0, 10, 100] {
        let t = 10f64.powi(e);
        let b = [-t, 0.0];
        let sol = solve(2, 1, &[-1.0, 1.0], &[1.0], &b, &[ConeSpec::Nonneg(2)]);
        assert_eq!(sol.status, Status::PrimalInfeasible, "1e{e}: {sol:?}");
        let bz = b[0] * sol.z[0] + b[1] * sol.z[1];
        assert!((bz + 1.0).abs() < 1e-9, "1e{e}: bᵀz = {bz}");
        let atz = -sol.z[0] + sol.z[1];
        assert!(atz.abs() <= 1e-8, "1e{e}: Aᵀz = {atz}");
        assert!(sol.z.iter().all(|&v| v >= 0.0));
    }
}

#[test]
fn without_equilibration_the_data_are_used_as_given() {
    let st = Settings { equilibrate_enable: false, ..Default::default() };
    let sol = solve_with(4, 2, &LP_A, &[-1.0, -1.0], &LP_B, &[ConeSpec::Nonneg(4)], &st);
    assert_eq!(sol.status, Status::Optimal);
    assert!((sol.pobj + 2.8).abs() < 1e-7);
}

#[test]
fn kkt_escalation_levels_give_the_same_direction() {
    use super::cones::{Cone, NonnegCone, PsdCone};
    use super::kkt::{Data, Kkt};
    // the SDP of sdp_two_variables_and_mixed_cones at the identity scaling
    let r2 = std::f64::consts::SQRT_2;
    let (p, data) = csc(4, 2, &[1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0]);
    let mut cones = vec![Cone::Nonneg(NonnegCone::new(0, 1, &p)), Cone::Psd(Box::new(PsdCone::new(1, 2, &p)))];
    for c in cones.iter_mut() {
        c.identity_scaling();
    }
    let (q, b) = ([1.0, 1.0], [10.0, 0.0, r2, 0.0]);
    let d = Data { pattern: &p, a: &data, q: &q, b: &b };
    let st = Settings::default();
    let mut kkt = Kkt::new(2, 4);
    let mut phase = [0.0; 5];
    let (rx, rz) = ([0.3, -0.7], [1.0, -2.0, 0.5, 0.25]);
    let mut dirs = vec![];
    assert!(kkt.factor(&d, &mut cones, &st, &mut phase));
    for level in 0..3 {
        assert_eq!(kkt.level(), level);
        kkt.prepare(&d, &mut cones);
        let (mut dx, mut v) = (vec![0.0; 2], vec![0.0; 4]);
        let dtau = kkt.solve(&d, &mut cones, &st, (&rx, &rz, 0.1, 1.0), &mut dx, &mut v);
        assert!(kkt.last_solve_accurate(), "level {level}: {}", kkt.last_relative_residual());
        dirs.push((dx, v, dtau));
        assert_eq!(kkt.escalate(&st, &mut phase), level < 2, "level {level}");
    }
    for (dx, v, dtau) in &dirs[1..] {
        assert!((dtau - dirs[0].2).abs() < 1e-12);
        for (a, b) in dx.iter().chain(v).zip(dirs[0].0.iter().chain(&dirs[0].1)) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }
    // a new factorisation starts at level 0 again
    assert!(kkt.factor(&d, &mut cones, &st, &mut phase));
    assert_eq!(kkt.level(), 0);
}
