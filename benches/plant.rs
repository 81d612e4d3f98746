//! Criterion benchmarks of the plant core: one RK4 step, one 10 ms sample (10 substeps), one
//! 150-sample closed-loop run, a batch of 1,000 runs, and the 8×8 / 10×10 matrix exponentials.
//! After criterion's report, ratios against baselines run in the same process: a plain RK4 step
//! (dynamic matrices, libm trig, LU solve) and nalgebra's own `Matrix::exp`.

use criterion::{criterion_group, Criterion, Throughput};
use nalgebra::DMatrix;
use std::hint::black_box;
use std::time::Instant;

use fjms::batch::{self, Cases, Policy};
use fjms::discretize;
use fjms::integrate::Rk4;
use fjms::types::{Gain, Input, InputMatrix, State, Stiffness, NU, NX};
use fjms::{Params, Plant};

fn link_rate_bw() -> InputMatrix {
    let mut bw = InputMatrix::zeros();
    bw[(0, 0)] = 1.0;
    bw[(2, 1)] = 1.0;
    bw
}

/// A stabilising gain of the linearisation (designed offline with a discrete LQR in Python;
/// the bench only needs a gain that keeps the run bounded).
fn gain() -> Gain {
    Gain::from_row_slice(&[
        -3479.9, -771.47, -1046.3, -239.72, 2279.1, -18.84, 318.37, -38.73, //
        -337.42, -93.404, -760.29, -159.33, 151.89, -2.47, 519.19, -7.32,
    ])
}

fn fjms_a(p: &Params) -> DMatrix<f64> {
    let plant = Plant::new(p).unwrap();
    let k = Stiffness::new(p.k1, p.k2);
    let mut a = DMatrix::zeros(NX, NX);
    for j in 0..NX {
        let mut e = State::zeros();
        e[j] = 1e-6;
        let col = (plant.rhs(&e, &Input::zeros(), &k, &State::zeros())
            - plant.rhs(&(-e), &Input::zeros(), &k, &State::zeros()))
            / 2e-6;
        a.set_column(j, &nalgebra::DVector::from_column_slice(col.as_slice()));
    }
    a
}

fn benches(c: &mut Criterion) {
    let p = Params::default();
    let plant = Plant::new(&p).unwrap();
    let x = State::from_column_slice(&[0.02, -0.1, -0.03, 0.2, 0.01, 0.3, -0.02, -0.25]);
    let u = Input::new(20.0, -10.0);
    let k = Stiffness::new(800.0, 1200.0);
    let d = link_rate_bw() * Input::new(0.3, -0.2);

    c.bench_function("rk4_step (one substep, h = 1 ms)", |b| {
        b.iter(|| Rk4::step(&plant, black_box(&x), black_box(&u), &k, &d, 1e-3))
    });
    let rk4 = Rk4::new(0.01, 10).unwrap();
    c.bench_function("sample (Ts = 10 ms, 10 substeps)", |b| {
        b.iter(|| rk4.sample_unchecked(&plant, black_box(&x), black_box(&u), &k, &d))
    });

    let steps = 150;
    let make = |n: usize| {
        let x0: Vec<f64> = (0..n * NX).map(|i| if i % NX == 0 { 0.01 } else { 0.0 }).collect();
        let w: Vec<f64> = (0..n * steps * NU).map(|i| 0.5 * ((i / NU) as f64 * std::f64::consts::PI / 10.0).sin()).collect();
        let kk = vec![1000.0; n * steps * NU];
        (x0, w, kk)
    };
    let bw = link_rate_bw();
    let policy = Policy::FixedGain(gain());
    let (x0, w, kk) = make(1);
    let one = Cases { n_cases: 1, n_steps: steps, x0: &x0, w: &w, k: &kk };
    c.bench_function("closed loop, 150 samples, 1 case", |b| {
        b.iter(|| batch::run(&plant, &rk4, &bw, black_box(&one), &policy, Some(1)).unwrap())
    });
    let (x0, w, kk) = make(1000);
    let many = Cases { n_cases: 1000, n_steps: steps, x0: &x0, w: &w, k: &kk };
    let mut group = c.benchmark_group("batch of 1000 closed-loop runs");
    group.sample_size(10).throughput(Throughput::Elements(1000));
    for threads in [1usize, 2] {
        group.bench_function(format!("threads = {threads}"), |b| {
            b.iter(|| batch::run(&plant, &rk4, &bw, black_box(&many), &policy, Some(threads)).unwrap())
        });
    }
    group.finish();

    let a = fjms_a(&p) * 0.01;
    c.bench_function("expm 8x8 (fjms)", |b| b.iter(|| discretize::expm(black_box(&a)).unwrap()));
    c.bench_function("expm 8x8 (baseline: nalgebra Matrix::exp)", |b| b.iter(|| black_box(&a).clone().exp()));
    let mut bm = DMatrix::zeros(NX, 2);
    bm[(5, 0)] = 1.0 / p.J1;
    bm[(7, 1)] = 1.0 / p.J2;
    let a_c = fjms_a(&p);
    c.bench_function("zoh 8x8 + 2 inputs", |b| b.iter(|| discretize::zoh(black_box(&a_c), &bm, 0.01).unwrap()));
}

