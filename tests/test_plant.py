"""fjms.plant integration: RK4 against a tight DOP853 reference (order and accuracy), energy
conservation, and the open-loop / fixed-gain batch calls (shapes, zero-order hold, u = K x,
bit-for-bit equality with single-case calls for 1 and 2 threads, divergence handling).

The solve_ivp reference integrates a numpy right-hand side written here from eq. (3)-(4), which is
itself checked against fjms.plant.dynamics (and that one against a sympy Lagrangian in
test_plant_reference.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import fjms
from fjms import plant
from paper_reference import alphas, paper_A_Bu

TS = 0.01
P = fjms.Params()
KBAR = np.array([P.k1, P.k2])
LINK_RATE = np.zeros((8, 2))
LINK_RATE[0, 0] = LINK_RATE[2, 1] = 1.0


# ----------------------------------------------------------------------------- references
def f_ref(x, u, w, p: fjms.Params, k, Bw) -> np.ndarray:
    """Eq. (3)-(4): M q'' + C q' + G = k (theta - q), J theta'' + k (theta - q) = tau; plus Bw w."""
    a1, a2, a3, a4, a5 = alphas(p)
    q1, dq1, q2, dq2, t1, dt1, t2, dt2 = x
    c2, s2 = np.cos(q2), np.sin(q2)
    M = np.array([[a1 + a2 + 2 * a3 * c2, a2 + a3 * c2], [a2 + a3 * c2, a2]])
    C = np.array([[-dq2 * a3 * s2, -(dq1 + dq2) * a3 * s2], [dq1 * a3 * s2, 0.0]])
    G = np.array([-a4 * np.sin(q1) - a5 * np.sin(q1 + q2), -a5 * np.sin(q1 + q2)])
    spring = np.array([k[0] * (t1 - q1), k[1] * (t2 - q2)])
    qdd = np.linalg.solve(M, spring - C @ np.array([dq1, dq2]) - G)
    tdd = (np.asarray(u) - spring) / np.array([p.J1, p.J2])
    return np.array([dq1, qdd[0], dq2, qdd[1], dt1, tdd[0], dt2, tdd[1]]) + np.asarray(Bw) @ np.asarray(w)


def energy(X: np.ndarray, p: fjms.Params, k) -> tuple[np.ndarray, np.ndarray]:
    """(kinetic, total) energy of states X (..., 8): link + rotor kinetic, gravity, springs."""
    a1, a2, a3, a4, a5 = alphas(p)
    q1, dq1, q2, dq2, t1, dt1, t2, dt2 = np.moveaxis(X, -1, 0)
    c2 = np.cos(q2)
    kin = (
        0.5 * (a1 + a2 + 2 * a3 * c2) * dq1**2
        + (a2 + a3 * c2) * dq1 * dq2
        + 0.5 * a2 * dq2**2
        + 0.5 * p.J1 * dt1**2
        + 0.5 * p.J2 * dt2**2
    )
    pot = a4 * np.cos(q1) + a5 * np.cos(q1 + q2) + 0.5 * k[0] * (t1 - q1) ** 2 + 0.5 * k[1] * (t2 - q2) ** 2
    return kin, kin + pot


def rk4_ref(x, u, w, p, k, Bw, ts, n) -> np.ndarray:
    h = ts / n
    x = np.array(x, dtype=float)
    for _ in range(n):
        s1 = f_ref(x, u, w, p, k, Bw)
        s2 = f_ref(x + 0.5 * h * s1, u, w, p, k, Bw)
        s3 = f_ref(x + 0.5 * h * s2, u, w, p, k, Bw)
        s4 = f_ref(x + h * s3, u, w, p, k, Bw)
        x = x + (h / 6.0) * (s1 + 2 * s2 + 2 * s3 + s4)
    return x


