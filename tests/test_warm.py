"""Warm-started steps and the deadline (issue 10 items 1 and 2): :class:`fjms.lmi.WarmState`, the
``"ipm"`` backend's warm path, ``RCMHHC(warm_start=..., deadline=...)``.

References are cold solves of the same problems (part 1's path, itself checked against Clarabel and
the cvxpy reference in tests/test_ipm_backend.py) and the independent verification of every answer.

Warm and cold answers are compared on what is unique (issue 15 item 3): on the same problem data (the
same x, the same H_{k-1} and c_k, the same coordinates) the optimal value of the objective
χ1 ρ + χ2 λ², to :data:`OBJ_REL` relative, both answers verified. K is not unique where the objective
is flat, and ρ, λ² separately need not be either; nothing here relies on a per-step tolerance tighter
than the solver's default 1e-8.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fjms import closed_loop, conic, lmi
from fjms.closed_loop import Scenario
from fjms.controllers import ANYTIME_SIGMA_SLACK, RCMHHC
from fjms.errors import ParameterError
from fjms.lmi.backends import ipm as ipm_backend
from fjms.lmi.backends.base import RawSolution
from fjms.model import lft_model

RHO_F = 10.0
#: Warm against cold objective on the same data, relative: 100x the solver's default gap tolerance (1e-8).
OBJ_REL = 1e-6
X1 = np.array([0.004, 0.03, -0.002, 0.01, 0.004, 0.03, -0.002, 0.01])
X_SIGMA = np.array([0.01, 0, 0.01, 0, 0, 0, 0, 0])  # σ = 0 infeasible from here (tests/test_ipm_backend.py)


@pytest.fixture(scope="module")
def dm():
    return lft_model(disturbance="link_rate").discretize(0.01)


def _step_problem(dm, x, warm, coords, sigma=5.0):
    return lmi.solve_rcmhhc(dm, x, rho_f=RHO_F, sigma=sigma, coords=coords, max_stages=1, warm=warm)


@pytest.fixture(scope="module")
def anchor(dm):
    """A cold, verified solve at X1 whose point is kept in a WarmState, and its coordinates."""
    warm = lmi.WarmState()
    first = lmi.solve_rcmhhc(dm, X1, rho_f=RHO_F, sigma=5.0, warm=warm)
    assert first.accepted and not first.warm
    return first.coordinates, warm


def _copy(warm: lmi.WarmState) -> lmi.WarmState:
    w = lmi.WarmState(coords=warm.coords)
    w.points.update(warm.points)
    return w


def test_warm_start_from_a_nearby_problem_reaches_the_cold_optimum(dm, anchor):
    coords, warm0 = anchor
    x2 = X1 * 1.03 + 1e-4
    cold = _step_problem(dm, x2, None, coords)
    warm = _step_problem(dm, x2, _copy(warm0), coords)
    assert cold.accepted and warm.accepted
    assert warm.warm and not cold.warm
    assert warm.iterations < cold.iterations, (warm.iterations, cold.iterations)
    # the optimum's K is not unique (the objective sees ρ and λ² only): compare χ1 ρ + χ2 λ²
    assert warm.objective == pytest.approx(0.1 * warm.rho + warm.lam2, rel=1e-12)
    assert warm.objective == pytest.approx(cold.objective, rel=OBJ_REL)
    assert warm.verification.passed and cold.verification.passed
    assert np.isfinite(warm.gap) and abs(warm.gap) < 1e-6  # run to tolerance, not cut short


def test_a_point_in_other_coordinates_is_not_used(dm, anchor):
    coords, warm0 = anchor
    other = lmi.Coordinates(coords.L * 2.0, coords.s, "scaled")
    sol = _step_problem(dm, X1, _copy(warm0), other)
    assert sol.accepted and not sol.warm


def test_a_stalling_warm_start_falls_back_to_cold_and_says_so(dm, anchor):
    coords, warm0 = anchor
    w = _copy(warm0)
    w.max_iter = 1  # no warm solve converges in one iteration: abandoned, then the cold start
    x2 = X1 * 8.0  # a big jump in x
    sol = _step_problem(dm, x2, w, coords, sigma=1e3)
    cold = _step_problem(dm, x2, None, coords, sigma=1e3)
    # the cold start's answer exactly (whether it verifies at the solver's default tolerance is the
    # cold path's business, tests/test_ipm_backend.py)
    assert not sol.warm and sol.status == cold.status and sol.raw_status == cold.raw_status == "optimal"
    assert "warm start abandoned after 1 iterations (max_iterations)" in sol.message
    assert sol.iterations == cold.iterations + 1
    assert sol.objective == pytest.approx(cold.objective, rel=1e-9)


def test_a_start_outside_the_cone_gives_the_cold_start(dm, anchor):
    coords, warm0 = anchor
    w = _copy(warm0)
    (sdp, p), = w.points.values()
    bad = conic.WarmPoint(p.x, -100.0 * np.abs(p.s) - 1.0, p.z, 1.0, 1.0)
    w.points[id(sdp)] = (sdp, bad)
    sol = _step_problem(dm, X1, w, coords)
    assert sol.accepted and not sol.warm


def test_the_previous_certificate_is_rechecked_on_the_new_data(dm, anchor):
    """σ = 0 at a state where (60) cannot hold: a certificate from the solver, then the kept one
    re-used (0 iterations) on nearby data only because the independent check passes on it."""
    coords, _ = anchor
    w = lmi.WarmState()
    xa = X1 * 6.0
    first = lmi.solve_rcmhhc(dm, xa, rho_f=RHO_F, sigma=0.0, coords=coords, max_stages=1, warm=w)
    assert first.status == "infeasible" and first.iterations > 0
    assert len(w.certificates) == 1
    again = lmi.solve_rcmhhc(dm, xa * 1.0001, rho_f=RHO_F, sigma=0.0, coords=coords, max_stages=1, warm=w)
    assert again.status == "infeasible" and again.iterations == 0 and again.warm
    assert "previous certificate" in again.message and "passed" in again.message
    # a certificate that proves nothing about the new data is not used: at σ large the problem is feasible
    feasible = lmi.solve_rcmhhc(dm, xa, rho_f=RHO_F, sigma=1e3, coords=coords, max_stages=1, warm=w)
    assert feasible.accepted


def test_backend_without_warm_start_runs_cold(dm):
    ctrl = RCMHHC(dm, rho_f=RHO_F, backend="clarabel_direct", warm_start=True)
    ctrl.reset(np.zeros(8))
    for x in (np.zeros(8), X1):
        _, rec = ctrl.step(x)
        assert rec.verified and not rec.warm and rec.backend == "clarabel_direct"


def test_controller_steps_warm_and_reset_clears_the_state(dm):
    """After reset the run is the same as a fresh controller's, bit for bit; warm steps are recorded."""
    xs = [np.zeros(8), X1, X1 * 0.9, X1 * 0.8]

    def run(ctrl):
        ctrl.reset(xs[0])
        return [ctrl.step(x) for x in xs]

    a = RCMHHC(dm, rho_f=RHO_F)
    first = run(a)
    assert a.warm_start and all(rec.warm for _, rec in first[1:]), [rec.warm for _, rec in first]
    again = run(a)
    fresh = run(RCMHHC(dm, rho_f=RHO_F))
    for (K1, r1), (K2, r2), (K3, _) in zip(first, again, fresh):
        assert np.array_equal(K1, K2) and np.array_equal(K1, K3)
        assert r1.iterations == r2.iterations
    assert all(np.isfinite(rec.gap) and not rec.truncated for _, rec in first)


