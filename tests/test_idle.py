"""RCMHHC.idle (fjms.controllers.idle): work between samples under a deadline (issue 15), and run_realtime's call.

A step that must raise σ under a deadline solves σ_fb first; σ = 0 is left to ``idle(until)``, which solves the
sample's σ = 0 problem in the time before ``until`` and keeps a certificate it finds. The next step tries that
certificate on its own data first (no solve) and, where it proves σ = 0 infeasible, solves σ_fb alone. After a
σ = 0 step, ``idle`` re-anchors the warm start: that sample's problem cold in coordinates from its N.

The runs here are the paper scenario's first samples (σ > 0 from k = 3) closed on the Rust plant without a clock
(:func:`fjms.closed_loop.run`), with ``idle`` given a generous ``until`` (0.5 s: a solve to the tolerances on any
machine of our kind), so that what idle decides does not depend on the machine's speed. No test asserts a duration.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from fjms import closed_loop, conic, controllers
from fjms.closed_loop import Scenario
from fjms.closed_loop import realtime as rt
from fjms.controllers import idle as _idle
from fjms.errors import ParameterError
from fjms.model import lft_model
from fjms.params import Params

SCEN = Scenario(steps=12, w_windows=((0, 11, 1.0),), stiffness=((0, 0.8, 0.8),))  # the paper run's first 12 samples: σ > 0 from k = 3
GENEROUS = 0.5  # s given to idle after each step


@pytest.fixture(scope="module")
def dm():
    return lft_model(params=Params(), W=(0.2, 0.2), disturbance=SCEN.disturbance).discretize(SCEN.Ts)


def _ctrl(dm, **kw):
    kw.setdefault("deadline", 0.5)  # generous: no solve is cut short by the clock
    return controllers.RCMHHC(dm, rho_f=SCEN.rho_f, chi1=SCEN.chi1, chi2=SCEN.chi2,
                              constraint_mode=SCEN.constraint_mode, form="reduced", **kw)


class _WithIdle:
    """The controller, and after each step ``idle(now + GENEROUS)``; what each idle call returned, and the
    history's length before each step (to read a step's own solves)."""

    def __init__(self, ctrl) -> None:
        self.ctrl, self.idled, self.n0 = ctrl, [], []

    def reset(self, x0) -> None:
        self.ctrl.reset(x0)

    def step(self, x):
        self.n0.append(len(self.ctrl.history))
        out = self.ctrl.step(x)
        self.idled.append(self.ctrl.idle(time.perf_counter() + GENEROUS))
        return out

    def __getattr__(self, name):
        return getattr(self.ctrl, name)


@pytest.fixture(scope="module")
def idle_run(dm):
    w = _WithIdle(_ctrl(dm))
    res = closed_loop.run(w, SCEN)
    return w, res


def _own(w: _WithIdle, hist: list, k: int) -> list:
    """Step k's own solves (without the idle solve after it)."""
    end = w.n0[k + 1] if k + 1 < len(w.n0) else len(hist)
    return hist[w.n0[k]:end - int(w.idled[k])]


def test_idle_decides_sigma0_and_the_next_step_settles_it_by_the_certificate(idle_run):
    w, res = idle_run
    recs, hist = res.records, w.ctrl.history
    assert all(r.verified and not r.fallback for r in recs)
    sig = [k for k, r in enumerate(recs) if r.sigma > 0]
    assert sig and sig[0] <= 4, [r.sigma for r in recs]
    # idle ran after every step from k = 1: σ = 0 after a σ > 0 step, the re-anchoring after a σ = 0 step
    assert all(w.idled[1:]) and not w.idled[0], w.idled
    by_cert = 0
    for k in range(2, len(recs)):
        if recs[k - 1].sigma == 0:
            assert "between samples after k=" + str(k - 1) + ": warm start re-anchored on N" in recs[k].message
            continue
        note = recs[k].message.split("; ")[0]
        # the previous sample's idle solve is named in this step's record
        assert note.startswith(f"between samples after k={k - 1}: sigma=0 "), recs[k].message
        own = _own(w, hist, k)
        if "feasible (not applied" in note:
            continue  # σ = 0 was feasible a sample ago: this step may solve it after σ_fb
        # σ = 0 was left to idle: at most the certificate's check and σ_fb's solve here, never a σ = 0 solve
        assert own[-1].accepted and len(own) <= 2, [(s.status, s.message) for s in own]
        if len(own) == 2:
            assert own[0].iterations == 0
            assert own[0].status == "infeasible" or own[0].raw_status == "not_decided", own[0].message
        if "certified infeasible" in note and own[0].status == "infeasible":
            # the kept certificate settled σ = 0 without a solve; σ_fb alone was solved
            assert "previous certificate, projected" in own[0].message
            assert recs[k].infeasible == 1
            by_cert += 1
    assert by_cert >= 2, [r.message for r in recs]


