"""closed_loop.run: the loop on the nonlinear plant, checked against an independent scipy integration of
eq. (3)-(4) and against recomputation of every derived quantity from the stored trajectories."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from fjms import closed_loop, model, plant
from fjms.closed_loop import Scenario, run
from fjms.errors import ParameterError, ScenarioError, ShapeError, SolverError
from fjms.params import Params

# ------------------------------------------------------------------------------------ test-local helpers


@dataclass(frozen=True)
class Rec:
    """StepRecord look-alike (the fields of fjms.controllers.StepRecord)."""

    lam: float = 1.0
    rho: float = 10.0
    sigma: float = 0.0
    solver: str = "lqr"
    status: str = "optimal"
    iterations: int = 0
    solve_time: float = 1e-3
    min_eig: float = 0.0
    verified: bool = True
    fallback: bool = False
    certified: bool = True
    ellipsoid: float = 0.0


def lqr_gain(Ts: float = 0.01, r: float = 1e-2) -> np.ndarray:
    """A stabilising discrete LQR gain on the ZOH of the linearised model at nominal stiffness (scipy)."""
    m = model.lft_model()
    M = np.zeros((10, 10))
    M[:8, :8] = m.A
    M[:8, 8:] = m.Bu
    E = scipy.linalg.expm(M * Ts)
    Ad, Bd = E[:8, :8], E[:8, 8:]
    Q = np.diag([1e4, 1, 1e4, 1, 1e2, 1, 1e2, 1])
    R = np.diag([r, r])
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    return -np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)


K_LQR = lqr_gain()


class FixedGain:
    """reset/step protocol with a fixed gain; logs every state it is shown."""

    def __init__(self, K=K_LQR, rec: Rec = Rec()):
        self.K = np.asarray(K, float)
        self.rec = rec
        self.seen: list[np.ndarray] = []
        self.x0 = None

    def reset(self, x0):
        self.x0 = np.array(x0)
        self.seen = []

    def step(self, x):
        self.seen.append(np.array(x))
        return self.K, self.rec


class Scheduled(FixedGain):
    """A state-dependent gain and record (exercises the per-step path)."""

    def __init__(self):
        super().__init__()
        self.K2 = lqr_gain(r=1e-1)

    def step(self, x):
        self.seen.append(np.array(x))
        k = len(self.seen) - 1
        big = abs(x[0]) > 0.02
        rec = Rec(lam=1.0 + 0.01 * k, rho=10.0 + k, sigma=0.5 if big else 0.0, fallback=big,
                  status="optimal" if k % 7 else "optimal_inaccurate", ellipsoid=0.1 * k)
        return (self.K2 if big else self.K), rec


def reference_xdot(x, u, w, kst, Bw, p=Params()):
    """Eq. (3)-(4) written out independently of the Rust plant: ẋ = f(x, u; k) + Bω ω."""
    a1 = p.m1 * p.Lc1**2 + p.m2 * p.L1**2 + p.I1
    a2 = p.m2 * p.Lc2**2 + p.I2
    a3 = p.m2 * p.L1 * p.Lc2
    a4 = (p.m1 * p.Lc1 + p.m2 * p.L1) * p.g
    a5 = p.m2 * p.g * p.Lc2
    q1, dq1, q2, dq2, t1, dt1, t2, dt2 = x
    M = np.array([[a1 + a2 + 2 * a3 * math.cos(q2), a2 + a3 * math.cos(q2)], [a2 + a3 * math.cos(q2), a2]])
    C = np.array([[-dq2 * a3 * math.sin(q2), -(dq1 + dq2) * a3 * math.sin(q2)], [dq1 * a3 * math.sin(q2), 0.0]])
    G = np.array([-a4 * math.sin(q1) - a5 * math.sin(q1 + q2), -a5 * math.sin(q1 + q2)])
    spring = np.asarray(kst) * (np.array([t1, t2]) - np.array([q1, q2]))
    ddq = np.linalg.solve(M, spring - C @ np.array([dq1, dq2]) - G)
    ddt = (np.asarray(u) - spring) / np.array([p.J1, p.J2])
    f = np.array([dq1, ddq[0], dq2, ddq[1], dt1, ddt[0], dt2, ddt[1]])
    return f + Bw @ np.asarray(w)


# ----------------------------------------------------------------------------------------------- tests


@pytest.fixture(scope="module")
def paper_fixed():
    ctrl = FixedGain()
    return ctrl, run(ctrl, Scenario(), batched=False)


def test_input_is_K_x_at_every_sample_and_controller_sees_plant_state(paper_fixed):
    ctrl, r = paper_fixed
    S = 150
    assert r.diverged_at == -1 and r.steps_run == S
    assert r.x.shape == (S + 1, 8) and r.u.shape == (S, 2) and r.K.shape == (S, 2, 8)
    assert np.all(np.isfinite(r.x)) and np.all(np.isfinite(r.u))
    np.testing.assert_array_equal(r.x[0], np.zeros(8))
    np.testing.assert_array_equal(np.stack(ctrl.seen), r.x[:S])
    for k in range(S):
        np.testing.assert_array_equal(r.K[k], K_LQR)
        np.testing.assert_allclose(r.u[k], K_LQR @ r.x[k], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(r.t, np.arange(S) * 0.01)


def test_plant_step_matches_an_independent_scipy_integration(paper_fixed):
    """Each sample: integrate eq. (3)-(4) with DOP853 from x(k) with u(k), ω(k), k_real(k) held."""
    _, r = paper_fixed
    s = r.scenario
    Bw = s.Bw()
    w = s.disturbance_sequence()
    ks = s.stiffness_sequence()
    np.testing.assert_array_equal(r.w, w)
    np.testing.assert_array_equal(r.k_real, ks)
    worst = 0.0
    for k in list(range(0, 150, 7)) + [29, 30, 69, 70, 149]:
        sol = scipy.integrate.solve_ivp(
            lambda t, y: reference_xdot(y, r.u[k], w[k], ks[k], Bw), (0.0, 0.01), r.x[k],
            method="DOP853", rtol=1e-12, atol=1e-14,
        )
        worst = max(worst, float(np.max(np.abs(sol.y[:, -1] - r.x[k + 1]))))
    # RK4 with 10 substeps of 1 ms against a tight reference: local error far below the signal (~1e-2)
    assert worst < 1e-8


def test_z2_is_the_nonlinear_link_acceleration_and_zinf_uses_section_6_limits(paper_fixed):
    _, r = paper_fixed
    s = r.scenario
    Bw, w, ks = s.Bw(), s.disturbance_sequence(), s.stiffness_sequence()
    for k in range(150):
        ref = reference_xdot(r.x[k], r.u[k], w[k], ks[k], Bw)
        np.testing.assert_allclose(r.z2[k], ref[[1, 3]], rtol=1e-10, atol=1e-10)
    # section 6: u_max = (100, 50) N·m, q_max = (0.15, 0.15) rad
    np.testing.assert_allclose(r.zinf[:, 0], r.u[:, 0] / 100.0, rtol=1e-15)
    np.testing.assert_allclose(r.zinf[:, 1], r.u[:, 1] / 50.0, rtol=1e-15)
    np.testing.assert_allclose(r.zinf[:, 2], r.x[:150, 0] / 0.15, rtol=1e-15)
    np.testing.assert_allclose(r.zinf[:, 3], r.x[:150, 2] / 0.15, rtol=1e-15)


def test_z2_with_an_acceleration_channel_includes_B_omega(tmp_path):
    s = Scenario(steps=30, disturbance="link_acc", w_windows=[[0, 20, 1.0]], stiffness=[[0, 1.0, 1.0]])
    r = run(FixedGain(), s, batched=False)
    Bw = s.Bw()
    assert np.any(Bw[[1, 3]] != 0)
    for k in range(30):
        ref = reference_xdot(r.x[k], r.u[k], r.w[k], r.k_real[k], Bw)
        np.testing.assert_allclose(r.z2[k], ref[[1, 3]], rtol=1e-10, atol=1e-10)


def test_batched_fixed_gain_path_equals_the_per_step_loop(paper_fixed):
    _, r = paper_fixed
    rb = run(FixedGain(), Scenario(), batched=True)
    np.testing.assert_allclose(rb.x, r.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rb.u, r.u, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rb.K, r.K)
    np.testing.assert_allclose(rb.z2, r.z2, rtol=0, atol=1e-9)
    assert rb.status == r.status and rb.diverged_at == -1 and len(rb.records) == 150


def test_per_step_records_are_stored():
    ctrl = Scheduled()
    r = run(ctrl, Scenario(), batched=False)
    assert len(r.records) == 150
    np.testing.assert_allclose(r.lam, 1.0 + 0.01 * np.arange(150))
    np.testing.assert_allclose(r.rho, 10.0 + np.arange(150))
    np.testing.assert_allclose(r.ellipsoid, 0.1 * np.arange(150))
    big = np.abs(r.x[:150, 0]) > 0.02
    assert big.any() and (~big).any()
    np.testing.assert_array_equal(r.fallback, big)
    np.testing.assert_array_equal(r.sigma, np.where(big, 0.5, 0.0))
    for k in range(150):
        np.testing.assert_array_equal(r.K[k], ctrl.K2 if big[k] else ctrl.K)
        np.testing.assert_allclose(r.u[k], r.K[k] @ r.x[k], rtol=1e-14, atol=1e-14)
    s = r.summary()
    assert s["fallback_steps"] == [int(k) for k in np.flatnonzero(big)]
    assert s["sigma_steps"] == s["fallback_steps"]
    assert s["solver_failures"] == [k for k in range(150) if k % 7 == 0]
    assert s["lambda"] == {"min": 1.0, "max": pytest.approx(2.49), "final": pytest.approx(2.49)}


def test_dissipation_of_theorem_1_property_3_recomputed():
    r = run(Scheduled(), Scenario(), batched=False)
    lam_bar = np.maximum.accumulate(r.lam)
    D = np.array([
        sum(np.sum(r.z2[i] ** 2) - lam_bar[k] ** 2 * np.sum(r.w[i] ** 2) for i in range(k + 1))
        for k in range(150)
    ])
    np.testing.assert_allclose(r.lam_bar, lam_bar)
    np.testing.assert_allclose(r.dissipation, D, rtol=1e-10, atol=1e-9)
    assert r.dissipation_bound == 0.0  # x(0) = 0
    # with x(0) = 0 the property reads energy_gain <= lam_bar; both sides are stored
    zE = np.cumsum(np.sum(r.z2**2, axis=1))
    wE = np.cumsum(np.sum(r.w**2, axis=1))
    assert wE[0] == 0.0 and np.isnan(r.energy_gain[0])
    np.testing.assert_allclose(r.energy_gain[1:], np.sqrt(zE[1:] / wE[1:]))
    assert (r.summary()["dissipation"]["holds_all_k"]) == bool(np.all(D <= 0.0))


def test_nonzero_x0_bound_is_rho0_times_ellipsoid0():
    x0 = (0.01, 0.0, -0.01, 0.0, 0.01, 0.0, -0.01, 0.0)
    ctrl = FixedGain(rec=Rec(rho=12.0, ellipsoid=0.25))
    r = run(ctrl, Scenario(x0=x0), batched=False)
    np.testing.assert_array_equal(ctrl.x0, x0)
    np.testing.assert_array_equal(r.x[0], x0)
    assert r.dissipation_bound == pytest.approx(3.0)


def test_progress_is_called_after_every_sample():
    calls = []
    run(FixedGain(), Scenario(steps=25, w_windows=[[0, 20, 1]], stiffness=[[0, 1, 1]]),
        batched=False, progress=lambda d, t: calls.append((d, t)))
    assert calls == [(k, 25) for k in range(1, 26)]


def _guard_plant(monkeypatch):
    """Wrap plant.rk4_step: record every call and fail the test if a non-finite value reaches it."""
    calls = []
    real = plant.rk4_step

    def guarded(x, u, w, **kw):
        for name, a in (("x", x), ("u", u), ("w", w), ("k", kw["k"])):
            assert np.all(np.isfinite(a)), f"non-finite {name} passed to the plant"
        calls.append(np.array(x))
        return real(x, u, w, **kw)

    monkeypatch.setattr(plant, "rk4_step", guarded)
    return calls


class NaNAt(FixedGain):
    def __init__(self, k_bad):
        super().__init__()
        self.k_bad = k_bad

    def step(self, x):
        K, rec = super().step(x)
        if len(self.seen) - 1 == self.k_bad:
            K = K.copy()
            K[1, 3] = np.nan
        return K, rec


def test_non_finite_gain_stops_the_run_before_the_plant(monkeypatch):
    calls = _guard_plant(monkeypatch)
    r = run(NaNAt(5), Scenario(), batched=False)
    assert r.diverged_at == 5 and r.steps_run == 5
    assert len(calls) == 5
    assert np.all(np.isfinite(r.x[:6])) and np.all(np.isnan(r.x[6:]))
    assert np.all(np.isfinite(r.u[:5])) and np.all(np.isnan(r.u[5:]))
    assert np.all(np.isnan(r.K[5:])) and np.all(np.isnan(r.z2[5:]))
    assert r.status[6:] == ["not_run"] * 144
    s = r.summary()
    assert s["diverged_at"] == 5 and s["steps_run"] == 5
    assert s["final_state_norm"] == pytest.approx(np.linalg.norm(r.x[5]))


def test_diverging_state_is_caught_and_no_nan_reaches_the_plant(monkeypatch):
    calls = _guard_plant(monkeypatch)
    bad = FixedGain(K=1e4 * np.ones((2, 8)))  # violently destabilising
    r = run(bad, Scenario(), batched=False)
    assert 0 < r.diverged_at < 150
    d = r.diverged_at
    assert np.all(np.isnan(r.x[d + 1 :]))
    assert np.all(np.isfinite(r.u[: len(calls)]))
    # the batched Rust path reports the same kind of stop
    rb = run(FixedGain(K=1e4 * np.ones((2, 8))), Scenario(), batched=True)
    assert 0 < rb.diverged_at < 150 and np.all(np.isnan(rb.x[rb.diverged_at :]))
    assert np.all(np.isfinite(rb.x[: rb.diverged_at]))
    import json

    json.dumps(rb.summary(), allow_nan=False)  # the summary never carries NaN


def test_controller_exception_propagates_with_the_sample():
    class Failing(FixedGain):
        def step(self, x):
            if len(self.seen) == 3:
                raise SolverError("no certified gain")
            return super().step(x)

    with pytest.raises(SolverError, match="no certified gain") as ei:
        run(Failing(), Scenario(), batched=False)
    assert any("k=3" in n for n in ei.value.__notes__)


def test_wrong_gain_shape_is_a_ShapeError():
    with pytest.raises(ShapeError, match="shape"):
        run(FixedGain(K=np.zeros((8, 2))), Scenario(), batched=False)


def test_frame_has_the_long_format_columns(paper_fixed):
    _, r = paper_fixed
    df = r.to_frame("lqr")
    want = (["controller", "k", "t"] + [f"x{i}" for i in range(1, 9)] + ["u1", "u2"]
            + [f"K{i}{j}" for i in (1, 2) for j in range(1, 9)]
            + ["z2_1", "z2_2", "lambda", "rho", "sigma", "status", "verified", "fallback"])
    assert set(want) <= set(df.columns)
    assert len(df) == 150 and list(df["k"]) == list(range(150))
    np.testing.assert_array_equal(df[[f"x{i}" for i in range(1, 9)]].to_numpy(), r.x[:150])
    Kf = df[[f"K{i}{j}" for i in (1, 2) for j in range(1, 9)]].to_numpy().reshape(150, 2, 8)
    np.testing.assert_array_equal(Kf, r.K)


def test_violations_use_strict_bound():
    r = run(FixedGain(K=K_LQR * 3.0), Scenario(w_amplitude=3.0), batched=False)
    v = r.violations()
    for i, name in enumerate(("u1", "u2", "q1", "q2")):
        assert v[name] == [k for k in range(150) if abs(r.zinf[k, i]) > 1.0]
    assert any(v.values())


def test_build_controller_rejects_unknown_name():
    from fjms.errors import ParameterError

    with pytest.raises(ParameterError, match="controller"):
        closed_loop.build_controller("lqr")


def test_scenario_errors_surface_before_any_simulation():
    with pytest.raises(ScenarioError, match="steps"):
        run(FixedGain(), Scenario(steps=0))


# --------------------------------------------------------------------------------- with the real controllers


def test_rchc_end_to_end_uses_its_fixed_gain():
    from fjms.controllers import RCHC

    s = Scenario()
    ctrl = closed_loop.build_controller("rchc", s)
    assert type(ctrl) is RCHC
    r = run(ctrl, s)  # batched Rust path
    assert r.diverged_at == -1
    K = np.asarray(ctrl.K)
    for k in range(150):
        np.testing.assert_array_equal(r.K[k], K)
        np.testing.assert_allclose(r.u[k], K @ r.x[k], rtol=1e-12, atol=1e-12)
    assert np.all(r.rho == s.rho_f) and np.all(r.sigma == 0.0)
    assert r.status == ["optimal"] + ["fixed"] * 149  # one solve of (51), then the same gain
    assert r.summary()["solver_failures"] == [] and r.summary()["solve_time_ms"]["samples_with_solves"] == 1
    r_loop = run(ctrl, s, batched=False)
    np.testing.assert_allclose(r_loop.x, r.x, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_rcmhhc_paper_run():
    """The 150-step RCMHHC run of section 6 (150 SDP solves; the CLI slow test covers consistent mode)."""
    s = Scenario()
    ctrl = closed_loop.build_controller("rcmhhc", s)
    r = run(ctrl, s)
    assert r.diverged_at == -1 and len(r.records) == 150
    assert np.all(np.isfinite(r.K)) and np.all(np.isfinite(r.lam))
    for k in range(150):
        np.testing.assert_allclose(r.u[k], r.K[k] @ r.x[k], rtol=1e-12, atol=1e-12)
    # ρ_k is minimised subject to ρ_k <= ρ_f (1 + σ_k) (eq. 60); a fallback sets ρ_k = x(k)ᵀH_{k-1}x(k)
    ok = ~r.fallback
    assert np.all(r.rho[ok] <= s.rho_f * (1.0 + r.sigma[ok]) * (1 + 1e-6) + 1e-6)
    assert np.all(r.lam >= 0) and r.summary()["lambda"]["min"] == pytest.approx(float(np.min(r.lam)))
    # the paper's claims, measured on our plant (docs/paper_comparison.md): all constraints satisfied and
    # Theorem 1 property 3 (D(k) <= x(0)ᵀH0x(0) = 0) along the nonlinear run
    assert r.violations() == {"u1": [], "u2": [], "q1": [], "q2": []}
    assert r.summary()["dissipation"]["holds_all_k"]
    assert np.all(r.energy_gain[np.isfinite(r.energy_gain)] <= r.lam_bar[np.isfinite(r.energy_gain)])


def test_bad_run_arguments_and_controller_outputs_are_typed():
    short = Scenario(steps=3, w_windows=((0, 2, 1.0),), stiffness=((0, 1.0, 1.0),))
    with pytest.raises(ParameterError, match="controller"):
        run(object(), short)
    with pytest.raises(ScenarioError, match="scenario"):
        run(FixedGain(), {"steps": 3})
    with pytest.raises(ParameterError, match="params"):
        run(FixedGain(), short, params="table2")
    with pytest.raises(ParameterError, match="progress"):
        run(FixedGain(), short, progress=3)
    with pytest.raises(ParameterError, match="batched"):
        run(FixedGain(), short, batched="yes")

    class Returns(FixedGain):
        def __init__(self, out):
            super().__init__()
            self.out = out

        def step(self, x):
            return self.out

    with pytest.raises(ParameterError, match=r"\(K, record\)"):
        run(Returns(K_LQR), short)  # a bare K, not (K, record)
    with pytest.raises(ParameterError, match="K"):
        run(Returns(("K", Rec())), short)
    with pytest.raises(ParameterError, match="'verified'"):
        run(Returns((K_LQR, Rec(verified="yes"))), short)


def test_build_controller_rejects_unknown_keywords_by_name():
    with pytest.raises(ParameterError, match="foo"):
        closed_loop.build_controller("rcmhhc", foo=1)
    with pytest.raises(ParameterError, match="chi1"):
        closed_loop.build_controller("rchc", chi1=0.5)  # RCHC has no chi1 (was a TypeError)
    with pytest.raises(ScenarioError, match="scenario"):
        closed_loop.build_controller("rchc", scenario=3)


def test_scenario_signals_that_overflow_are_refused():
    with pytest.raises(ScenarioError, match="stiffness"):
        Scenario(stiffness=((0, 1e308, 1.0),)).stiffness_sequence()
    with pytest.raises(ScenarioError, match="w_windows"):
        Scenario(w_amplitude=1e308, w_windows=((0, 20, 1e10),))
    with pytest.raises(ScenarioError, match="steps"):
        Scenario(steps=10**12)  # would allocate the per-sample arrays up front


def test_batched_path_never_calls_the_plant_with_a_non_finite_gain(monkeypatch):
    def refuse(*a, **kw):
        raise AssertionError("simulate_fixed_gain called with a non-finite gain")

    monkeypatch.setattr(plant, "simulate_fixed_gain", refuse)
    monkeypatch.setattr(plant, "rk4_step", refuse)
    K = K_LQR.copy()
    K[0, 2] = np.inf
    r = run(FixedGain(K=K), Scenario(steps=5, w_windows=((0, 4, 1.0),), stiffness=((0, 1.0, 1.0),)), batched=True)
    assert r.diverged_at == 0 and r.steps_run == 0 and np.all(np.isnan(r.u))


def test_link_rate_is_the_only_channel_with_the_papers_magnitude():
    """docs/paper_errata.md (Bω not in the paper): with x(0) = 0 and the ω of eq. (64), RCHC's peak |q|/q_max is
    0.228 on the link-rate channel (paper: 0.2478) and one to three orders of magnitude smaller on the others."""
    peaks = {}
    for ch in model.DISTURBANCE_CHANNELS:
        s = Scenario(disturbance=ch)
        r = run(closed_loop.build_controller("rchc", s), s)
        peaks[ch] = float(np.nanmax(np.abs(r.zinf[:, 2:4])))
    assert peaks["link_rate"] == pytest.approx(0.228, abs=0.005), peaks
    assert peaks["link_acc"] == pytest.approx(0.020, abs=0.002), peaks
    assert peaks["link_torque"] == pytest.approx(0.0054, abs=0.0005), peaks
    assert peaks["motor_torque"] == pytest.approx(0.0011, abs=0.0002), peaks
