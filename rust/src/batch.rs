//! Batched trajectories: many independent cases in parallel (rayon), open loop or under a fixed
//! state-feedback gain `u(k) = K x(k)`.
//!
//! Inputs and outputs are flat row-major buffers so the Python bindings can hand numpy memory
//! over without reshaping: `x0` is `(B, 8)`, the sequences `(B, S, 2)`, the states `(B, S+1, 8)`
//! and the inputs `(B, S, 2)`.

use rayon::prelude::*;

use crate::error::{check_finite, FjmsError, Result};
use crate::integrate::Rk4;
use crate::plant::Plant;
use crate::types::{Gain, Input, InputMatrix, State, Stiffness, NU, NX};

/// Largest accepted thread count.
pub const MAX_THREADS: usize = 256;

/// How the input of each sample is chosen.
#[derive(Debug, Clone, Copy)]
pub enum Policy<'a> {
    /// Prescribed inputs, flat `(B, S, 2)`.
    OpenLoop(&'a [f64]),
    /// `u(k) = K x(k)` with one gain for every case.
    FixedGain(Gain),
}

/// The cases of a batch, flat row-major buffers.
#[derive(Debug, Clone, Copy)]
pub struct Cases<'a> {
    /// Number of cases `B`.
    pub n_cases: usize,
    /// Number of samples `S`.
    pub n_steps: usize,
    /// Initial states, `(B, 8)`.
    pub x0: &'a [f64],
    /// Disturbance sequences `ω`, `(B, S, 2)`.
    pub w: &'a [f64],
    /// Real stiffness sequences `k`, `(B, S, 2)` [N·m/rad].
    pub k: &'a [f64],
}

/// Result of a batch.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// States `(B, S+1, 8)`; NaN from `diverged_at` on.
    pub states: Vec<f64>,
    /// Applied inputs `(B, S, 2)`; NaN from `diverged_at` on.
    pub inputs: Vec<f64>,
    /// Per case: index `j` of the first non-finite state (`states[j..]` NaN), or −1.
    pub diverged_at: Vec<i64>,
}

fn check_len(name: &str, buf: &[f64], expected: usize, shape: &str) -> Result<()> {
    if buf.len() == expected {
        Ok(())
    } else {
        Err(FjmsError::shape(name, shape, format!("{} elements", buf.len())))
    }
}

impl Cases<'_> {
    /// Checks lengths, finiteness and `k > 0` of every entry.
    pub fn validate(&self, policy: &Policy<'_>) -> Result<()> {
        let (b, s) = (self.n_cases, self.n_steps);
        check_len("x0", self.x0, b * NX, &format!("({b}, {NX})"))?;
        check_len("w_seq", self.w, b * s * NU, &format!("({b}, {s}, {NU})"))?;
        check_len("k_seq", self.k, b * s * NU, &format!("({b}, {s}, {NU})"))?;
        check_finite("x0", self.x0)?;
        check_finite("w_seq", self.w)?;
        if let Some(i) = self.k.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(FjmsError::param(format!("k_seq[flat index {i}]"), "finite and > 0", self.k[i]));
        }
        match policy {
            Policy::OpenLoop(u) => {
                check_len("u_seq", u, b * s * NU, &format!("({b}, {s}, {NU})"))?;
                check_finite("u_seq", u)
            }
            Policy::FixedGain(gain) => check_finite("K", gain.as_slice()),
        }
    }
}

