//! Criterion benchmarks of the verification's spectral radius (`fjms::verify::eig`) on 8 × 8
//! closed loops like those of the paper scenario's Schur checks (a lightly damped rotation per
//! pair of states, coupled by a dense gain term; radius near 1): [`spectral_radius`] against
//! nalgebra's real Schur eigenvalues (the baseline), and one reused [`RadiusWork`] against a
//! fresh matrix per call. After criterion's report, the ratios run in this process (minimum over
//! `FJMS_BENCH_REPS` repetitions of 2000 calls, default 20); times are never asserted.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use nalgebra::linalg::Schur;
use nalgebra::DMatrix;

use fjms::verify::eig::{spectral_radius, RadiusWork};

/// `count` 8 × 8 test matrices: block rotations r (cos θ, −sin θ; sin θ, cos θ) with r ≈ 0.99,
/// plus a rank-2 term 0.05 b k (deterministic pseudo-random entries).
fn matrices(count: usize) -> Vec<DMatrix<f64>> {
    let mut seed = 2026u64;
    let mut rnd = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (0..count)
        .map(|_| {
            let mut a = DMatrix::zeros(8, 8);
            for b in 0..4 {
                let (r, th) = (0.99 - 0.01 * b as f64, 0.05 * (b + 1) as f64 + 0.01 * rnd());
                let i = 2 * b;
                a[(i, i)] = r * th.cos();
                a[(i, i + 1)] = -r * th.sin();
                a[(i + 1, i)] = r * th.sin();
                a[(i + 1, i + 1)] = r * th.cos();
            }
            let b = DMatrix::from_fn(8, 2, |_, _| rnd());
            let k = DMatrix::from_fn(2, 8, |_, _| rnd());
            a + b * k * 0.05
        })
        .collect()
}

fn nalgebra_radius(a: &DMatrix<f64>) -> f64 {
    Schur::try_new(a.clone(), f64::EPSILON, 8000)
        .map(|s| s.complex_eigenvalues().iter().fold(0.0_f64, |m, z| m.max(z.norm())))
        .unwrap_or(f64::INFINITY)
}

fn reused(work: &mut RadiusWork, a: &DMatrix<f64>) -> f64 {
    let h = work.matrix();
    for i in 0..8 {
        for j in 0..8 {
            h[i * 8 + j] = a[(i, j)];
        }
    }
    work.radius()
}

fn benches(c: &mut Criterion) {
    let ms = matrices(25);
    let mut g = c.benchmark_group("spectral_radius_8x8_x25");
    g.bench_function("RadiusWork (reused)", |b| {
        let mut w = RadiusWork::new(8);
        b.iter(|| ms.iter().map(|a| reused(&mut w, black_box(a))).fold(0.0, f64::max))
    });
    g.bench_function("spectral_radius", |b| b.iter(|| ms.iter().map(|a| spectral_radius(black_box(a).clone())).fold(0.0, f64::max)));
    g.bench_function("nalgebra Schur (baseline)", |b| b.iter(|| ms.iter().map(|a| nalgebra_radius(black_box(a))).fold(0.0, f64::max)));
    g.finish();
}

criterion_group!(verify_benches, benches);

/// Minimum over the repetitions of the time per matrix [µs] of `f` over `ms`.
fn per_matrix(ms: &[DMatrix<f64>], reps: usize, f: &mut dyn FnMut(&DMatrix<f64>) -> f64) -> f64 {
    let calls = 2000 / ms.len();
    (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..calls {
                for a in ms {
                    black_box(f(black_box(a)));
                }
            }
            t0.elapsed().as_secs_f64() * 1e6 / (calls * ms.len()) as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn ratios() {
    let reps: usize = std::env::var("FJMS_BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(20);
    let ms = matrices(25);
    let mut w = RadiusWork::new(8);
    let worst = ms.iter().map(|a| (reused(&mut w, a) - nalgebra_radius(a)).abs()).fold(0.0, f64::max);
    let ours = per_matrix(&ms, reps, &mut |a| reused(&mut w, a));
    let fresh = per_matrix(&ms, reps, &mut |a| spectral_radius(a.clone()));
    let base = per_matrix(&ms, reps, &mut nalgebra_radius);
    println!("spectral radius of 8 x 8 closed loops, min over {reps} repetitions, same process:");
    println!("  RadiusWork (reused) {ours:.2} us, spectral_radius (fresh) {fresh:.2} us, nalgebra Schur {base:.2} us");
    println!("  ratio to nalgebra: reused {:.2}, fresh {:.2}; largest |difference| of the radii {worst:.1e}", ours / base, fresh / base);
}

fn main() {
    verify_benches();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