/// A deliberately plain right-hand side (dynamic matrices, libm trig, LU solve for M(q)): the
/// in-process baseline the ratios below are measured against.
fn plain_rhs(p: &Params, x: &[f64], u: &[f64], k: &[f64], d: &[f64]) -> Vec<f64> {
    let [a1, a2, a3, a4, a5] = p.alphas();
    let (q1, dq1, q2, dq2) = (x[0], x[1], x[2], x[3]);
    let m = DMatrix::from_row_slice(2, 2, &[a1 + a2 + 2.0 * a3 * q2.cos(), a2 + a3 * q2.cos(), a2 + a3 * q2.cos(), a2]);
    let c = DMatrix::from_row_slice(2, 2, &[-dq2 * a3 * q2.sin(), -(dq1 + dq2) * a3 * q2.sin(), dq1 * a3 * q2.sin(), 0.0]);
    let g = nalgebra::DVector::from_vec(vec![-a4 * q1.sin() - a5 * (q1 + q2).sin(), -a5 * (q1 + q2).sin()]);
    let spring = nalgebra::DVector::from_vec(vec![k[0] * (x[4] - q1), k[1] * (x[6] - q2)]);
    let qd = nalgebra::DVector::from_vec(vec![dq1, dq2]);
    let qdd = m.lu().solve(&(&spring - c * qd - g)).unwrap();
    vec![
        dq1 + d[0],
        qdd[0] + d[1],
        dq2 + d[2],
        qdd[1] + d[3],
        x[5] + d[4],
        (u[0] - spring[0]) / p.J1 + d[5],
        x[7] + d[6],
        (u[1] - spring[1]) / p.J2 + d[7],
    ]
}

fn plain_rk4_step(p: &Params, x: &[f64], u: &[f64], k: &[f64], d: &[f64], h: f64) -> Vec<f64> {
    let add = |a: &[f64], b: &[f64], s: f64| a.iter().zip(b).map(|(a, b)| a + s * b).collect::<Vec<_>>();
    let k1 = plain_rhs(p, x, u, k, d);
    let k2 = plain_rhs(p, &add(x, &k1, 0.5 * h), u, k, d);
    let k3 = plain_rhs(p, &add(x, &k2, 0.5 * h), u, k, d);
    let k4 = plain_rhs(p, &add(x, &k3, h), u, k, d);
    (0..8).map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])).collect()
}

fn per_call_ns(n: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..n / 10 {
        f();
    }
    let t = Instant::now();
    for _ in 0..n {
        f();
    }
    t.elapsed().as_secs_f64() * 1e9 / n as f64
}

/// Ratios against baselines run in this process (printed after criterion's report).
fn ratios() {
    let p = Params::default();
    let plant = Plant::new(&p).unwrap();
    let x = State::from_column_slice(&[0.02, -0.1, -0.03, 0.2, 0.01, 0.3, -0.02, -0.25]);
    let u = Input::new(20.0, -10.0);
    let k = Stiffness::new(800.0, 1200.0);
    let d = link_rate_bw() * Input::new(0.3, -0.2);
    let fast = per_call_ns(2_000_000, || {
        black_box(Rk4::step(&plant, black_box(&x), &u, &k, &d, 1e-3));
    });
    let plain = per_call_ns(200_000, || {
        black_box(plain_rk4_step(&p, black_box(x.as_slice()), u.as_slice(), k.as_slice(), d.as_slice(), 1e-3));
    });
    let a = fjms_a(&p) * 0.01;
    let ours = per_call_ns(100_000, || {
        black_box(discretize::expm(black_box(&a)).unwrap());
    });
    let theirs = per_call_ns(100_000, || {
        black_box(black_box(&a).clone().exp());
    });
    println!("\nratios (same process):");
    println!("  RK4 step      fjms {fast:8.1} ns   plain DMatrix/libm/LU baseline {plain:8.1} ns   speed-up {:.1}x  (stretch target <= 150 ns)", plain / fast);
    println!("  expm 8x8      fjms {ours:8.1} ns   nalgebra Matrix::exp           {theirs:8.1} ns   speed-up {:.2}x  (target <= 5000 ns)", theirs / ours);
}

criterion_group!(plant_benches, benches);

fn main() {
    plant_benches();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