def test_warm_and_cold_controllers_agree(dm):
    """Each warm step's answer against a cold solve of the very problem it solved (its x, σ, c_k from its
    own H_{k-1}, its coordinates): the same objective, both verified. At k = 0 the data of a warm and of
    a cold controller are the same, so their records agree too."""
    xs = [np.zeros(8), X1, X1 * 0.9, -X1 * 0.5, X_SIGMA, X_SIGMA * 0.98]
    warm = RCMHHC(dm, rho_f=RHO_F)
    cold_ctrl = RCMHHC(dm, rho_f=RHO_F, warm_start=False)
    warm.reset(xs[0])
    cold_ctrl.reset(xs[0])
    compared = 0
    for k, x in enumerate(xs):
        # the data of this step: c_k from the controller's own H_{k-1}, and the coordinates it solves in
        ck = None if warm.H_prev is None else max(float(x @ warm.H_prev @ x) + warm.h0 - warm.h_prev, 0.0)
        coords = warm._warm.coords if warm._warm.coords is not None else warm.coords
        n_before = len(warm.history)
        Kw, rw = warm.step(x)
        assert rw.verified and not rw.fallback and np.all(np.isfinite(Kw))
        applied = [s for s in warm.history[n_before:] if s.accepted]
        assert applied and applied[0].lam == rw.lam
        sol = applied[0]
        # what a cold controller does at that σ: two stages (RCMHHC._attempt), an unverified answer retried
        # by CVXOPT (at the default 1e-8 a cold answer can miss lmi.verify by a hair)
        cold = lmi.solve_rcmhhc(dm, x, rho_f=RHO_F, sigma=rw.sigma, ck=ck, coords=coords, max_stages=2)
        if not cold.accepted:
            cold = lmi.solve_rcmhhc(dm, x, rho_f=RHO_F, sigma=rw.sigma, ck=ck, coords=cold.coordinates,
                                    max_stages=2, solver="cvxopt")
        assert cold.accepted and not cold.warm and cold.verification.passed and sol.verification.passed
        assert sol.objective == pytest.approx(cold.objective, rel=OBJ_REL), (k, sol.objective, cold.objective)
        compared += 1
        if k == 0:  # the same data in both controllers
            Kc, rc = cold_ctrl.step(x)
            assert not rc.warm and rc.sigma == rw.sigma
            assert 0.1 * rw.rho + rw.lam**2 == pytest.approx(0.1 * rc.rho + rc.lam**2, rel=OBJ_REL)
    assert compared == len(xs)
    assert sum(h.warm for h in warm.history) >= len(xs) - 1