/// Runs one case into its output chunks; returns `diverged_at`.
#[allow(clippy::too_many_arguments)]
fn run_case(
    plant: &Plant,
    rk4: &Rk4,
    bw: &InputMatrix,
    policy: &Policy<'_>,
    case: usize,
    cases: &Cases<'_>,
    states: &mut [f64],
    inputs: &mut [f64],
) -> i64 {
    let s_len = cases.n_steps;
    let mut x = State::from_column_slice(&cases.x0[case * NX..(case + 1) * NX]);
    states[..NX].copy_from_slice(x.as_slice());
    let seq = |buf: &[f64], s: usize| {
        let o = (case * s_len + s) * NU;
        Input::new(buf[o], buf[o + 1])
    };
    for s in 0..s_len {
        let u = match policy {
            Policy::OpenLoop(useq) => seq(useq, s),
            Policy::FixedGain(gain) => gain * x,
        };
        inputs[s * NU..(s + 1) * NU].copy_from_slice(u.as_slice());
        let next = if u.iter().all(|v| v.is_finite()) {
            let w = seq(cases.w, s);
            let k: Stiffness = seq(cases.k, s);
            rk4.sample_unchecked(plant, &x, &u, &k, &(bw * w))
        } else {
            State::repeat(f64::NAN)
        };
        if !next.iter().all(|v| v.is_finite()) {
            // Diverged: the plant never sees a non-finite value; later entries are NaN.
            states[(s + 1) * NX..].fill(f64::NAN);
            inputs[(s + 1) * NU..].fill(f64::NAN);
            return (s + 1) as i64;
        }
        x = next;
        states[(s + 1) * NX..(s + 2) * NX].copy_from_slice(x.as_slice());
    }
    -1
}

