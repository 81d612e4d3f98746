"""Plant speed (issue 2): the Rust RK4 against a plain numpy RK4 and scipy's solve_ivp, and fixed-gain
closed-loop runs per second — all measured in this one process.

Rows:

* Rust ``fjms.plant.rk4_step`` — ns per RK4 step, two ways: one Python call per 10 ms sample
  (10 substeps, binding overhead included, the way a controller loop calls it) and amortised over a
  10,000-substep call (the in-Rust cost of a step);
* plain numpy RK4 of the same model (eq. 3-4), arrays built per call and ``np.linalg.solve`` for M(q)
  — the baseline;
* ``scipy.integrate.solve_ivp`` (RK45 at default tolerances, and DOP853 at rtol 1e-10) over one 10 ms
  sample with the numpy right-hand side — reported per sample and per right-hand-side evaluation;
* ``fjms.plant.simulate_fixed_gain`` — 150-sample runs (10 substeps) per second for threads = 1 and 2
  with a stabilising LQR gain (scipy DARE on a ZOH of the paper's A, eq. 11-12 with the fixes of docs/paper_errata.md).

Targets (issue 2): >= 500x the numpy RK4 per step; >= 5,000 runs/s on 2 threads.

Usage::

    python3 benches/plant_bench.py            # about 30 s
    python3 benches/plant_bench.py --quick    # about 5 s
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Callable

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

import fjms
from fjms.model import linearization
from fjms import plant

P = fjms.Params()
TS = 0.01
LINK_RATE = np.zeros((8, 2))
LINK_RATE[0, 0] = LINK_RATE[2, 1] = 1.0
KBAR = np.array([P.k1, P.k2])


# ----------------------------------------------------------------------------- numpy baseline
def f_numpy(x: np.ndarray, u: np.ndarray, w: np.ndarray, p: fjms.Params, k: np.ndarray, Bw: np.ndarray) -> np.ndarray:
    """Eq. (3)-(4) in plain numpy: M(q) q'' = k(theta - q) - C q' - G, J theta'' = tau - k(theta - q)."""
    a1 = p.m1 * p.Lc1**2 + p.m2 * p.L1**2 + p.I1
    a2 = p.m2 * p.Lc2**2 + p.I2
    a3 = p.m2 * p.L1 * p.Lc2
    a4 = (p.m1 * p.Lc1 + p.m2 * p.L1) * p.g
    a5 = p.m2 * p.g * p.Lc2
    q = x[[0, 2]]
    dq = x[[1, 3]]
    th = x[[4, 6]]
    dth = x[[5, 7]]
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array([[a1 + a2 + 2 * a3 * c2, a2 + a3 * c2], [a2 + a3 * c2, a2]])
    C = np.array([[-dq[1] * a3 * s2, -(dq[0] + dq[1]) * a3 * s2], [dq[0] * a3 * s2, 0.0]])
    G = np.array([-a4 * np.sin(q[0]) - a5 * np.sin(q[0] + q[1]), -a5 * np.sin(q[0] + q[1])])
    spring = k * (th - q)
    qdd = np.linalg.solve(M, spring - C @ dq - G)
    thdd = (u - spring) / np.array([p.J1, p.J2])
    xd = np.empty(8)
    xd[[0, 2]] = dq
    xd[[1, 3]] = qdd
    xd[[4, 6]] = dth
    xd[[5, 7]] = thdd
    return xd + Bw @ w


def rk4_numpy(x, u, w, p, k, Bw, ts: float, n: int) -> np.ndarray:
    h = ts / n
    for _ in range(n):
        s1 = f_numpy(x, u, w, p, k, Bw)
        s2 = f_numpy(x + 0.5 * h * s1, u, w, p, k, Bw)
        s3 = f_numpy(x + 0.5 * h * s2, u, w, p, k, Bw)
        s4 = f_numpy(x + h * s3, u, w, p, k, Bw)
        x = x + (h / 6.0) * (s1 + 2 * s2 + 2 * s3 + s4)
    return x


# ----------------------------------------------------------------------------- gain
def lqr_gain() -> np.ndarray:
    """A stabilising DLQR gain on the ZOH of the linearisation (eq. 10-12) at the nominal stiffness."""
    A, Bu = linearization(P)
    aug = np.zeros((10, 10))
    aug[:8, :8], aug[:8, 8:] = A * TS, Bu * TS
    E = scipy.linalg.expm(aug)
    Ad, Bd = E[:8, :8], E[:8, 8:]
    Q = np.diag([100.0, 1.0, 100.0, 1.0, 1.0, 0.1, 1.0, 0.1])
    R = np.diag([1e-3, 1e-3])
    X = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = -np.linalg.solve(R + Bd.T @ X @ Bd, Bd.T @ X @ Ad)
    rho = float(np.max(np.abs(np.linalg.eigvals(Ad + Bd @ K))))
    if rho >= 1.0:
        raise RuntimeError(f"LQR gain not stabilising (spectral radius {rho})")
    return K