def test_deadline_too_short_gives_the_recorded_fallback(dm):
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1e-7, feasible_start=False)
    ctrl.reset(np.zeros(8))
    for x in (np.zeros(8), X1):
        K, rec = ctrl.step(x)
        assert rec.fallback and rec.certified and rec.verified and not rec.truncated
        assert "deadline" in rec.message and np.all(np.isfinite(K))
        assert np.isnan(rec.gap)


def test_deadline_too_short_from_a_feasible_start_applies_only_verified_points(dm):
    """With feasible_start (the default) even a solve given no time returns a feasible point, its start:
    applied if verified (truncated, recorded as such), else the fallback; never an unverified gain."""
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1e-7)
    ctrl.reset(np.zeros(8))
    for x in (np.zeros(8), X1):
        K, rec = ctrl.step(x)
        assert rec.verified and rec.certified and np.all(np.isfinite(K))
        assert rec.fallback != rec.truncated  # one or the other: no solve finished
        if rec.truncated:
            assert "feasible start (theta=" in rec.message and np.isfinite(rec.gap)
        else:
            assert "deadline" in rec.message and np.isnan(rec.gap)


def test_generous_deadline_gives_the_answers_of_no_deadline(dm):
    """A deadline that never binds gives the answers of no deadline, on what is unique: the same σ, and λ and
    ρ to 1e-5 relative (the first step to 1e-6), every answer verified and none cut short. Also where σ_fb > 0 follows σ = 0, where the
    deadline tries σ_fb before σ = 0 (at the first step of a σ > 0 phase, step 3; after it, step 4, the
    certificate of σ = 0 found at step 3 is checked first, without a solve, and σ_fb is solved alone): σ = 0 then
    starts from σ_fb's answer, not the previous step's, and reaches another optimum where
    K is not unique (K within 1e-3 relative here, 1.04e-4 measured), and later steps start from it. With the
    deadline's margin and feasible start off: the margin (on by default) changes the problem a deadline
    solves, and the feasible start the path to its optimum (K is not unique where the objective is flat), see
    test_generous_deadline_with_its_margin_gives_a_nearby_verified_answer."""
    xs = [np.zeros(8), X1, X1 * 0.9, X_SIGMA, X_SIGMA * 0.98, X_SIGMA * 0.96]
    out, order = {}, {}
    for dl in (None, 30.0):
        ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=dl, deadline_margin=0.0, feasible_start=False)
        ctrl.reset(xs[0])
        tried, attempt = [], ctrl._attempt

        def logged(x, sigma, *args, **kw):
            tried.append(sigma)
            return attempt(x, sigma, *args, **kw)

        ctrl._attempt = logged
        out[dl] = []
        for x in xs:
            tried.clear()
            out[dl].append(ctrl.step(x))
            order.setdefault(dl, []).append(list(tried))
    assert sum(rec.sigma > 0 for _, rec in out[None][3:]) == 3
    assert order[None][3][0] == 0.0 and order[30.0][3][0] > 0.0 and order[30.0][3][1] == 0.0, order
    # step 4: the certificate of σ = 0 that step 3 found is tried first on step 4's data (no solve), then σ_fb alone
    assert order[None][4][0] == 0.0 and order[30.0][4] == [0.0, pytest.approx(order[None][4][1], rel=1e-4)], order
    assert out[30.0][4][1].infeasible == 1 and out[None][4][1].infeasible == 1
    (_, r0a), (_, r0b) = out[None][0], out[30.0][0]
    assert r0b.lam == pytest.approx(r0a.lam, rel=1e-6) and r0b.rho == pytest.approx(r0a.rho, rel=1e-6)
    for (Ka, ra), (Kb, rb) in zip(out[None], out[30.0]):
        assert ra.verified and rb.verified and not rb.truncated and not rb.fallback and not ra.fallback
        assert (ra.sigma == 0.0) == (rb.sigma == 0.0)
        assert rb.sigma == pytest.approx(ra.sigma, rel=1e-5, abs=1e-9)  # σ_fb from H_{k-1}, itself an optimum
        # λ and ρ to the tolerance of σ and c_k, which are read off H_{k-1} = N_{k-1}⁻¹, not unique where
        # the objective is flat: σ 4e-6 apart gave ρ 3.6e-6 apart (λ 6e-7), each answer optimal and verified
        assert rb.lam == pytest.approx(ra.lam, rel=1e-5) and rb.rho == pytest.approx(ra.rho, rel=1e-5)
        assert np.abs(Ka - Kb).max() <= 1e-3 * np.abs(Ka).max()  # 1.04e-4 measured: K is not unique


