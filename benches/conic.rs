//! Criterion benchmarks of the interior-point solver (`fjms::conic`) on three committed per-step
//! problems of the paper scenario (`benches/data/conic_*.json`, written from `fjms.lmi`'s conic
//! data map): the k = 0 step, a step with σ > 0, and an infeasible σ = 0 step (certificate).
//! After criterion's report, ratios run in this process: each solve against the 10 ms sampling
//! period, and the kept work space against a solver built afresh per solve (minimum over
//! `FJMS_BENCH_REPS` repetitions, default 20).
//!
//! `FJMS_CONIC_ONLY=NAME` (one of the problem names, e.g. `step_k0`) skips criterion: it builds the
//! solver, solves NAME `FJMS_CONIC_SOLVES` times (default 1) and prints the iterations, so that
//! `valgrind --tool=callgrind` counts the instructions of whole solves (repeatable, unlike times
//! on a shared machine): the count of 1 solve minus that of 0 solves is one solve.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use serde_json::Value;

use fjms::conic::{ConeSpec, ConicSolver, CscPattern, Settings, Status};

struct Problem {
    name: String,
    pattern: CscPattern,
    cones: Vec<ConeSpec>,
    data: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    expected: Status,
}

fn floats(v: &Value, key: &str) -> Vec<f64> {
    v[key].as_array().unwrap_or_else(|| panic!("{key} missing")).iter().map(|x| x.as_f64().unwrap()).collect()
}

fn ints(v: &Value, key: &str) -> Vec<usize> {
    v[key].as_array().unwrap_or_else(|| panic!("{key} missing")).iter().map(|x| x.as_u64().unwrap() as usize).collect()
}

fn load(name: &str) -> Problem {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/data").join(format!("conic_{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let v: Value = serde_json::from_str(&text).unwrap();
    let (m, n) = (v["m"].as_u64().unwrap() as usize, v["n"].as_u64().unwrap() as usize);
    let cones = v["cones"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let size = c[1].as_u64().unwrap() as usize;
            if c[0] == "l" {
                ConeSpec::Nonneg(size)
            } else {
                ConeSpec::Psd(size)
            }
        })
        .collect();
    let expected = if v["expected"] == "optimal" { Status::Optimal } else { Status::PrimalInfeasible };
    Problem {
        name: name.to_string(),
        pattern: CscPattern::new(m, n, ints(&v, "indptr"), ints(&v, "indices")).unwrap(),
        cones,
        data: floats(&v, "data"),
        q: floats(&v, "q"),
        b: floats(&v, "b"),
        expected,
    }
}

const NAMES: [&str; 3] = ["step_k0", "step_sigma", "infeasible_sigma0"];

/// The `ipm` backend's settings (python/fjms/lmi/backends/ipm.py).
fn settings() -> Settings {
    Settings { tol_feas: 1e-10, tol_gap_rel: 1e-9, tol_gap_abs: 1e-11, ..Default::default() }
}

fn benches(c: &mut Criterion) {
    let st = settings();
    for name in NAMES {
        let p = load(name);
        let mut solver = ConicSolver::new(p.pattern.clone(), &p.cones).unwrap();
        let sol = solver.solve(&p.q, &p.data, &p.b, &st).unwrap();
        assert_eq!(sol.status, p.expected, "{}: {:?}", p.name, sol.status);
        c.bench_function(&format!("conic solve {name} ({} it.)", sol.iterations), |bch| {
            bch.iter(|| solver.solve(black_box(&p.q), &p.data, &p.b, &st).unwrap())
        });
    }
}

fn ratios() {
    let st = settings();
    println!("\nratios (same process):");
    for name in NAMES {
        let p = load(name);
        let mut solver = ConicSolver::new(p.pattern.clone(), &p.cones).unwrap();
        // the minimum over repetitions: on a shared machine other work only ever adds time
        let reps: usize = std::env::var("FJMS_BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(20);
        let (mut kept, mut fresh) = (f64::INFINITY, f64::INFINITY);
        let mut sol = None;
        for _ in 0..reps.max(1) {
            let t = Instant::now();
            sol = Some(solver.solve(&p.q, &p.data, &p.b, &st).unwrap());
            kept = kept.min(t.elapsed().as_secs_f64());
            let t = Instant::now();
            let mut new = ConicSolver::new(p.pattern.clone(), &p.cones).unwrap();
            black_box(new.solve(&p.q, &p.data, &p.b, &st).unwrap());
            fresh = fresh.min(t.elapsed().as_secs_f64());
        }
        let sol = sol.unwrap();
        let ph: Vec<String> =
            sol.phase_time.iter().map(|s| format!("{:.3}", s * 1e3 / sol.iterations as f64)).collect();
        println!(
            "  {name:18} {:.2} ms = {:.2} of Ts = 10 ms, {} it., {:.3} ms/it. [Schur, Cholesky, scaling, solves, steps] = [{}] ms; fresh work space {:.2}x slower",
            kept * 1e3,
            kept / 0.01,
            sol.iterations,
            kept * 1e3 / sol.iterations as f64,
            ph.join(", "),
            fresh / kept
        );
    }
}

criterion_group!(conic_benches, benches);

/// `FJMS_CONIC_ONLY`: `FJMS_CONIC_SOLVES` solves of one problem, nothing else.
fn only(name: &str) {
    let st = settings();
    let p = load(name);
    let mut solver = ConicSolver::new(p.pattern.clone(), &p.cones).unwrap();
    let reps: usize = std::env::var("FJMS_CONIC_SOLVES").ok().and_then(|v| v.parse().ok()).unwrap_or(1);
    for _ in 0..reps {
        let sol = solver.solve(black_box(&p.q), &p.data, &p.b, &st).unwrap();
        assert_eq!(sol.status, p.expected, "{name}: {:?}", sol.status);
        println!("{name}: {} iterations, pobj {:.12e}", sol.iterations, sol.pobj);
    }
}

fn main() {
    if let Ok(name) = std::env::var("FJMS_CONIC_ONLY") {
        only(&name);
        return;
    }
    conic_benches();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