# ----------------------------------------------------------------------------- timing
CPU_TIMES: dict[int, float] = {}


def best_time(fn: Callable[[], object], repeat: int, number: int) -> float:
    """Best over ``repeat`` rounds of the mean wall-clock time of ``number`` calls [s per call].

    The best round's process CPU time per call (all threads) is kept in ``CPU_TIMES[id(fn)]``:
    on a loaded machine it is the more faithful single-thread measure.
    """
    best = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(number):
            fn()
        wall, cpu = (time.perf_counter() - t0) / number, (time.process_time() - c0) / number
        if wall < best:
            best = wall
            CPU_TIMES[id(fn)] = cpu
    return best


def timed(fn: Callable[[], object], repeat: int, number: int) -> tuple[float, float]:
    """(wall, cpu) seconds per call of the best round."""
    wall = best_time(fn, repeat, number)
    return wall, CPU_TIMES[id(fn)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and a smaller batch")
    args = ap.parse_args()
    rep = 3 if args.quick else 7
    n_batch = 1000 if args.quick else 4000

    rng = np.random.default_rng(2023)
    x = np.zeros(8)
    x[[0, 2, 4, 6]] = rng.uniform(-0.03, 0.03, 4)
    x[[1, 3, 5, 7]] = rng.uniform(-0.3, 0.3, 4)
    u = rng.uniform(-50, 50, 2)
    w = rng.uniform(-0.6, 0.6, 2)
    k = KBAR * 1.2

    # correctness of the comparison: the three integrators agree on this sample
    x_rust = plant.rk4_step(x, u, w, params=P, k=k, Bw=LINK_RATE, Ts=TS, substeps=10)
    x_np = rk4_numpy(x, u, w, P, k, LINK_RATE, TS, 10)
    x_ivp = solve_ivp(lambda t, y: f_numpy(y, u, w, P, k, LINK_RATE), (0, TS), x, method="DOP853", rtol=1e-12,
                      atol=1e-14).y[:, -1]  # fmt: skip
    dev_np = float(np.max(np.abs(x_rust - x_np)))
    dev_ivp = float(np.max(np.abs(x_rust - x_ivp)))

    # Rust: one Python call per 10 ms sample (10 substeps) and amortised over 10,000 substeps
    n_long = 10_000
    rust_call = timed(lambda: plant.rk4_step(x, u, w, params=P, k=k, Bw=LINK_RATE, Ts=TS, substeps=10), rep, 2000)
    rust_long = timed(lambda: plant.rk4_step(x, u, w, params=P, k=k, Bw=LINK_RATE, Ts=TS, substeps=n_long), rep, 20)
    # numpy RK4 of the same model
    np_sample = timed(lambda: rk4_numpy(x, u, w, P, k, LINK_RATE, TS, 10), rep, 20)

    # solve_ivp over one sample
    nfev = {}

    def ivp(method: str, **tol: float) -> None:
        sol = solve_ivp(lambda t, y: f_numpy(y, u, w, P, k, LINK_RATE), (0, TS), x, method=method, **tol)
        nfev[method] = sol.nfev

    rk45 = timed(lambda: ivp("RK45"), rep, 5)
    dop = timed(lambda: ivp("DOP853", rtol=1e-10, atol=1e-12), rep, 5)

    # fixed-gain batched runs: 150 samples, 10 substeps, stabilising LQR gain, paper-like disturbance
    K = lqr_gain()
    S = 150
    x0 = np.zeros((n_batch, 8))
    x0[:, [0, 2]] = rng.uniform(-0.03, 0.03, (n_batch, 2))
    kk = np.arange(S)
    wave = (np.pi / 6) * np.sin(kk * np.pi / 10) * ((kk <= 20) | ((kk >= 60) & (kk <= 80)))
    w_seq = np.repeat(np.stack([wave, wave], axis=1)[None], n_batch, axis=0)
    k_seq = np.broadcast_to(KBAR * rng.uniform(0.8, 1.2, (n_batch, 1, 2)), (n_batch, S, 2)).copy()
    runs: dict[int, tuple[float, float]] = {}
    diverged: dict[int, int] = {}
    for threads in (1, 2):

        def go(th: int = threads) -> None:
            tr = plant.simulate_fixed_gain(
                K, x0, w_seq, k_seq, params=P, Bw=LINK_RATE, Ts=TS, substeps=10, threads=th
            )
            diverged[th] = int(np.sum(tr.diverged_at >= 0))

        wall, cpu = timed(go, max(2, rep // 2), 1)
        runs[threads] = (n_batch / wall, n_batch / cpu)
    kw = dict(params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    same = bool(
        np.array_equal(
            plant.simulate_fixed_gain(K, x0[:50], w_seq[:50], k_seq[:50], threads=1, **kw).states,
            plant.simulate_fixed_gain(K, x0[:50], w_seq[:50], k_seq[:50], threads=2, **kw).states,
        )
    )

    def per_step(t: tuple[float, float], steps: int) -> tuple[float, float]:
        return t[0] / steps * 1e9, t[1] / steps * 1e9

    ns_long, ns_call, ns_np = per_step(rust_long, n_long), per_step(rust_call, 10), per_step(np_sample, 10)
    ratio_step = (ns_np[0] / ns_long[0], ns_np[1] / ns_long[1])
    ratio_call = (ns_np[0] / ns_call[0], ns_np[1] / ns_call[1])
    np_runs = 1.0 / (ns_np[1] * 1e-9 * S * 10)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")

    print(f"fjms plant bench  (cores: {os.cpu_count()}, load avg {load:.1f}, batch {n_batch}, best of {rep})")
    print(f"agreement on one sample: |rust - numpy RK4| = {dev_np:.1e}, |rust - DOP853| = {dev_ivp:.1e}")
    print("wall = best-round wall clock; cpu = process CPU time of that round (robust on a loaded machine)")
    print()
    print(f"{'RK4 step (h = 1 ms)':42s} {'ns wall':>10s} {'ns cpu':>10s} {'numpy/this wall':>16s} {'cpu':>7s}")
    for name, ns, r in (
        ("  Rust, amortised (10,000 substeps/call)", ns_long, ratio_step),
        ("  Rust, one call per sample (10 substeps)", ns_call, ratio_call),
        ("  numpy RK4 (baseline)", ns_np, (1.0, 1.0)),
    ):
        print(f"{name:42s} {ns[0]:10.0f} {ns[1]:10.0f} {r[0]:15.0f}x {r[1]:6.0f}x")
    print()
    print(f"{'one 10 ms sample':42s} {'us wall':>10s} {'us cpu':>10s} {'f evals':>8s} {'cpu / Rust':>11s}")
    for name, t, nf in (
        ("  Rust rk4_step, 10 substeps", rust_call, 40),
        ("  numpy RK4, 10 substeps", np_sample, 40),
        ("  solve_ivp RK45 (default tol)", rk45, nfev["RK45"]),
        ("  solve_ivp DOP853 (rtol 1e-10)", dop, nfev["DOP853"]),
    ):
        print(f"{name:42s} {t[0] * 1e6:10.1f} {t[1] * 1e6:10.1f} {nf:8d} {t[1] / rust_call[1]:10.0f}x")
    print()
    print(f"{'fixed gain, 150 samples x 10 substeps':42s} {'runs/s wall':>12s} {'per cpu-s':>10s} {'diverged':>9s}")
    for th in (1, 2):
        print(f"{f'  simulate_fixed_gain threads={th}':42s} {runs[th][0]:12.0f} {runs[th][1]:10.0f} {diverged[th]:9d}")
    print(f"{'  numpy RK4 (estimate from cpu ns/step)':42s} {np_runs:12.2f}")
    print(f"  threads=1 vs 2 bit-identical: {same}; 2-thread wall speed-up {runs[2][0] / runs[1][0]:.2f}x")
    print()
    ok1 = ratio_step[1] >= 500
    ok2 = runs[2][0] >= 5000
    print("targets (issue 2):")
    print(
        f"  >= 500x numpy RK4 per step   : {ratio_step[1]:6.0f}x amortised (cpu), "
        f"{ratio_call[1]:.0f}x with one call per sample  [{'met' if ok1 else 'NOT met'}]"
    )
    print(f"  >= 5,000 runs/s on 2 threads : {runs[2][0]:6.0f} (wall)  [{'met' if ok2 else 'NOT met'}]")


if __name__ == "__main__":
    main()