@pytest.mark.parametrize("always_feasible", [True, False])
def test_generous_deadline_with_its_margin_gives_a_nearby_verified_answer(dm, monkeypatch, always_feasible):
    """Under a deadline the warm solves hold the cones 3e-7 inside (RCMHHC's default deadline_margin), here
    from a feasible start at every step (its default feasible_start, as where the deadline leaves fewer than
    FEASIBLE_START_BELOW iterations) or, as a generous deadline has them, from the usual warm start: every
    step is solved and verified, σ > 0 at the same steps (σ_fb, read off the previous answer, moves with it, and
    is tried a little above itself, ANYTIME_SIGMA_SLACK),
    with λ at or above the answer without a deadline, by less than 1 % (0.4 % measured; 1.5 % at a margin of
    1e-6)."""
    from fjms.controllers import rcmhhc

    if always_feasible:
        monkeypatch.setattr(rcmhhc, "FEASIBLE_START_BELOW", math.inf)
    xs = [np.zeros(8), X1, X1 * 0.9, X_SIGMA, X_SIGMA * 0.98, X_SIGMA * 0.96]
    out = {}
    for dl in (None, 30.0):
        ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=dl)
        ctrl.reset(xs[0])
        out[dl] = [ctrl.step(x)[1] for x in xs]
    for ra, rb in zip(out[None], out[30.0]):
        assert rb.verified and not rb.truncated and not rb.fallback
        # σ_fb is tried at (1 + σ_fb)(1 + ANYTIME_SIGMA_SLACK) − 1 under a deadline, from a feasible start,
        # and that compounds over the three σ > 0 steps (the answer's ρ, above ρ_f(1 + σ_fb), raises the
        # next σ_fb): 2.5 % after two of them, measured
        slack = 3 * ANYTIME_SIGMA_SLACK * (1.0 + ra.sigma) if ra.sigma > 0 else 0.0
        assert (ra.sigma > 0) == (rb.sigma > 0) and abs(rb.sigma - ra.sigma) <= 1e-2 * max(ra.sigma, 1.0) + slack
        assert ra.lam * (1 - 1e-8) <= rb.lam <= ra.lam * (1 + 1e-2), (ra.lam, rb.lam)
    assert any("held 3e-07 inside" in h.message for h in ctrl.history)
    # and they start primal feasible, or as usual
    assert any("feasible start (theta=" in h.message for h in ctrl.history) == always_feasible


