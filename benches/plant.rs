//! Criterion benchmarks of the plant core: one RK4 step, one 10 ms sample (10 substeps), one
//! 150-sample closed-loop run, a batch of 1,000 runs, and the 8×8 / 10×10 matrix exponentials.
//! Baseline printed beside them: nalgebra's own `Matrix::exp` for the 8×8 exponential.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::DMatrix;
use std::hint::black_box;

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

criterion_group!(plant_benches, benches);
criterion_main!(plant_benches);
