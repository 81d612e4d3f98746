"""Tests of fjms.controllers: the reset/step protocol, the H_k/h_k recursion of (56), the failure policy
(retry -> raise σ -> fallback) and bad input. Closed loops run on the Rust nonlinear plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fjms import Params, lmi, plant
from fjms.controllers import RCHC, RCMHHC, StepRecord
from fjms.errors import FjmsError, ParameterError, ShapeError, SolverError
from fjms.model import lft_model

P = Params()
X_SMALL = np.array([0.01, 0, 0.01, 0, 0, 0, 0, 0])


@pytest.fixture(scope="module")
def m():
    return lft_model(P)


@pytest.fixture(scope="module")
def dm(m):
    return m.discretize(0.01)


def omega(k):
    """ω of eq. (64), both channels."""
    s = 1.0 if 0 <= k <= 20 else (-1.0 if 60 <= k <= 80 else 0.0)
    v = s * math.pi / 6 * math.sin(k * math.pi / 10)
    return np.array([v, v])


def stiffness(k):
    f = 0.8 if k < 30 else (1.2 if k < 70 else 1.6)
    return (P.k1 * f, P.k2 * f)


def run(ctrl, m, steps, x0=None):
    x = np.zeros(8) if x0 is None else np.asarray(x0, float)
    ctrl.reset(x)
    xs, Ks, recs = [x], [], []
    for k in range(steps):
        K, r = ctrl.step(x)
        assert K.shape == (2, 8) and np.all(np.isfinite(K))
        assert isinstance(r, StepRecord)
        Ks.append(K)
        recs.append(r)
        x = np.asarray(plant.rk4_step(x, K @ x, omega(k), params=P, k=stiffness(k), Bw=m.Bw, Ts=0.01, substeps=10))
        xs.append(x)
    return np.array(xs), np.array(Ks), recs


class Flaky:
    """A backend that delegates to cvxpy until switched off, then reports a solver error (or lies)."""

    def __init__(self, mode="error"):
        self.on = True
        self.mode = mode
        self.calls = 0

    def __call__(self, sdp, solver, opts):
        self.calls += 1
        if self.on:
            return lmi.BACKENDS["cvxpy"](sdp, solver, opts)
        if self.mode == "nan":
            vals = {k: np.full(v.shape, np.nan) for k, v in sdp.vars.items() if hasattr(v, "value") and
                    type(v).__name__ == "Variable"}
            return lmi.RawSolution("optimal", "optimal", solver, vals, 3, 0.0)
        return lmi.RawSolution("unknown", "solver_error", solver, None, -1, 0.0, "stub failure")


# ------------------------------------------------------------------------------------------------
# RCHC
# ------------------------------------------------------------------------------------------------


def test_rchc_protocol(dm, m):
    c = RCHC(dm)
    res = c.solve()
    assert res.status == "optimal" and res.solver == "ipm" and res.verification.passed  # default backend
    assert res.K.shape == (2, 8) and res.N.shape == (8, 8) and res.lam > 0 and res.iterations > 0
    xs, Ks, recs = run(c, m, 8)
    assert np.all(Ks == Ks[0]) and np.array_equal(c.K, res.K)
    assert recs[0].iterations == res.iterations and recs[1].iterations == 0 and recs[1].status == "fixed"
    for r in recs:
        assert r.rho == 10.0 and r.sigma == 0.0 and r.verified and r.certified and not r.fallback
        assert r.lam == res.lam
    H = np.linalg.inv(res.N)
    assert recs[5].ellipsoid == pytest.approx(float(xs[5] @ H @ xs[5]) / 10.0)


def test_rchc_bad_input(dm):
    for bad in (0.0, -1.0, np.inf, "a"):
        with pytest.raises(ParameterError, match="rho_f"):
            RCHC(dm, rho_f=bad)
    with pytest.raises(ParameterError, match="solver"):
        RCHC(dm, solver="scs")
    with pytest.raises(ParameterError, match="form"):
        RCHC(dm, form="x")
    with pytest.raises(ParameterError, match="dmodel"):
        RCHC(lft_model())  # continuous model, not discretised
    c = RCHC(dm)
    with pytest.raises(ParameterError, match="x"):
        c.step(np.full(8, np.nan))
    with pytest.raises(ShapeError, match="x"):
        c.step(np.zeros(7))
    with pytest.raises(ParameterError, match="x0"):
        c.reset([np.inf] + [0.0] * 7)


def test_rchc_no_solution_raises_typed(dm, monkeypatch):
    fl = Flaky()
    fl.on = False
    monkeypatch.setitem(lmi.BACKENDS, "flaky", fl)
    c = RCHC(dm, backend="flaky")
    with pytest.raises(SolverError, match="no verified solution"):
        c.solve()


# ------------------------------------------------------------------------------------------------
# RCMHHC
# ------------------------------------------------------------------------------------------------


def test_rcmhhc_closed_loop_paper_mode(dm, m):
    """12 samples of the paper scenario: σ > 0 after the disturbance, retries, every gain verified,
    and the H_k/h_k recursion of (56) holds along the run."""
    c = RCMHHC(dm)
    x = np.zeros(8)
    c.reset(x)
    H_prev, h_prev, h0 = None, None, None
    recs = []
    for k in range(12):
        K, r = c.step(x)
        recs.append(r)
        assert np.all(np.isfinite(K)) and r.verified and r.certified and not r.fallback
        assert r.status == "optimal" and r.k == k
        assert r.rho <= 10.0 * (1 + r.sigma) * (1 + 1e-9)
        H = c.H_prev
        if H_prev is None:
            h0 = h_prev = float(x @ H @ x)
        else:
            ck = float(x @ H_prev @ x) + h0 - h_prev
            assert r.ck == pytest.approx(ck, rel=1e-9, abs=1e-12)
            assert float(x @ H @ x) <= ck * (1 + 1e-6) + 1e-9  # (56)
            h_new = h_prev - (float(x @ H_prev @ x) - float(x @ H @ x))
            assert c.h_prev == pytest.approx(h_new, rel=1e-9, abs=1e-12)
            h_prev = h_new
            assert h0 - h_prev >= -1e-9
        assert c.h0 == pytest.approx(h0, abs=1e-12)
        H_prev = H
        if r.sigma == 0.0:
            # paper mode, σ = 0: x(k) in Ω(H_k, ρ_f), so the constraints hold (Theorem 1)
            z = (dm.Cinfd + dm.Dinfd @ K) @ x
            assert np.all(np.abs(z) <= 1 + 1e-6)
        x = np.asarray(plant.rk4_step(x, K @ x, omega(k), params=P, k=stiffness(k), Bw=m.Bw))
    assert any(r.sigma > 0 for r in recs)
    assert recs[0].sigma == 0.0 and recs[0].rho == pytest.approx(0.0, abs=1e-4)
    assert all(r.iterations != 0 and r.solve_time > 0 for r in recs)


@pytest.mark.slow
def test_rcmhhc_closed_loop_consistent_mode_constraints(dm, m):
    """consistent mode keeps |z∞,i(k)| <= 1 even when σ > 0."""
    c = RCMHHC(dm, constraint_mode="consistent")
    xs, Ks, recs = run(c, m, 15)
    assert any(r.sigma > 0 for r in recs)
    for k, r in enumerate(recs):
        if not r.fallback:
            z = (dm.Cinfd + dm.Dinfd @ Ks[k]) @ xs[k]
            assert np.all(np.abs(z) <= 1 + 1e-6)


def test_fallback_previous_gain_paper_mode(dm, monkeypatch):
    fl = Flaky()
    monkeypatch.setitem(lmi.BACKENDS, "flaky", fl)
    c = RCMHHC(dm, backend="flaky", retry_solver=None)
    c.reset(np.zeros(8))
    K0, r0 = c.step(np.zeros(8))
    assert not r0.fallback
    H0, h0 = c.H_prev.copy(), c.h_prev
    fl.on = False
    x1 = np.array([0.002, 0.01, -0.001, 0.0, 0.0, 0.0, 0.0, 0.0])
    K1, r1 = c.step(x1)
    assert r1.fallback and r1.status == "fallback" and r1.certified and r1.verified
    np.testing.assert_array_equal(K1, K0)
    np.testing.assert_array_equal(c.H_prev, H0)  # H_k = H_{k-1}
    assert c.h_prev == h0  # h_k = h_{k-1}
    assert r1.sigma == pytest.approx(max(0.0, float(x1 @ H0 @ x1) / 10.0 - 1.0))
    assert r1.rho == pytest.approx(float(x1 @ H0 @ x1))
    assert r1.ck == pytest.approx(float(x1 @ H0 @ x1) + c.h0 - h0)  # (56) bound; the old gain meets it
    assert r1.retries >= 1 and r1.solves >= 2 and "stub failure" in r1.message
    # recovers once the solver works again
    fl.on = True
    K2, r2 = c.step(x1 * 0.5)
    assert not r2.fallback and r2.status == "optimal"


def test_fallback_never_applies_nan_solution(dm, monkeypatch):
    fl = Flaky(mode="nan")
    monkeypatch.setitem(lmi.BACKENDS, "flaky", fl)
    c = RCMHHC(dm, backend="flaky", retry_solver=None)
    c.reset(np.zeros(8))
    K0, _ = c.step(np.zeros(8))
    fl.on = False
    K1, r1 = c.step(X_SMALL * 0.1)
    assert np.all(np.isfinite(K1)) and r1.fallback
    np.testing.assert_array_equal(K1, K0)


def test_fallback_consistent_mode_records_certified(dm, monkeypatch):
    fl = Flaky()
    monkeypatch.setitem(lmi.BACKENDS, "flaky", fl)
    c = RCMHHC(dm, backend="flaky", retry_solver=None, constraint_mode="consistent")
    c.reset(np.zeros(8))
    K0, _ = c.step(np.zeros(8))
    N0 = np.linalg.inv(c.H_prev)
    fl.on = False
    for x in (X_SMALL * 0.01, X_SMALL * 3.0):
        K, r = c.step(x)
        assert r.fallback
        zb = lmi.ellipsoid_bounds(dm, N0, K0, 10.0 * (1 + r.sigma))
        assert r.certified == bool(np.all(zb <= 1 + 1e-9))
    assert not r.certified  # far outside: the tightened (54) cannot hold for the old gain


def test_sigma_cap_forces_rchc_fallback_at_k0(dm):
    """σ capped at 0 and x0 with an infeasible (59) at σ = 0 (CVXOPT certificate): the k = 0
    fallback is the RCHC gain (51), certified in paper mode."""
    c = RCMHHC(dm, sigma_max=0.0)
    c.reset(X_SMALL)
    K, r = c.step(X_SMALL)
    assert r.fallback and r.certified and r.infeasible >= 1
    rchc = RCHC(dm).solve()
    np.testing.assert_allclose(K, rchc.K, rtol=1e-6, atol=1e-6 * np.abs(rchc.K).max())
    H = np.linalg.inv(rchc.N)
    assert r.sigma == pytest.approx(float(X_SMALL @ H @ X_SMALL) / 10.0 - 1.0, rel=1e-5)
    assert c.sigma_schedule(X_SMALL) == [0.0]


def test_backend_crash_is_unknown_not_untyped(dm, monkeypatch):
    """A backend raising an arbitrary exception is recorded as "unknown"; the policy takes over."""
    fl = Flaky()
    monkeypatch.setitem(lmi.BACKENDS, "flaky", fl)
    c = RCMHHC(dm, backend="flaky", retry_solver=None)
    c.reset(np.zeros(8))
    K0, _ = c.step(np.zeros(8))

    def boom(sdp, solver, opts):
        raise KeyError("backend exploded")

    monkeypatch.setitem(lmi.BACKENDS, "flaky", boom)
    K1, r1 = c.step(X_SMALL * 0.1)
    assert r1.fallback and "KeyError" in r1.message
    np.testing.assert_array_equal(K1, K0)
    with pytest.raises(SolverError):
        RCHC(dm, backend="flaky", retry_solver=None).solve()


def test_k0_total_failure_raises_typed(dm, monkeypatch):
    fl = Flaky()
    fl.on = False
    monkeypatch.setitem(lmi.BACKENDS, "flaky", fl)
    c = RCMHHC(dm, backend="flaky", retry_solver=None)
    c.reset(np.zeros(8))
    with pytest.raises(SolverError):
        c.step(np.zeros(8))


def test_sigma_schedule(dm):
    c = RCMHHC(dm, max_sigma_tries=4, sigma_max=50.0)
    assert c.sigma_schedule(np.zeros(8)) == [0.0, 1.0, 3.0, 7.0]
    c.H_prev = np.eye(8) * 100.0
    x = np.zeros(8)
    x[0] = 1.0  # xᵀHx = 100 -> σ_fb = 9
    assert c.sigma_schedule(x) == [0.0, 9.0, 19.0, 39.0]
    c2 = RCMHHC(dm, max_sigma_tries=6, sigma_max=50.0)
    c2.H_prev = c.H_prev
    assert c2.sigma_schedule(x) == [0.0, 9.0, 19.0, 39.0]  # 79, 159 exceed the cap


def test_rcmhhc_bad_input(dm):
    with pytest.raises(ParameterError, match="rho_f"):
        RCMHHC(dm, rho_f=-1.0)
    with pytest.raises(ParameterError, match="chi1"):
        RCMHHC(dm, chi1=-0.1)
    with pytest.raises(ParameterError, match="chi2"):
        RCMHHC(dm, chi2=-1.0)
    with pytest.raises(ParameterError, match="chi1 and chi2"):
        RCMHHC(dm, chi1=0.0, chi2=0.0)
    with pytest.raises(ParameterError, match="constraint_mode"):
        RCMHHC(dm, constraint_mode="loose")
    with pytest.raises(ParameterError, match="backend"):
        RCMHHC(dm, backend="fast")
    with pytest.raises(ParameterError, match="sigma_max"):
        RCMHHC(dm, sigma_max=-1.0)
    with pytest.raises(ParameterError, match="max_sigma_tries"):
        RCMHHC(dm, max_sigma_tries=0)
    c = RCMHHC(dm)
    with pytest.raises(ParameterError, match="x"):
        c.step([0.0] * 7 + [np.nan])
    with pytest.raises(ShapeError, match="x"):
        c.step(np.zeros((2, 4)))
    with pytest.raises(FjmsError):
        c.reset("abc")


@pytest.mark.slow
def test_rcmhhc_paper_form_matches_reduced_along_run(dm, m):
    """Paper form (V multipliers, LMI 56) and reduced form: same objective at the same data."""
    c = RCMHHC(dm)
    xs, Ks, recs = run(c, m, 8)
    x = xs[6]
    H = c.H_prev
    ck = 1.5 * float(x @ H @ x)
    coords = lmi.Coordinates.from_N(np.linalg.inv(H), lmi.model_matrices(dm))
    a = lmi.solve_rcmhhc(dm, x, sigma=20.0, ck=ck, coords=coords)
    b = lmi.solve_rcmhhc(dm, x, sigma=20.0, ck=ck, coords=coords, form="paper")
    cc = lmi.solve_rcmhhc(dm, x, sigma=20.0, ck=ck, coords=coords, solver="cvxopt")
    assert a.accepted and b.accepted and cc.accepted
    assert b.objective == pytest.approx(a.objective, rel=1e-4)
    assert cc.objective == pytest.approx(a.objective, rel=1e-4)


@pytest.mark.slow
def test_paper_scenario_150_steps(dm, m):
    """The paper's section-6 run (x0 = 0, ω of eq. 64, stiffness 0.8/1.2/1.6·k̄) on the Rust plant.

    Guaranteed by construction: every applied gain is finite, verified and certified (paper mode), and σ
    is raised only after a failed σ = 0 attempt. Reproduced outcome of the paper: constraints held."""
    c = RCMHHC(dm)
    xs, Ks, recs = run(c, m, 150)
    assert np.all(np.isfinite(xs))
    assert all(r.verified and r.certified for r in recs)
    assert all(r.infeasible + r.retries >= 1 for r in recs if r.sigma > 0)
    assert any(r.sigma > 0 for r in recs)
    u = np.einsum("kij,kj->ki", Ks, xs[:-1])
    assert np.all(np.abs(u) <= np.array([100.0, 50.0]))
    assert np.all(np.abs(xs[:, [0, 2]]) <= 0.15)


def test_step_before_reset_is_a_typed_error(dm, monkeypatch):
    """The protocol is reset(x0) then step(x); a step without a run is refused before any solve."""
    fl = Flaky()
    fl.on = False
    monkeypatch.setitem(lmi.BACKENDS, "flaky", fl)
    for c in (RCHC(dm, backend="flaky"), RCMHHC(dm, backend="flaky")):
        with pytest.raises(FjmsError, match="reset"):
            c.step(np.zeros(8))
    assert fl.calls == 0


def test_unreported_iterations_are_not_subtracted(dm, monkeypatch):
    """A solve that reports no iteration count (-1) must not decrement the per-sample total."""
    fl = Flaky()
    monkeypatch.setitem(lmi.BACKENDS, "flaky", fl)
    c = RCMHHC(dm, backend="flaky", retry_solver=None)
    c.reset(np.zeros(8))
    c.step(np.zeros(8))
    fl.on = False  # every further solve: "unknown", iterations -1
    _, r = c.step(X_SMALL * 0.1)
    assert r.fallback and r.solves >= 2 and r.iterations == -1

    class Mixed(Flaky):
        def __call__(self, sdp, solver, opts):
            self.calls += 1
            return lmi.RawSolution("unknown", "solver_error", solver, None, 5 if self.calls == 1 else -1, 0.0, "x")

    monkeypatch.setitem(lmi.BACKENDS, "flaky", Mixed())
    _, r = c.step(X_SMALL * 0.1)
    assert r.fallback and r.iterations == 5


def test_bad_controller_arguments_are_typed(dm):
    for kw in ({"backend": []}, {"solver_opts": 1}, {"solver_opts": {1: 2}}, {"retry_solver": 3}):
        with pytest.raises(ParameterError, match=next(iter(kw))):
            RCHC(dm, **kw)
    for kw in ({"max_sigma_tries": True}, {"max_sigma_tries": 10**6}, {"chi1": "0.1"}, {"rho_f": True},
               {"sigma_max": np.nan}):
        with pytest.raises(ParameterError, match=next(iter(kw))):
            RCMHHC(dm, **kw)
    c = RCMHHC(dm)
    with pytest.raises(SolverError, match="H_"):
        c.fallback_sigma(X_SMALL)  # no gain applied yet
    with pytest.raises(ParameterError, match="x"):
        c.reset(np.zeros(8))
        c.step(np.full(8, 1e200))  # finite, but x'Hx overflows: refused by name, not a warning


def test_cached_rchc_gain_cannot_be_edited_in_place(dm):
    """The verified gain every later step applies is read-only; steps hand out copies."""
    c = RCHC(dm)
    res = c.solve()
    with pytest.raises(ValueError, match="read-only"):
        res.K[0, 0] = 0.0
    c.reset(np.zeros(8))
    K, _ = c.step(np.zeros(8))
    K[0, 0] = 123.0  # the caller's copy
    K2, _ = c.step(np.zeros(8))
    np.testing.assert_array_equal(K2, res.K)


def test_history_keeps_the_latest_solves_and_is_bounded(dm, monkeypatch):
    """RCMHHC.history of a long run: at least HISTORY_LIMIT of the latest solves, at most twice as many,
    in order (here with a limit of 3 over 12 steps, some of them two solves or more)."""
    from fjms.controllers import rcmhhc

    monkeypatch.setattr(rcmhhc, "HISTORY_LIMIT", 3)
    ctrl = RCMHHC(dm, rho_f=10.0)
    x0 = np.array([0.004, 0.03, -0.002, 0.01, 0.004, 0.03, -0.002, 0.01])
    ctrl.reset(x0)
    seen = []
    real = ctrl._attempt

    def attempt(*a, **kw):
        sol = real(*a, **kw)
        seen.append(sol)
        return sol

    monkeypatch.setattr(ctrl, "_attempt", attempt)
    for j in range(12):
        ctrl.step(x0 * 0.9**j)
        assert 3 <= len(ctrl.history) <= 6 or len(ctrl.history) == len(seen)
    assert len(seen) > 6 and 3 <= len(ctrl.history) <= 6
    assert all(a is b for a, b in zip(ctrl.history, seen[-len(ctrl.history):]))
    ctrl.reset(x0)
    assert ctrl.history == []