def test_a_truncated_answer_is_verified_applied_and_recorded(dm, monkeypatch):
    """A backend answering "truncated" with a point: applied (status optimal, truncated=True, its gap)
    when it verifies; a truncated point that fails verification is not applied."""
    real = lmi.BACKENDS["ipm"]

    def cut_short(sdp, solver, solver_opts, warm=None):
        raw = real(sdp, solver, solver_opts)
        if raw.status != "optimal":
            return raw
        return RawSolution("truncated", "max_time", raw.solver, raw.values, raw.iterations, raw.solve_time,
                           "cut short", warm=False, gap=3e-5)

    monkeypatch.setitem(lmi.BACKENDS, "ipm", cut_short)
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=5.0)
    ctrl.reset(np.zeros(8))
    _, rec0 = ctrl.step(np.zeros(8))
    K, rec = ctrl.step(X1)
    for r in (rec0, rec):
        assert r.status == "optimal" and r.truncated and r.verified and not r.fallback and r.gap == 3e-5

    def cut_badly(sdp, solver, solver_opts, warm=None):
        raw = real(sdp, solver, solver_opts)
        if raw.status != "optimal":
            return raw
        vals = dict(raw.values)
        vals["N"] = -vals["N"]  # not positive definite: verification must refuse it
        return RawSolution("truncated", "max_time", raw.solver, vals, raw.iterations, raw.solve_time, "cut")

    monkeypatch.setitem(lmi.BACKENDS, "ipm", cut_badly)
    K2, rec2 = ctrl.step(X1 * 0.9)
    assert rec2.fallback and not rec2.truncated and np.array_equal(K2, K)


@pytest.mark.parametrize("passes", [True, False])
def test_a_pending_point_is_kept_only_when_its_answer_verifies(dm, monkeypatch, passes):
    """The last iterate of a cut-short solve that did not start primal feasible is the next start only
    once its answer passes verification (WarmState.pending): a stale older point kept instead blended
    outside the cones step after step (runs of fallbacks, issue 15); an unverified one spoils the blend."""
    real = lmi.BACKENDS["ipm"]
    marker = object()

    def cut_short(sdp, solver, solver_opts, warm=None):
        raw = real(sdp, solver, solver_opts)
        if raw.status != "optimal":
            return raw
        if warm is not None:
            warm.pending = (sdp, warm.stage_coords, marker)
        vals = dict(raw.values)
        if not passes:
            vals["N"] = -vals["N"]  # not positive definite: verification refuses it
        return RawSolution("truncated", "max_time", raw.solver, vals, raw.iterations, raw.solve_time, "cut")

    monkeypatch.setitem(lmi.BACKENDS, "ipm", cut_short)
    w = lmi.WarmState()
    sol = lmi.solve_rcmhhc(dm, X1, rho_f=RHO_F, sigma=0.0, max_stages=1, warm=w)
    assert sol.accepted == passes and sol.status == ("truncated" if passes else "unverified")
    assert w.pending is None
    kept = [p for _, p in w.points.values()]
    assert (marker in kept) == passes