/// Runs every case of the batch, in parallel on `threads` threads (`None`: rayon's global pool,
/// all cores). The result is independent of the thread count, bit for bit.
///
/// # Errors
/// Wrong buffer lengths ([`FjmsError::Shape`]); non-finite entries, `k <= 0`, or a thread count
/// outside `1..=MAX_THREADS` ([`FjmsError::Parameter`]).
pub fn run(
    plant: &Plant,
    rk4: &Rk4,
    bw: &InputMatrix,
    cases: &Cases<'_>,
    policy: &Policy<'_>,
    threads: Option<usize>,
) -> Result<Batch> {
    cases.validate(policy)?;
    check_finite("Bw", bw.as_slice())?;
    let (b, s) = (cases.n_cases, cases.n_steps);
    let mut out = Batch { states: vec![0.0; b * (s + 1) * NX], inputs: vec![0.0; b * s * NU], diverged_at: vec![-1; b] };
    if b == 0 {
        return Ok(out);
    }
    if s == 0 {
        out.states.copy_from_slice(cases.x0);
        return Ok(out);
    }
    let work = |out: &mut Batch| {
        let Batch { states, inputs, diverged_at } = out;
        states
            .par_chunks_mut((s + 1) * NX)
            .zip(inputs.par_chunks_mut(s * NU))
            .zip(diverged_at.par_iter_mut())
            .enumerate()
            .for_each(|(case, ((st, inp), div))| {
                *div = run_case(plant, rk4, bw, policy, case, cases, st, inp);
            });
    };
    match threads {
        None => work(&mut out),
        // One thread: run on the caller's thread (building a pool costs ~100 µs per call).
        Some(1) => {
            let Batch { states, inputs, diverged_at } = &mut out;
            for (case, ((st, inp), div)) in states
                .chunks_mut((s + 1) * NX)
                .zip(inputs.chunks_mut(s * NU))
                .zip(diverged_at.iter_mut())
                .enumerate()
            {
                *div = run_case(plant, rk4, bw, policy, case, cases, st, inp);
            }
        }
        Some(n) if (1..=MAX_THREADS).contains(&n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| FjmsError::param("threads", format!("a thread count the OS grants ({e})"), n as f64))?;
            pool.install(|| work(&mut out));
        }
        Some(n) => return Err(FjmsError::param("threads", format!(">= 1 and <= {MAX_THREADS}"), n as f64)),
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    fn setup(b: usize, s: usize) -> (Plant, Rk4, InputMatrix, Vec<f64>, Vec<f64>, Vec<f64>) {
        let plant = Plant::new(&Params::default()).unwrap();
        let rk4 = Rk4::new(0.01, 10).unwrap();
        let mut bw = InputMatrix::zeros();
        bw[(0, 0)] = 1.0;
        bw[(2, 1)] = 1.0;
        let x0: Vec<f64> = (0..b * NX).map(|i| 1e-3 * ((i % 7) as f64 - 3.0)).collect();
        let w: Vec<f64> = (0..b * s * NU).map(|i| 0.1 * ((i as f64) * 0.37).sin()).collect();
        let k = vec![1000.0; b * s * NU];
        (plant, rk4, bw, x0, w, k)
    }

    #[test]
    fn parallel_equals_serial_bit_for_bit() {
        let (b, s) = (7, 25);
        let (plant, rk4, bw, x0, w, k) = setup(b, s);
        let cases = Cases { n_cases: b, n_steps: s, x0: &x0, w: &w, k: &k };
        let mut gain = Gain::zeros();
        gain[(0, 0)] = -300.0;
        gain[(1, 2)] = -150.0;
        let p = Policy::FixedGain(gain);
        let one = run(&plant, &rk4, &bw, &cases, &p, Some(1)).unwrap();
        let two = run(&plant, &rk4, &bw, &cases, &p, Some(2)).unwrap();
        let global = run(&plant, &rk4, &bw, &cases, &p, None).unwrap();
        assert_eq!(one, two);
        assert_eq!(one, global);
        // Each case equals a single-case run.
        for c in 0..b {
            let single = Cases {
                n_cases: 1,
                n_steps: s,
                x0: &x0[c * NX..(c + 1) * NX],
                w: &w[c * s * NU..(c + 1) * s * NU],
                k: &k[c * s * NU..(c + 1) * s * NU],
            };
            let r = run(&plant, &rk4, &bw, &single, &p, Some(1)).unwrap();
            assert_eq!(r.states[..], one.states[c * (s + 1) * NX..(c + 1) * (s + 1) * NX]);
        }
    }

    #[test]
    fn divergence_is_marked_per_case() {
        let (b, s) = (3, 40);
        let (plant, rk4, bw, mut x0, w, k) = setup(b, s);
        x0[NX + 1] = 1e200; // case 1 blows up
        let cases = Cases { n_cases: b, n_steps: s, x0: &x0, w: &w, k: &k };
        let u = vec![0.0; b * s * NU];
        let r = run(&plant, &rk4, &bw, &cases, &Policy::OpenLoop(&u), Some(2)).unwrap();
        assert_eq!(r.diverged_at[0], -1);
        assert_eq!(r.diverged_at[2], -1);
        let j = r.diverged_at[1];
        assert!(j >= 1, "{j}");
        let case1 = &r.states[(s + 1) * NX..2 * (s + 1) * NX];
        assert!(case1[j as usize * NX..].iter().all(|v| v.is_nan()));
        assert!(case1[..j as usize * NX].iter().all(|v| v.is_finite()));
    }

    #[test]
    fn zero_steps_and_zero_cases() {
        let (plant, rk4, bw, x0, w, k) = setup(2, 0);
        let cases = Cases { n_cases: 2, n_steps: 0, x0: &x0, w: &w, k: &k };
        let r = run(&plant, &rk4, &bw, &cases, &Policy::FixedGain(Gain::zeros()), Some(2)).unwrap();
        assert_eq!(r.states, x0);
        assert!(r.inputs.is_empty());
        let empty = Cases { n_cases: 0, n_steps: 5, x0: &[], w: &[], k: &[] };
        assert!(run(&plant, &rk4, &bw, &empty, &Policy::FixedGain(Gain::zeros()), None).unwrap().states.is_empty());
    }

    #[test]
    fn rejects_bad_cases() {
        let (plant, rk4, bw, x0, w, mut k) = setup(2, 3);
        let u = vec![0.0; 2 * 3 * NU];
        let short = Cases { n_cases: 2, n_steps: 3, x0: &x0[1..], w: &w, k: &k };
        assert!(matches!(run(&plant, &rk4, &bw, &short, &Policy::OpenLoop(&u), None), Err(FjmsError::Shape { .. })));
        k[4] = -1.0;
        let neg = Cases { n_cases: 2, n_steps: 3, x0: &x0, w: &w, k: &k };
        let e = run(&plant, &rk4, &bw, &neg, &Policy::OpenLoop(&u), None).unwrap_err().to_string();
        assert!(e.contains("k_seq"), "{e}");
        k[4] = 1.0;
        let ok = Cases { n_cases: 2, n_steps: 3, x0: &x0, w: &w, k: &k };
        assert!(run(&plant, &rk4, &bw, &ok, &Policy::OpenLoop(&u), Some(0)).is_err());
        assert!(run(&plant, &rk4, &bw, &ok, &Policy::OpenLoop(&u), Some(100_000)).is_err());
    }
}