def seeded_cases(n: int, seed: int = 2023):
    """States with angles in +-0.03 rad, rates in +-0.3 rad/s, |u| <= 50, |w| <= 0.6, k in [0.8, 1.6] kbar."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x = np.empty(8)
        x[[0, 2, 4, 6]] = rng.uniform(-0.03, 0.03, 4)
        x[[1, 3, 5, 7]] = rng.uniform(-0.3, 0.3, 4)
        out.append((x, rng.uniform(-50, 50, 2), rng.uniform(-0.6, 0.6, 2), KBAR * rng.uniform(0.8, 1.6, 2)))
    return out


def lqr_gain() -> np.ndarray:
    """A stabilising u = K x for the nominal linearisation (ZOH at Ts and DARE, scipy only)."""
    A, Bu = paper_A_Bu(P.k1, P.k2, p=P)
    aug = np.zeros((10, 10))
    aug[:8, :8] = A * TS
    aug[:8, 8:] = Bu * TS
    E = scipy.linalg.expm(aug)
    Ad, Bd = E[:8, :8], E[:8, 8:]
    Q = np.diag([100.0, 1.0, 100.0, 1.0, 1.0, 0.1, 1.0, 0.1])
    R = np.diag([1e-3, 1e-3])
    X = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = -np.linalg.solve(R + Bd.T @ X @ Bd, Bd.T @ X @ Ad)
    assert np.max(np.abs(np.linalg.eigvals(Ad + Bd @ K))) < 1.0
    return K


# ----------------------------------------------------------------------------- RK4
def test_numpy_reference_matches_dynamics() -> None:
    for x, u, w, k in seeded_cases(10, seed=1):
        got = plant.dynamics(x, u, w, params=P, k=k, Bw=LINK_RATE)
        ref = f_ref(x, u, w, P, k, LINK_RATE)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.linalg.norm(ref))


def test_rk4_order_and_accuracy_vs_dop853() -> None:
    substeps = (5, 10, 20, 40)
    for x, u, w, k in seeded_cases(6):
        sol = solve_ivp(
            lambda t, y: f_ref(y, u, w, P, k, LINK_RATE),
            (0.0, TS),
            x,
            method="DOP853",
            rtol=2.3e-14,
            atol=1e-16,
        )
        assert sol.success
        ref = sol.y[:, -1]
        errs = []
        for n in substeps:
            xn = plant.rk4_step(x, u, w, params=P, k=k, Bw=LINK_RATE, Ts=TS, substeps=n)
            assert xn.shape == (8,) and xn.dtype == np.float64
            errs.append(float(np.max(np.abs(xn - ref))))
        assert errs[1] <= 1e-7, errs
        ratios = [errs[i] / errs[i + 1] for i in range(len(errs) - 1)]
        for r in ratios:
            assert 16 * 0.8 <= r <= 16 * 1.2, (errs, ratios)


def test_rk4_step_is_classical_rk4() -> None:
    """Same algorithm as a textbook RK4 with u, w held: agreement to rounding, not just to O(h^4)."""
    for x, u, w, k in seeded_cases(4, seed=5):
        for n in (1, 3, 10):
            got = plant.rk4_step(x, u, w, params=P, k=k, Bw=LINK_RATE, Ts=TS, substeps=n)
            ref = rk4_ref(x, u, w, P, k, LINK_RATE, TS, n)
            np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-13 * np.linalg.norm(ref))


def test_rk4_defaults() -> None:
    x, u, w, k = seeded_cases(1, seed=6)[0]
    a = plant.rk4_step(x, u, w, params=P, k=k, Bw=LINK_RATE)
    b = plant.rk4_step(x, u, w, params=P, k=k, Bw=LINK_RATE, Ts=0.01, substeps=10)
    assert np.array_equal(a, b)


@pytest.mark.parametrize(
    "x0,k",
    [
        (np.array([0.03, 0.3, -0.02, -0.2, 0.01, 0.1, 0.02, 0.3]), (1000.0, 1200.0)),
        (np.array([0.0, 0.0, 0.0, 0.0, 0.05, 0.0, -0.05, 0.0]), (800.0, 1600.0)),
    ],
)
def test_energy_conservation(x0: np.ndarray, k: tuple[float, float]) -> None:
    """u = 0, w = 0 over 10 s at h = 1e-4: |E(t) - E(0)| <= 1e-8 max(1, max kinetic energy)."""
    steps = 1000
    tr = plant.simulate(
        x0[None, :],
        np.zeros((1, steps, 2)),
        np.zeros((1, steps, 2)),
        np.tile(np.asarray(k, float), (1, steps, 1)),
        params=P,
        Bw=LINK_RATE,
        Ts=0.01,
        substeps=100,
    )
    X = tr.states[0]
    assert tr.diverged_at[0] == -1 and np.all(np.isfinite(X))
    kin, E = energy(X, P, k)
    # the upright equilibrium is unstable: the arm must actually fall and swing (a real test)
    assert np.max(np.abs(X[:, 0])) > 1.0 and kin.max() > 10.0
    assert np.max(np.abs(E - E[0])) <= 1e-8 * max(1.0, float(kin.max()))


# ----------------------------------------------------------------------------- simulate
def batch(B: int, S: int, seed: int, scale: float = 1.0):
    rng = np.random.default_rng(seed)
    x0 = np.zeros((B, 8))
    x0[:, [0, 2, 4, 6]] = rng.uniform(-0.03, 0.03, (B, 4)) * scale
    x0[:, [1, 3, 5, 7]] = rng.uniform(-0.3, 0.3, (B, 4)) * scale
    u_seq = rng.uniform(-50, 50, (B, S, 2))
    w_seq = rng.uniform(-0.6, 0.6, (B, S, 2))
    k_seq = KBAR * rng.uniform(0.8, 1.6, (B, S, 2))
    return x0, u_seq, w_seq, k_seq


def test_trajectories_type_and_shapes() -> None:
    B, S = 3, 7
    x0, u_seq, w_seq, k_seq = batch(B, S, 20)
    tr = plant.simulate(x0, u_seq, w_seq, k_seq, params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    assert isinstance(tr, plant.Trajectories) and dataclasses.is_dataclass(tr)
    assert tr.states.shape == (B, S + 1, 8) and tr.states.dtype == np.float64
    assert tr.inputs.shape == (B, S, 2) and tr.inputs.dtype == np.float64
    assert tr.diverged_at.shape == (B,) and tr.diverged_at.dtype == np.int64
    assert np.array_equal(tr.diverged_at, [-1] * B)
    assert np.array_equal(tr.states[:, 0], x0)
    assert np.array_equal(tr.inputs, u_seq)


def test_simulate_is_zero_order_hold_of_rk4_step() -> None:
    B, S = 2, 12
    x0, u_seq, w_seq, k_seq = batch(B, S, 21)
    tr = plant.simulate(x0, u_seq, w_seq, k_seq, params=P, Bw=LINK_RATE, Ts=TS, substeps=7)
    for b in range(B):
        x = x0[b]
        for j in range(S):
            x = plant.rk4_step(x, u_seq[b, j], w_seq[b, j], params=P, k=k_seq[b, j], Bw=LINK_RATE, Ts=TS, substeps=7)
            np.testing.assert_allclose(tr.states[b, j + 1], x, rtol=1e-14, atol=1e-14 * np.linalg.norm(x))
        # and independently of the package's RK4: u, w, k held per sample
        xr = x0[b]
        for j in range(S):
            xr = rk4_ref(xr, u_seq[b, j], w_seq[b, j], P, k_seq[b, j], LINK_RATE, TS, 7)
        np.testing.assert_allclose(tr.states[b, -1], xr, rtol=1e-11, atol=1e-11 * np.linalg.norm(xr))


def test_simulate_fixed_gain_inputs_are_K_x() -> None:
    K = lqr_gain()
    B, S = 4, 30
    x0, _, w_seq, k_seq = batch(B, S, 22)
    tr = plant.simulate_fixed_gain(K, x0, w_seq, k_seq, params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    assert tr.states.shape == (B, S + 1, 8) and tr.inputs.shape == (B, S, 2)
    assert np.array_equal(tr.diverged_at, [-1] * B)
    assert np.array_equal(tr.states[:, 0], x0)
    Kx = np.einsum("ij,bsj->bsi", K, tr.states[:, :-1])
    np.testing.assert_allclose(tr.inputs, Kx, rtol=1e-13, atol=1e-13 * np.abs(Kx).max())
    for b in range(B):
        for j in range(S):
            nxt = plant.rk4_step(
                tr.states[b, j], tr.inputs[b, j], w_seq[b, j], params=P, k=k_seq[b, j], Bw=LINK_RATE, Ts=TS, substeps=10
            )
            np.testing.assert_allclose(tr.states[b, j + 1], nxt, rtol=1e-13, atol=1e-13 * np.linalg.norm(nxt))


def test_fixed_gain_equals_open_loop_with_recorded_inputs() -> None:
    K = lqr_gain()
    x0, _, w_seq, k_seq = batch(3, 25, 23)
    cl = plant.simulate_fixed_gain(K, x0, w_seq, k_seq, params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    ol = plant.simulate(x0, cl.inputs, w_seq, k_seq, params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    np.testing.assert_allclose(ol.states, cl.states, rtol=1e-13, atol=1e-13 * np.abs(cl.states).max())


def assert_same_traj(a: "plant.Trajectories", b: "plant.Trajectories") -> None:
    assert np.array_equal(a.states, b.states, equal_nan=True)
    assert np.array_equal(a.inputs, b.inputs, equal_nan=True)
    assert np.array_equal(a.diverged_at, b.diverged_at)


@pytest.mark.parametrize("threads", [1, 2, None])
def test_batched_equals_loop_bit_for_bit(threads: int | None) -> None:
    K = lqr_gain()
    B, S = 17, 40
    x0, u_seq, w_seq, k_seq = batch(B, S, 24)
    kw = dict(params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    fg = plant.simulate_fixed_gain(K, x0, w_seq, k_seq, threads=threads, **kw)
    ol = plant.simulate(x0, u_seq, w_seq, k_seq, threads=threads, **kw)
    for b in range(B):
        s = slice(b, b + 1)
        assert_same_traj(_take(fg, b), plant.simulate_fixed_gain(K, x0[s], w_seq[s], k_seq[s], threads=1, **kw))
        assert_same_traj(_take(ol, b), plant.simulate(x0[s], u_seq[s], w_seq[s], k_seq[s], threads=1, **kw))


def _take(tr: "plant.Trajectories", b: int) -> "plant.Trajectories":
    return dataclasses.replace(
        tr, states=tr.states[b : b + 1], inputs=tr.inputs[b : b + 1], diverged_at=tr.diverged_at[b : b + 1]
    )


def test_threads_do_not_change_results() -> None:
    K = lqr_gain()
    x0, _, w_seq, k_seq = batch(33, 20, 25)
    kw = dict(params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    r1 = plant.simulate_fixed_gain(K, x0, w_seq, k_seq, threads=1, **kw)
    r2 = plant.simulate_fixed_gain(K, x0, w_seq, k_seq, threads=2, **kw)
    assert_same_traj(r1, r2)


def _check_diverged(tr: "plant.Trajectories", b: int) -> None:
    j = int(tr.diverged_at[b])
    S = tr.inputs.shape[1]
    assert 1 <= j <= S, j
    assert np.all(np.isfinite(tr.states[b, :j]))
    assert np.all(np.isnan(tr.states[b, j:]))
    assert np.all(np.isfinite(tr.inputs[b, : j - 1]))
    assert np.all(np.isnan(tr.inputs[b, j:]))


def test_divergence_enormous_initial_state() -> None:
    K = lqr_gain()
    B, S = 5, 30
    x0, _, w_seq, k_seq = batch(B, S, 26)
    x0[2] = 1e200  # finite, but overflows within a few samples
    kw = dict(params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    tr = plant.simulate_fixed_gain(K, x0, w_seq, k_seq, threads=2, **kw)
    assert tr.diverged_at[2] >= 1
    _check_diverged(tr, 2)
    for b in (0, 1, 3, 4):
        assert tr.diverged_at[b] == -1
        s = slice(b, b + 1)
        assert_same_traj(_take(tr, b), plant.simulate_fixed_gain(K, x0[s], w_seq[s], k_seq[s], threads=1, **kw))


def test_divergence_destabilising_gain() -> None:
    """A huge positive-feedback gain makes every case blow up; diverged_at marks the first non-finite state."""
    K = np.zeros((2, 8))
    K[0, 4] = K[1, 6] = 1e8  # tau = +1e8 theta: runaway rotors
    K[0, 5] = K[1, 7] = 1e8
    B, S = 3, 150
    x0, _, w_seq, k_seq = batch(B, S, 27)
    tr = plant.simulate_fixed_gain(K, x0, w_seq, k_seq, params=P, Bw=LINK_RATE, Ts=TS, substeps=10, threads=2)
    for b in range(B):
        _check_diverged(tr, b)
        # independent check of the step at which it happens: the loop of rk4_step calls
        x = x0[b]
        j = 0
        while np.all(np.isfinite(x)) and j < S:
            with np.errstate(over="ignore", invalid="ignore"):
                u = K @ x
            x = plant.rk4_step(x, u, w_seq[b, j], params=P, k=k_seq[b, j], Bw=LINK_RATE, Ts=TS, substeps=10) if np.all(
                np.isfinite(u)
            ) else np.full(8, np.nan)
            j += 1
        assert tr.diverged_at[b] == j


def test_divergence_open_loop_huge_input_only_that_case() -> None:
    B, S = 4, 10
    x0, u_seq, w_seq, k_seq = batch(B, S, 28)
    u_seq[1, 3:] = 1e307
    kw = dict(params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    tr = plant.simulate(x0, u_seq, w_seq, k_seq, threads=2, **kw)
    j = int(tr.diverged_at[1])
    assert 4 <= j <= S
    assert np.all(np.isfinite(tr.states[1, :j])) and np.all(np.isnan(tr.states[1, j:]))
    for b in (0, 2, 3):
        assert tr.diverged_at[b] == -1 and np.all(np.isfinite(tr.states[b]))
        s = slice(b, b + 1)
        assert_same_traj(_take(tr, b), plant.simulate(x0[s], u_seq[s], w_seq[s], k_seq[s], threads=1, **kw))


def test_inputs_not_modified_and_any_layout() -> None:
    K = lqr_gain()
    x0, _, w_seq, k_seq = batch(4, 9, 29)
    copies = [a.copy() for a in (K, x0, w_seq, k_seq)]
    kw = dict(params=P, Bw=LINK_RATE, Ts=TS, substeps=10)
    ref = plant.simulate_fixed_gain(K, x0, w_seq, k_seq, **kw)
    for a, c in zip((K, x0, w_seq, k_seq), copies):
        assert np.array_equal(a, c)
    # Fortran order, strided views and lists give the same answer
    big = np.zeros((8, 9, 4))
    big[::2, :, ::2] = w_seq
    alt = plant.simulate_fixed_gain(
        np.asfortranarray(K),
        np.asfortranarray(x0),
        big[::2, :, ::2],
        k_seq.tolist(),
        params=P,
        Bw=np.asfortranarray(LINK_RATE),
        Ts=TS,
        substeps=10,
    )
    assert_same_traj(ref, alt)
    x, u, w, k = seeded_cases(1, seed=30)[0]
    a = plant.rk4_step(x, u, w, params=P, k=k, Bw=LINK_RATE)
    b = plant.rk4_step(x.tolist(), list(u), tuple(w), params=P, k=list(k), Bw=LINK_RATE.T.copy().T)
    assert np.array_equal(a, b)
    xs = np.zeros(16)
    xs[::2] = x
    assert np.array_equal(plant.rk4_step(xs[::2], u, w, params=P, k=k, Bw=LINK_RATE), a)