def test_warm_state_keep_pending_and_clear():
    w = lmi.WarmState()
    assert not w.keep_pending()
    sdp, coords = object(), object()
    w.pending = (sdp, coords, "p")
    assert w.keep_pending() and w.pending is None and w.point(sdp, coords) == "p"
    w.pending = (sdp, coords, "q")
    w.clear()
    assert w.pending is None and w.point(sdp, coords) is None


def test_anytime_sigma_fb_is_tried_a_little_inside_60_from_a_feasible_start(dm, monkeypatch):
    """Under a deadline, at a σ > 0 step (σ_fb > 0 after σ = 0), the first attempt is at
    (1 + σ_fb)(1 + ANYTIME_SIGMA_SLACK) − 1 with feasible_start on, at σ_fb itself with it off."""
    from fjms.controllers import rcmhhc

    monkeypatch.setattr(rcmhhc, "FEASIBLE_START_BELOW", math.inf)  # used whatever the time per iteration
    xs = [np.zeros(8), X1, X1 * 0.9, X_SIGMA]
    for fs in (True, False):
        ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=30.0, feasible_start=fs, deadline_margin=0.0)
        ctrl.reset(xs[0])
        for x in xs[:-1]:
            ctrl.step(x)
        sfb = ctrl.fallback_sigma(xs[-1])
        assert sfb > 0
        tried, attempt = [], ctrl._attempt

        def logged(x, sigma, *args, _a=attempt, _t=tried, **kw):
            _t.append(sigma)
            return _a(x, sigma, *args, **kw)

        ctrl._attempt = logged
        ctrl.step(xs[-1])
        want = (1.0 + sfb) * (1.0 + ANYTIME_SIGMA_SLACK) - 1.0 if fs else sfb
        assert tried[0] == want and tried[1] == 0.0, (fs, tried, sfb)


@pytest.mark.parametrize("bad", [0, 0.0, -1e-3, float("nan"), float("inf"), True, np.bool_(False), "0.01", [0.01]])
def test_bad_deadline(dm, bad):
    with pytest.raises(ParameterError, match="deadline"):
        RCMHHC(dm, deadline=bad)
    with pytest.raises(ParameterError, match="deadline"):
        closed_loop.build_controller("rcmhhc", Scenario(), deadline=bad)


@pytest.mark.parametrize("bad", [1, 0, None, "yes", 1.0])
def test_bad_warm_start(dm, bad):
    with pytest.raises(ParameterError, match="warm_start"):
        RCMHHC(dm, warm_start=bad)


def test_bad_warm_state_and_warm_point(dm):
    with pytest.raises(ParameterError, match="warm"):
        lmi.solve_rcmhhc(dm, X1, warm={"points": {}})
    with pytest.raises(ParameterError, match="time_limit"):
        lmi.WarmState().set_time_limit(float("nan"))
    A = np.array([[-1.0], [1.0]])
    s = conic.ConicSolver(A, [("l", 2)])
    good = s.solve(np.array([1.0]), A, np.array([0.0, 1.0])).snapshot
    assert good is not None and good.tau == 1.0
    for bad, name in ((conic.WarmPoint(good.x, good.s[:1], good.z, 1.0, 1.0), "warm_start.s"),
                      (conic.WarmPoint(good.x, good.s, good.z * np.nan, 1.0, 1.0), "warm_start.z"),
                      (conic.WarmPoint(good.x, good.s, good.z, float("inf"), 1.0), "warm_start.tau"),
                      ((good.x, good.s, good.z, 1.0, 1.0), "warm_start")):
        with pytest.raises((ParameterError, ValueError), match=name):
            s.solve(np.array([1.0]), A, np.array([0.0, 1.0]), warm_start=bad)


def test_repaired_certificate_is_in_the_null_space():
    rng = np.random.default_rng(0)
    import scipy.sparse as sp

    from fjms.lmi.certificate import project_null_space

    A = sp.csc_matrix(rng.normal(size=(12, 4)))
    z = rng.normal(size=12)
    for engine in ("rust", "numpy"):
        zr = project_null_space(A, z, engine=engine)
        assert np.max(np.abs(A.T @ zr)) < 1e-12 * np.max(np.abs(z))