def test_idle_solves_are_recorded_and_nothing_is_applied_from_them(idle_run):
    w, res = idle_run
    recs, hist = res.records, w.ctrl.history
    idle_solves = [s for k in range(len(recs) - 1) if w.idled[k]
                   for s in hist[w.n0[k + 1] - 1:w.n0[k + 1]]]
    assert len(idle_solves) == sum(w.idled[:-1])
    # each is a σ = 0 solve of the sample before: certified, answered (not applied), or cut short
    assert all(s.status in ("infeasible", "optimal", "almost_optimal", "truncated", "unverified", "unknown")
               for s in idle_solves)
    assert any(s.status == "infeasible" and s.iterations > 0 for s in idle_solves)


def test_idle_leaves_the_steps_warm_points_as_they_were(dm):
    ctrl = _ctrl(dm)
    res = closed_loop.run(ctrl, SCEN.replace(steps=8, w_windows=((0, 7, 1.0),)))  # σ > 0 at the last step
    assert res.records[-1].sigma > 0
    w = ctrl._warm
    before = (dict(w.points), w.coords, w.pending)
    n = len(ctrl.history)
    assert ctrl.idle(time.perf_counter() + GENEROUS)
    assert len(ctrl.history) == n + 1
    assert w.coords is before[1] and w.pending is before[2]
    assert w.points.keys() == before[0].keys() and all(w.points[k] is before[0][k] for k in before[0])
    assert w.time_limit is None and not w.certificate_only


def test_idle_does_nothing_without_a_question_a_deadline_or_time(dm):
    ctrl = _ctrl(dm)
    ctrl.reset(SCEN.x0)
    n = len(ctrl.history)
    assert not ctrl.idle(time.perf_counter() + GENEROUS)  # nothing asked yet
    assert len(ctrl.history) == n
    ctrl.step(np.asarray(SCEN.x0, dtype=float))
    assert not ctrl.idle(time.perf_counter() + GENEROUS)  # k = 0: no (56), nothing to re-anchor on
    ctrl.step(np.asarray(SCEN.x0, dtype=float))
    assert ctrl.idle(time.perf_counter() + GENEROUS)  # the re-anchoring after a σ = 0 step
    assert not ctrl.idle(time.perf_counter() + GENEROUS)  # done: nothing left until the next step
    free = _ctrl(dm, deadline=None)
    res = closed_loop.run(free, SCEN.replace(steps=8, w_windows=((0, 7, 1.0),)))
    assert res.records[-1].sigma > 0
    assert not free.idle(time.perf_counter() + GENEROUS)  # no deadline: every step decides σ = 0 itself
    late = _ctrl(dm)
    res = closed_loop.run(late, SCEN.replace(steps=8, w_windows=((0, 7, 1.0),)))
    assert res.records[-1].sigma > 0
    n = len(late.history)
    assert not late.idle(time.perf_counter() - 1.0)  # the next sample is due already: no time
    assert len(late.history) == n


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "1.0", True, [1.0], None])
def test_bad_until_is_named(dm, bad):
    ctrl = _ctrl(dm)
    with pytest.raises(ParameterError, match="until"):
        ctrl.idle(bad)


class _CappedIdle:
    """While installed, the solves inside ``ctrl.idle`` stop after 3 iterations as at a time limit (status
    ``max_time`` with the iterate to go on from, as the solver returns it there); their start points and
    solutions are recorded."""

    def __init__(self, monkeypatch, ctrl) -> None:
        self.starts, self.ends, self.inside = [], [], False
        real, real_idle = conic.ConicSolver.solve_data, ctrl.idle

        def solve_data(solver, q, data, b, warm_start=None, **st):
            if self.inside:
                st = {**st, "max_iter": 3}
                st.pop("time_limit", None)
            sol = real(solver, q, data, b, warm_start=warm_start, **st)
            if self.inside:
                self.starts.append(warm_start)
                if sol.status == "max_iterations":  # what the solver returns at its time limit
                    snap = conic.WarmPoint(sol.x.copy(), sol.s.copy(), sol.z.copy(), 1.0, sol.kappa / sol.tau)
                    sol = dataclasses.replace(sol, status="max_time", snapshot=snap)
                self.ends.append(sol)
            return sol

        def idle(until):
            self.inside = True
            try:
                return real_idle(until)
            finally:
                self.inside = False

        ctrl.idle = idle
        monkeypatch.setattr(conic.ConicSolver, "solve_data", solve_data)


def test_an_idle_solve_cut_short_goes_on_from_its_iterate_at_the_next_sample(dm, monkeypatch):
    """Idle solves limited to 3 iterations (as a short time between samples would): each one cut short
    starts the next idle solve from its last iterate, so that their iterations add up to a decision."""
    ctrl = _ctrl(dm)
    cap = _CappedIdle(monkeypatch, ctrl)
    w = _WithIdle(ctrl)
    closed_loop.run(w, SCEN.replace(steps=8, w_windows=((0, 7, 1.0),)))
    starts, ends = cap.starts, cap.ends
    cut = [i for i, s in enumerate(ends) if s.status == "max_time"]
    assert cut, [s.status for s in ends]
    follows = [i for i in cut if i + 1 < len(starts)]
    assert follows
    # the solve after a cut-short one starts from that one's snapshot (not from the step's kept point)
    assert any(starts[i + 1] is ends[i].snapshot for i in follows)