def test_a_deadline_removed_between_steps_leaves_no_time_limit(dm):
    """run_realtime sets a deadline for a run and restores None: the next steps run to tolerance."""
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=5.0)
    ctrl.reset(np.zeros(8))
    ctrl.step(np.zeros(8))
    assert ctrl._warm.time_limit is not None and ctrl._warm.time_limit < 5.0
    ctrl.deadline = None
    _, rec = ctrl.step(X1 * 0.1)
    assert not rec.fallback and not rec.truncated and ctrl._warm.time_limit is None


def _as_almost(monkeypatch, ctrl, at_k):
    """Wrap ``ctrl._attempt``: at the samples ``at_k`` an accepted answer of the first solver comes back as
    the staged solve's ``"almost_optimal"`` (issue 15: a reduced-accuracy answer of the Rust solver that
    passed lmi.verify). Where the staged solve does not yet accept that status, LMISolution.accepted is
    given the contract it is to have (optimal, almost_optimal or truncated, verified)."""
    import dataclasses

    probe = lmi.LMISolution("almost_optimal", "almost_optimal", "ipm", None, None, None, 0.0, 0.0, 0.0, None,
                            None, 0.0, 0, 0.0, None, 1, type("V", (), {"passed": True})())
    if not probe.accepted:
        monkeypatch.setattr(lmi.LMISolution, "accepted", property(
            lambda s: s.status in ("optimal", "almost_optimal", "truncated") and s.verification is not None
            and s.verification.passed))
    real = ctrl._attempt

    def attempt(x, sigma, ck, solver, *args, **kw):
        sol = real(x, sigma, ck, solver, *args, **kw)
        if ctrl.k in at_k and solver == ctrl.solver and sol.status == "optimal" and sol.accepted:
            sol = dataclasses.replace(sol, status="almost_optimal", raw_status="almost_optimal")
        return sol

    monkeypatch.setattr(ctrl, "_attempt", attempt)


def test_an_almost_optimal_answer_is_applied_recorded_and_not_retried(dm, monkeypatch):
    """The record's status is the applied answer's (not the literal "optimal"); an accepted almost_optimal
    answer is neither retried nor reported as a failure."""
    ctrl = RCMHHC(dm, rho_f=RHO_F)
    ctrl.reset(np.zeros(8))
    _as_almost(monkeypatch, ctrl, {1})
    calls = []
    real = ctrl._attempt

    def counted(x, sigma, ck, solver, *args, **kw):
        calls.append(solver)
        return real(x, sigma, ck, solver, *args, **kw)

    monkeypatch.setattr(ctrl, "_attempt", counted)
    recs = []
    for x in (np.zeros(8), X1, X1 * 0.9):
        calls.clear()
        n = len(ctrl.history)
        K, rec = ctrl.step(x)
        recs.append((rec, list(calls)))
        assert np.all(np.isfinite(K)) and rec.verified and not rec.fallback
        applied = [h for h in ctrl.history[n:] if h.accepted][0]
        assert rec.status == applied.status in ("optimal", "almost_optimal")  # (the solver may answer so itself)
    r1, c1 = recs[1]
    assert r1.status == "almost_optimal"
    assert r1.retries == 0 and c1 == [ctrl.solver] and "almost" not in r1.message and not r1.truncated
    assert np.isfinite(r1.gap) and r1.solver == "ipm" and r1.certified


def test_rchc_records_its_solution_status(dm, monkeypatch):
    from fjms.controllers import RCHC

    ctrl = RCHC(dm, rho_f=RHO_F)
    res = ctrl.solve()
    ctrl.reset(np.zeros(8))
    _, rec0 = ctrl.step(np.zeros(8))
    _, rec1 = ctrl.step(X1)
    assert rec0.status == res.status == "optimal" and rec1.status == "fixed"
    import dataclasses

    monkeypatch.setattr(ctrl, "_result", dataclasses.replace(res, status="almost_optimal"))
    ctrl.reset(np.zeros(8))
    _, rec0 = ctrl.step(np.zeros(8))
    assert rec0.status == "almost_optimal" and rec0.verified