class _Idler:
    """A controller whose idle() records ``until`` and the clock when called."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, float]] = []
        self.deadline = None

    def reset(self, x0) -> None:
        pass

    def step(self, x):
        from fjms.controllers import StepRecord

        return np.zeros((2, 8)), StepRecord(lam=1.0, rho=10.0, sigma=0.0, solver="stub", status="optimal",
                                            iterations=0, solve_time=0.0, min_eig=0.0, verified=True,
                                            fallback=False, certified=True, ellipsoid=0.0)

    def idle(self, until: float) -> bool:
        self.calls.append((until, time.perf_counter()))
        return False


def test_run_realtime_calls_idle_with_each_samples_due_instant():
    Ts = 0.02
    ctrl = _Idler()
    closed_loop.run_realtime(ctrl, Scenario(steps=6, Ts=Ts, w_windows=((0, 3, 1.0),), stiffness=((0, 1.0, 1.0),)))
    # before every sample but the first (the clock starts there), with the instant that sample is due
    assert 1 <= len(ctrl.calls) <= 5
    dues = np.array([u for u, _ in ctrl.calls])
    periods = np.diff(dues) / Ts  # whole periods apart (a sample taken late gets no call)
    assert np.allclose(periods, np.round(periods), atol=1e-6) and np.all(periods > 0.5)
    assert all(now < until for until, now in ctrl.calls)


def test_a_controller_without_idle_is_paced_as_before():
    assert rt._idle_hook(object()) is None
    ns = type("NS", (), {"idle": 3})()
    assert rt._idle_hook(ns) is None  # not callable: not a hook


def test_idle_re_anchors_the_warm_start_on_the_last_answers_N(dm):
    ctrl = _ctrl(dm)
    ctrl.reset(SCEN.x0)
    x = np.asarray(SCEN.x0, dtype=float)
    ctrl.step(x)
    assert not ctrl.idle(time.perf_counter() + GENEROUS)  # k = 0's problem has no (56): not re-anchored on
    _, r0 = ctrl.step(x)
    assert r0.sigma == 0 and not r0.truncated
    old = ctrl._warm.coords
    assert old is not None and old.source != "anchor"
    assert ctrl.idle(time.perf_counter() + GENEROUS)
    w = ctrl._warm
    assert w.coords is not old and w.coords.source == "anchor" and w.points and w.pending is None
    # the coordinates are chol(N_0) of the applied answer (Coordinates.from_N), and the next step starts in them
    L = w.coords.L
    assert np.allclose(L @ L.T, ctrl.prev["N"], rtol=1e-6, atol=1e-12 * np.abs(ctrl.prev["N"]).max())
    n = len(ctrl.history)
    _, r1 = ctrl.step(x)
    assert r1.verified and r1.warm and not r1.fallback
    assert "between samples after k=1: warm start re-anchored on N" in r1.message
    assert ctrl.history[n].coordinates is w.coords or ctrl.history[n].coordinates.source == "anchor"


def test_a_re_anchoring_cut_short_keeps_the_steps_warm_start_and_goes_on(dm, monkeypatch):
    ctrl = _ctrl(dm)
    ctrl.reset(SCEN.x0)
    cap = _CappedIdle(monkeypatch, ctrl)
    x = np.asarray(SCEN.x0, dtype=float)
    ctrl.step(x)  # k = 0: nothing to re-anchor on
    for k in range(3):
        ctrl.step(x)
        w = ctrl._warm
        before = (dict(w.points), w.coords)
        assert ctrl.idle(time.perf_counter() + GENEROUS)
        assert "re-anchoring on N cut short" in ctrl._idle_note
        assert w.coords is before[1] and all(w.points[key] is p for key, p in before[0].items())
    starts, ends = cap.starts, cap.ends
    assert starts[0] is None  # the first re-anchoring solve is cold, in the new coordinates
    assert starts[1] is ends[0].snapshot and starts[2] is ends[1].snapshot  # then it goes on from its iterate


def test_a_re_anchoring_solve_keeps_the_sigma0_certificate(dm):
    ctrl = _ctrl(dm)
    res = closed_loop.run(ctrl, SCEN.replace(steps=8, w_windows=((0, 7, 1.0),)))  # σ > 0 at the last step
    assert ctrl.idle(time.perf_counter() + GENEROUS) and "certified infeasible" in ctrl._idle_note
    kept = {key: z for key, z in ctrl._warm.certificates.items() if key[1] == 0.0}
    assert kept
    # sample 2 (σ = 0, with (56)) re-anchored on: its problem is feasible, so a σ = 0 certificate tried there
    # would fail and be dropped
    r2 = res.records[2]
    assert r2.sigma == 0 and np.isfinite(r2.ck)
    N2 = next(s.N for s in ctrl.history if s.accepted and abs(s.rho - r2.rho) <= 1e-12 * max(1.0, r2.rho))
    assert _idle._idle_anchor(ctrl, (res.x[2], r2.ck, N2, 2), GENEROUS)
    assert "re-anchored" in ctrl._idle_note
    assert {key: z for key, z in ctrl._warm.certificates.items() if key[1] == 0.0}.keys() == kept.keys()
