"""The deadline cannot lock up (issue 15 item 1): RCMHHC's reserve, its decay and ceiling, the least
budget of a step's first solve, the warm-up of ``reset`` and the fallback message that names the phase.

Phases are made slow with ``time.sleep`` in the set-data, solve and verify phases of the real solve
path, so that what the controller measures is known from below (a sleep of S lasts at least S).
Assertions are on what the controller records (its attempts, its reserve, its own step time against
its own deadline), with deadlines 10-30 times a loaded machine's step, so that a noisy 2-core
machine does not make them flaky.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import re
import time

import numpy as np
import pytest

from fjms import controllers, lmi
from fjms.controllers import (MIN_SOLVE_FRACTION, RESERVE_CAP_FRACTION, RESERVE_DECAY, RESERVE_FLOOR_FRACTION,
                              RESERVE_MARGIN, RESERVE_WINDOW, SEED_STEPS, RCMHHC)
from fjms.errors import ParameterError
from fjms.lmi import formulation
from fjms.lmi.backends import feasible_start as fs
from fjms.lmi.backends import ipm as ipm_backend
from fjms.lmi.backends.base import RawSolution
from fjms.model import lft_model

lsolve = importlib.import_module("fjms.lmi.solve")  # the module (fjms.lmi exports no name "solve")

RHO_F = 10.0
X1 = np.array([0.004, 0.03, -0.002, 0.01, 0.004, 0.03, -0.002, 0.01])
#: the states of a short run: small, slowly shrinking (every one has a verified optimum at σ = 0 or σ_fb)
XS = [X1 * 0.9**j for j in range(12)]


@pytest.fixture(scope="module")
def dm():
    return lft_model(disturbance="link_rate").discretize(0.01)


# --------------------------------------------------------------------------------------------- helpers
class _Slow:
    """Sleeps ``seconds`` in one phase while ``on``: ``"set data"`` (HinfSDP.set_data, after the budget
    is set and before the solver starts), ``"solve"`` (inside the solver call, between the backend's
    time stamps) or ``"verify"`` (lmi.verify, after the solver returned)."""

    def __init__(self, monkeypatch, phase: str, seconds: float, refuse: bool = False) -> None:
        self.on, self.seconds, self.refuse = False, seconds, refuse
        if phase == "set data":
            real_set = formulation.HinfSDP.set_data

            def set_data(sdp, *a, **kw):
                self._nap()
                return real_set(sdp, *a, **kw)

            monkeypatch.setattr(formulation.HinfSDP, "set_data", set_data)
        elif phase == "solve":
            real_ws = ipm_backend._workspace
            outer = self

            class _Proxy:
                def __init__(self, ws):
                    self._ws = ws

                def solve_data(self, *a, **kw):
                    outer._nap()
                    return self._ws.solve_data(*a, **kw)

                def __getattr__(self, name):
                    return getattr(self._ws, name)

            monkeypatch.setattr(ipm_backend, "_workspace", lambda comp, A, cones: _Proxy(real_ws(comp, A, cones)))
        elif phase != "verify":
            raise AssertionError(phase)
        real_verify = lsolve.verify
        slow_verify = phase == "verify"

        def verify(*a, **kw):
            if slow_verify:
                self._nap()
            ver = real_verify(*a, **kw)
            if self.on and self.refuse:
                ver = dataclasses.replace(ver, passed=False, reasons=("refused by the test",))
            return ver

        monkeypatch.setattr(lsolve, "verify", verify)

    def _nap(self) -> None:
        if self.on:
            time.sleep(self.seconds)


def _solved(ctrl: RCMHHC) -> bool:
    """The last step called the solver at least once (a solve was attempted)."""
    return any(ph.solved for _, ph in ctrl.last_phases)


# ---------------------------------------------------------------------------------- the reserve itself
def test_reserve_is_capped_decays_to_the_floor_and_forgets_a_slow_window():
    D = 0.008
    cap, floor = RESERVE_CAP_FRACTION * D, RESERVE_FLOOR_FRACTION * D
    r = controllers._Reserve()
    assert r.value(D) == cap  # nothing measured: the ceiling
    r.update(100.0 * D, D)  # far over the deadline (a compile, a stall): remembered as the ceiling
    assert r.value(D) == cap
    values = []
    for n in range(1, 8):
        r.update(None, D)  # a step that measured nothing
        values.append(r.value(D))
        assert values[-1] == pytest.approx(max(floor, cap * RESERVE_DECAY**n))
    assert values == sorted(values, reverse=True) and values[-1] == floor
    # from the ceiling to the floor in log(cap / floor) / log(1 / decay) steps, rounded up
    n_floor = math.ceil(math.log(RESERVE_CAP_FRACTION / RESERVE_FLOOR_FRACTION) / math.log(1.0 / RESERVE_DECAY))
    assert values.index(floor) == n_floor - 1 <= 4
    r.update(10.0 * D, D)
    assert r.value(D) == cap
    fast = 0.1 * D
    for j in range(RESERVE_WINDOW):
        r.update(fast, D)
        assert (r.value(D) == cap) == (j < RESERVE_WINDOW - 1)  # the slow one is remembered this long
    assert r.value(D) == pytest.approx(max(floor, RESERVE_MARGIN * fast))
    r.update(float("nan"), D)  # no usable measurement: decays
    assert r.value(D) == pytest.approx(max(floor, RESERVE_MARGIN * fast * RESERVE_DECAY))
    r.clear()
    assert r.value(D) == cap
    assert 0.0 < RESERVE_FLOOR_FRACTION < MIN_SOLVE_FRACTION < RESERVE_CAP_FRACTION < 1.0


def test_without_a_deadline_the_reserve_is_zero(dm):
    ctrl = RCMHHC(dm, rho_f=RHO_F)
    assert ctrl.deadline_reserve == 0.0


# ------------------------------------------------------------------------------------ the least budget
def test_every_step_solves_with_the_least_budget_whatever_the_reserve_says(dm, monkeypatch):
    """A reserve larger than the deadline (what locked the controller up): each step still makes its first
    solve, with a time limit of MIN_SOLVE_FRACTION of the deadline, and tries nothing after it."""
    D = 0.4
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=D)
    ctrl.reset(np.zeros(8))
    monkeypatch.setattr(RCMHHC, "deadline_reserve", property(lambda self: 10.0 * self.deadline))
    limits: list[float] = []
    real = lmi.BACKENDS["ipm"]

    def seen(sdp, solver, solver_opts, warm=None):
        limits.append(warm.time_limit)
        return real(sdp, solver, solver_opts, warm=warm)

    monkeypatch.setitem(lmi.BACKENDS, "ipm", seen)
    for x in XS[:4]:
        limits.clear()
        K, rec = ctrl.step(x)
        assert rec.solves >= 1 and _solved(ctrl), rec.message
        assert limits and limits[0] == pytest.approx(MIN_SOLVE_FRACTION * D)
        assert len(ctrl.last_phases) == 1  # no time for a second σ
        assert np.all(np.isfinite(K)) and rec.verified
        if rec.fallback:
            assert "reached before" in rec.message and "most in" in rec.message


# ------------------------------------------------------------------------------------- slow, then fast
@pytest.mark.parametrize("phase", ["set data", "verify"])
def test_slow_phases_then_fast_again_recover_within_the_window(dm, monkeypatch, phase):
    """Two steps whose set-data (or verify) phase takes longer than the deadline, then normal ones: the slow
    steps still solve (the reserve stops at its ceiling), and after RESERVE_WINDOW fast steps the reserve is
    the fast steps' again and no step falls back. Before issue 15 the reserve stayed above the deadline and
    every later step fell back without a solve."""
    D, SLOW, N_SLOW = 0.6, 0.7, 2
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=D)
    ctrl.reset(np.zeros(8))
    assert ctrl.deadline_reserve < RESERVE_CAP_FRACTION * D  # measured by the warm-up, far below the ceiling
    slow = _Slow(monkeypatch, phase, SLOW)
    reserves, recs = [], []
    for j, x in enumerate(XS[: N_SLOW + RESERVE_WINDOW + 3]):
        slow.on = j < N_SLOW
        K, rec = ctrl.step(x)
        assert np.all(np.isfinite(K)) and rec.verified
        assert rec.solves >= 1 and _solved(ctrl), (j, rec.message)  # every step solves
        assert "reached before sigma=0" not in rec.message
        reserves.append(ctrl.deadline_reserve)
        recs.append(rec)
    cap = RESERVE_CAP_FRACTION * D
    assert all(r <= cap for r in reserves)
    assert reserves[:N_SLOW] == [cap] * N_SLOW  # 1.25 x (> SLOW) is over the ceiling
    assert reserves[N_SLOW + RESERVE_WINDOW - 2] == cap  # the last slow step still in the window
    recovered = reserves[N_SLOW + RESERVE_WINDOW - 1:]
    assert all(r < RESERVE_MARGIN * SLOW and r < cap for r in recovered), reserves
    # recovered: the solver has its budget back, nothing falls back
    assert not any(rec.fallback for rec in recs[N_SLOW + RESERVE_WINDOW:]), [r.message for r in recs]


def test_a_slow_solve_does_not_raise_the_reserve(dm, monkeypatch):
    """The reserve is measured from the phases around the solve only: a solver call made 0.3 s slower
    leaves it where the fast steps put it."""
    D = 0.6
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=D)
    ctrl.reset(np.zeros(8))
    slow = _Slow(monkeypatch, "solve", 0.3)
    slow.on = True
    for x in XS[:3]:
        _, rec = ctrl.step(x)
        assert _solved(ctrl) and max(ph.solve for _, ph in ctrl.last_phases) >= 0.3
        assert ctrl.deadline_reserve < RESERVE_MARGIN * 0.3 and ctrl.deadline_reserve < RESERVE_CAP_FRACTION * D


# ----------------------------------------------------------------------------- the warm-up and k = 0, 1
def test_first_timed_steps_pay_no_first_call_cost(monkeypatch):
    """A fresh model and no compiled problem in the process: reset compiles, builds the work spaces and
    measures the reserve; steps k = 0 and 1 then solve within the deadline by the controller's own clock,
    with no fallback and a reserve below the ceiling (a compile in a timed step takes seconds)."""
    monkeypatch.setattr(formulation, "_SDP_CACHE", {})
    fresh = lft_model(disturbance="link_rate").discretize(0.01)
    D = 1.0
    ctrl = RCMHHC(fresh, rho_f=RHO_F, deadline=D)
    ctrl.reset(XS[0])
    assert len(ctrl._reserve.kept) == 1 and ctrl.deadline_reserve < RESERVE_CAP_FRACTION * D
    assert SEED_STEPS >= 3
    for k, x in enumerate(XS[:2]):
        _, rec = ctrl.step(x)
        assert rec.k == k and not rec.fallback and not rec.truncated and rec.warm, rec.message
        assert _solved(ctrl) and ctrl.last_step_time <= D
        assert ctrl.deadline_reserve < RESERVE_CAP_FRACTION * D


def test_a_cold_controller_with_a_deadline_is_measured_too(dm):
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1.0, warm_start=False)
    ctrl.reset(XS[0])
    assert len(ctrl._reserve.kept) == 1 and ctrl.deadline_reserve < RESERVE_CAP_FRACTION
    _, rec = ctrl.step(XS[0])
    assert not rec.fallback and not rec.warm and _solved(ctrl)


# ------------------------------------------------------------------------------- the fallback's message
@pytest.mark.parametrize("phase", ["set data", "solve", "verify"])
def test_a_fallback_names_the_phase_that_used_the_time(dm, monkeypatch, phase):
    """The solve's answer is cut short and refused by verification, and one phase takes 0.3 s of a 0.2 s
    deadline: no time for σ = 1, the fallback's message names that phase with its milliseconds."""
    D, SLOW = 0.2, 0.3
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=D)
    ctrl.reset(np.zeros(8))
    real = lmi.BACKENDS["ipm"]

    def cut_short(sdp, solver, solver_opts, warm=None):  # one stage only: a truncated answer ends the attempt
        raw = real(sdp, solver, solver_opts, warm=warm)
        if raw.status not in ("optimal", "almost_optimal"):
            return raw
        return RawSolution("truncated", "max_time", raw.solver, raw.values, raw.iterations, raw.solve_time,
                           "cut short", warm=raw.warm, gap=raw.gap)

    monkeypatch.setitem(lmi.BACKENDS, "ipm", cut_short)
    slow = _Slow(monkeypatch, phase, SLOW, refuse=True)
    slow.on = True
    K, rec = ctrl.step(X1)
    assert rec.fallback and rec.certified and rec.verified and np.all(np.isfinite(K))
    assert "deadline 0.2 s reached before sigma=1" in rec.message
    assert f"most in {phase} (sigma=0)" in rec.message, rec.message
    m = re.search(rf"sigma=0: [^;)]*?{phase} (\d+\.\d) ms", rec.message)
    assert m is not None and float(m.group(1)) >= 1e3 * SLOW, rec.message
    assert "reserve" in rec.message and "ms used" in rec.message


# ------------------------------------------------------------------------------ the deadline's margin
def _warm_bench():
    """benches/warm_bench.py as a module (its iteration budget cuts solves like a deadline, without a clock)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "benches" / "warm_bench.py"
    spec = importlib.util.spec_from_file_location("_warm_bench", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_tightened_holds_every_block_inside_by_the_margin():
    """b − m‖S_i‖_F on the diagonal of each PSD block (positions found by walking the column-wise upper
    triangle, not by the formula under test; ‖S_i‖_F of the block built entry by entry), b_j − m|s_j| on
    non-negative rows, nothing else; b unchanged."""
    rng = np.random.default_rng(3)
    cones = [("l", 3), ("s", 4), ("l", 1), ("s", 2)]
    m = 3 + 10 + 1 + 3
    b, s = rng.normal(size=m), rng.normal(size=m)
    b0, margin = b.copy(), 1e-3
    out = ipm_backend._tightened(b, cones, s, margin)
    assert np.array_equal(b, b0)
    want = np.zeros(m)
    off = 0
    for kind, k in cones:
        if kind == "l":
            want[off:off + k] = margin * np.abs(s[off:off + k])
            off += k
            continue
        d = k * (k + 1) // 2
        S, diag, idx = np.zeros((k, k)), [], off
        for j in range(k):
            for i in range(j + 1):
                S[i, j] = S[j, i] = s[idx] if i == j else s[idx] / np.sqrt(2.0)
                if i == j:
                    diag.append(idx)
                idx += 1
        want[diag] = margin * np.linalg.norm(S, "fro")
        off += d
    np.testing.assert_allclose(b - out, want, rtol=1e-12, atol=0.0)
    assert np.array_equal(ipm_backend._tightened(b, cones, s, 0.0), b)
    s[3:13] = 1e200  # the first PSD block's slack overflows when squared: that block is left as it is
    out = ipm_backend._tightened(b, cones, s, margin)
    assert np.all(np.isfinite(out)) and np.array_equal(out[3:13], b[3:13])


def _budget_run(dm, margin, n_iter, feasible_start=True):
    """XS under a deadline of ``n_iter`` solver iterations a step (benches/warm_bench.py --budget): records, history.
    The feasible start is chosen from ``n_iter`` as the controller chooses it from its time per iteration."""
    bench = _warm_bench()
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1.0, deadline_margin=margin, feasible_start=feasible_start)
    ctrl.reset(XS[0])
    recs = []
    with bench._IterationBudget(n_iter) as budget, bench._counted_choice(n_iter):
        for x in XS:
            budget.new_step()
            recs.append(ctrl.step(x)[1])
    return recs, ctrl.history


def test_the_deadline_margin_lets_cut_short_iterates_pass_verification(dm):
    """A deadline that leaves a few iterations a step (counted, not timed): held 3e-7 inside the cones, the
    cut-short iterates pass lmi.verify and are applied; on the problem as formulated they sit just outside
    the active LMIs and fewer (here: none) pass. Every applied answer is verified either way."""
    plain, _ = _budget_run(dm, 0.0, 3, feasible_start=False)
    held, history = _budget_run(dm, controllers.DEADLINE_MARGIN, 3, feasible_start=False)
    assert all(r.verified for r in plain + held)
    n_plain, n_held = sum(r.truncated for r in plain), sum(r.truncated for r in held)
    assert n_held > n_plain, (n_plain, n_held)
    assert sum(r.fallback for r in held) < sum(r.fallback for r in plain)
    assert any("cones held 3e-07 inside (deadline)" in h.message for h in history)
    assert all("cones held 3e-07 inside (deadline)" in r.message for r in held if r.truncated)  # the record says so


@pytest.mark.parametrize("feasible_start, n_iter", [(True, 6), (False, 100), (True, 100)])
def test_a_margin_that_empties_the_problem_does_not_lock_the_run_into_fallbacks(dm, feasible_start, n_iter):
    """Held 1e-5 inside its cones (an allowed margin) the per-step problems of XS's states have no point
    (from k = 0 or k = 3 on): (56) leaves ρ less room than the margin of (55) asks. A fallback keeps H_{k-1} and h_{k-1},
    so that repeated at every later step (a paced paper run at the default margin once fell back at
    147 of 150 steps that way; before this fix this test's runs fell back at 9 and 12 of 12). Now a
    feasible start of the problem as formulated is made where none inside the held cones exists, and a
    problem certified empty only as held is solved as formulated in the time left; either says so. With 100
    iterations the controller starts as usual (FEASIBLE_START_BELOW) until a held problem is found empty, and
    feasibly for FEASIBLE_START_AFTER steps after it, which find it out without a solve."""
    recs, _ = _budget_run(dm, 1e-5, n_iter, feasible_start=feasible_start)
    assert all(r.verified for r in recs) and not any(r.fallback for r in recs), [r.k for r in recs if r.fallback]
    plain = not feasible_start or n_iter >= controllers.FEASIBLE_START_BELOW
    note = "held inside, empty after" if plain else "cones not held inside (deadline)"
    assert sum(note in r.message for r in recs) >= (1 if feasible_start else 3)
    if feasible_start and plain:
        k = next(r.k for r in recs if note in r.message)
        after = recs[k + 1:k + 1 + controllers.FEASIBLE_START_AFTER]
        assert after and all("cones not held inside (deadline)" in r.message for r in after), [r.message for r in after]


def _smat(v, k):
    """The symmetric k x k matrix of an svec (upper triangle by columns, off-diagonals x sqrt(2)): the
    test's own map, not the package's."""
    S = np.zeros((k, k))
    iu = np.triu_indices(k)
    order = np.lexsort((iu[0], iu[1]))  # column by column
    r, c = iu[0][order], iu[1][order]
    S[r, c] = v
    S[c, r] = v
    off = r != c
    S[r[off], c[off]] /= np.sqrt(2.0)
    S[c[off], r[off]] /= np.sqrt(2.0)
    return S


def _min_eigs(s, cones):
    """Per cone block: min entry (orthant) or min eigenvalue / Frobenius norm (PSD), by numpy's eigvalsh."""
    out = []
    for kind, k, lo, hi in fs._blocks(cones):
        v = s[lo:hi]
        out.append(v.min() if kind == "l" else np.linalg.eigvalsh(_smat(v, k))[0] / max(np.linalg.norm(v), 1e-300))
    return np.array(out)


def test_a_feasible_start_makes_cut_short_iterates_feasible_points(dm, monkeypatch):
    """RCMHHC(feasible_start=True), the default: under a deadline each warm solve starts from a point with
    A x0 + s0 = b exactly and s0 inside the cones (the kept point blended with the interior point that
    reset's warm-up found, ρ moved inside its interval). Every iterate from there is a feasible point:
    checked on the solver's own iterates after 1-4 iterations, by numpy's eigenvalues. With 2 iterations
    a step (counted, not timed) fewer steps fall back than from the usual warm start, and every applied
    answer is verified."""
    seen = []
    real = fs.feasible_start

    def spy(ws, cd, b, cones, start, interior, blend):
        out = real(ws, cd, b, cones, start, interior, blend)
        if out is not None and len(seen) < 3:
            seen.append((cd, b, cones, out[0], blend))
        return out

    monkeypatch.setattr(fs, "feasible_start", spy)
    plain, _ = _budget_run(dm, controllers.DEADLINE_MARGIN, 2, feasible_start=False)
    feas, history = _budget_run(dm, controllers.DEADLINE_MARGIN, 2)
    assert all(r.verified for r in plain + feas)
    assert sum(r.fallback for r in feas) < sum(r.fallback for r in plain), (
        sum(r.fallback for r in plain), sum(r.fallback for r in feas))
    assert any(r.truncated and "feasible start (theta=" in r.message for r in feas)  # the record says so
    assert seen, "no feasible start was made"
    from fjms import conic

    for cd, b, cones, wp, blend in seen:
        e = fs._blend_unit_s(cones, b)
        x0, s0 = blend * wp.x, blend * wp.s + (1.0 - blend) * e  # what the solver starts from
        scale = 1.0 + np.abs(b).max()
        assert np.abs(cd.A @ x0 + s0 - b).max() <= 1e-12 * scale
        assert (_min_eigs(s0, cones) > 0.0).all()
        ws = conic.ConicSolver(cd.A, cones)
        for k in range(1, 5):
            sol = ws.solve_data(cd.q, cd.A_data, b, warm_start=wp, max_iter=k)
            assert sol.warm
            slack = b - cd.A @ sol.x
            assert np.abs(slack - sol.s).max() <= 1e-9 * scale, k  # A x + s = b, to rounding
            # inside the cones, up to rounding: the iterate is a feasible point, not a near one
            for kind, size, lo, hi in fs._blocks(cones):
                v = slack[lo:hi]
                if kind == "l":
                    assert v.min() >= -1e-12 * scale, k
                else:
                    assert np.linalg.eigvalsh(_smat(v, size))[0] >= -1e-12 * np.linalg.norm(v), k


def test_a_cut_short_solve_that_did_not_start_feasible_keeps_the_last_point(dm, monkeypatch):
    """Where a feasible start could be made (an interior point is kept), an iterate cut short from the usual
    warm start (no blend was inside the cones) is not kept as the next start: it lies outside (53)-(54), so
    the next blend would be too. The point kept before it stays; with feasible_start=False the cut-short
    iterate is kept, as ever."""
    bench = _warm_bench()
    for feasible in (True, False):
        ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1.0, feasible_start=feasible)
        ctrl.reset(XS[0])
        with bench._IterationBudget(4) as budget, bench._counted_choice(4):
            for x in XS[:2]:
                budget.new_step()
                ctrl.step(x)
            monkeypatch.setattr(fs, "feasible_start", lambda *a: None)  # no blend inside the cones
            before = {k: v[1] for k, v in ctrl._warm.points.items()}
            budget.new_step()
            n0 = len(ctrl.history)
            ctrl.step(XS[2])
            monkeypatch.undo()
        cut = [h for h in ctrl.history[n0:] if h.raw_status == "max_time"]
        assert cut, "no solve was cut short"
        after = {k: v[1] for k, v in ctrl._warm.points.items()}
        same = all(after.get(k) is v for k, v in before.items())
        assert same is feasible, feasible


# ------------------------------------------------------------------- ρ of a cut-short answer at xᵀN⁻¹x
def _step_data(x, ck):
    """The data dict solve_rcmhhc builds for (59) at σ = 0 (paper constraint mode, reduced form)."""
    d = {"x": np.asarray(x, dtype=float), "rho_bound": RHO_F, "inv_rho54": 1.0 / RHO_F,
         "chi1": 0.1, "chi2": 1.0}
    if ck is not None:
        d["ck"] = float(ck)
    return d


def _values(sol, rho):
    return {"N": sol.N, "R": sol.R, "lam2": np.array(sol.lam2), "tc": sol.tc, "rho": np.array(rho)}


def _verified(dm, vals, data):
    return lmi.verify(dm, vals, kind="rcmhhc", form="reduced", with_56="ck" in data, data=data, rho_f=RHO_F)


def test_least_rho_puts_rho_at_xNx_where_56_and_60_allow_it(dm):
    """lsolve._least_rho: for the N of an answer, ρ = xᵀN⁻¹x·(1 + LEAST_RHO_REL) (xᵀN⁻¹x by numpy's inverse
    here), whether the iterate's ρ was above it (a larger objective) or below it ((55) not met); unchanged
    where c_k (56) or ρ_f(1+σ) (60) is below xᵀN⁻¹x, where N is not positive definite, or at that value."""
    x = 0.1 * X1
    sol = lmi.solve_rcmhhc(dm, x, rho_f=RHO_F, ck=1e3, backend="ipm")
    assert sol.accepted
    xNx = float(x @ np.linalg.inv(sol.N) @ x)
    assert 1.5 * xNx < RHO_F  # (60) is not active: ρ may be moved both ways
    data = _step_data(x, 1e3)
    for rho, passes_before in ((1.5 * xNx, True), (xNx * (1.0 - 1e-3), False)):
        vals = _values(sol, rho)
        assert _verified(dm, vals, data).passed is passes_before
        out, note = lsolve._least_rho(vals, data, form="reduced", with_56=True)
        assert note is not None and "rho set to" in note
        assert float(out["rho"]) == pytest.approx(xNx * (1.0 + lsolve.LEAST_RHO_REL), rel=1e-12)
        assert float(vals["rho"]) == rho  # the given dict is not changed
        assert _verified(dm, out, data).passed
    vals = _values(sol, 1.5 * xNx)
    below_60 = dict(_step_data(x, None), rho_bound=0.5 * xNx)
    for tight in (_step_data(x, 0.5 * xNx), below_60):
        out, note = lsolve._least_rho(vals, tight, form="reduced", with_56="ck" in tight)
        assert note is None and out is vals
    bad = dict(vals, N=-np.eye(8))
    assert lsolve._least_rho(bad, data, form="reduced", with_56=True) == (bad, None)
    done, _ = lsolve._least_rho(vals, data, form="reduced", with_56=True)
    assert lsolve._least_rho(done, data, form="reduced", with_56=True) == (done, None)  # already there
    # in the paper form (56) is [[c_k, xᵀ], [x, N]] ⪰ 0: c_k does not bound ρ
    out, note = lsolve._least_rho(vals, _step_data(x, 0.5 * xNx), form="paper", with_56=True)
    assert note is not None and float(out["rho"]) == pytest.approx(xNx, rel=1e-8)


def test_at_x_zero_with_ck_zero_rho_becomes_zero_and_the_answer_passes(dm):
    """x(k) = 0 and c_k = 0 (the paper run's k = 1): (55) and (56) force ρ = 0, the problem has no interior,
    and an iterate with ρ > 0 fails (56) however close it is. With ρ = 0 exactly it passes."""
    sol = lmi.solve_rcmhhc(dm, np.zeros(8), rho_f=RHO_F, backend="ipm")  # k = 0: no (56)
    assert sol.accepted
    data = _step_data(np.zeros(8), 0.0)
    vals = _values(sol, 2e-5)
    ver = _verified(dm, vals, data)
    assert not ver.passed and any("(56)" in r for r in ver.reasons)
    out, note = lsolve._least_rho(vals, data, form="reduced", with_56=True)
    assert note is not None and float(out["rho"]) == 0.0
    assert _verified(dm, out, data).passed


def _rest_run(dm, n_iter):
    """RCMHHC under a deadline of ``n_iter`` solver iterations a step (counted, not timed) from rest,
    x(0) = x(1) = 0 (the paper run's start), then four states of XS: the records."""
    xs = [np.zeros(8), np.zeros(8)] + XS[:4]
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1.0)
    ctrl.reset(xs[0])
    recs = []
    bench = _warm_bench()
    with bench._IterationBudget(n_iter) as budget, bench._counted_choice(n_iter):
        for x in xs:
            budget.new_step()
            recs.append(ctrl.step(x)[1])
    return recs


@pytest.mark.parametrize("n_iter", [4, 19])
def test_a_cut_short_step_at_x_zero_is_applied_not_a_fallback(dm, n_iter):
    """At k = 1 of a run from rest, x(1) = 0 and c_k = 0: (55) and (56) pin ρ to 0, their blocks have no
    inside, and the deadline margin holds only the other blocks inside (the record says so). Cut short
    after 4 iterations the answer is verified and applied (truncated), ρ put at 0; with 19 the solve
    ends within them. Every cut-short step gets ρ at xᵀN⁻¹x."""
    recs = _rest_run(dm, n_iter)
    assert all(r.verified for r in recs)
    assert not recs[1].fallback and recs[1].truncated == (n_iter == 4)
    assert abs(recs[1].rho) <= 1e-9 and (recs[1].rho == 0.0 or not recs[1].truncated)
    assert "but for those rho enters" in recs[1].message and recs[1].ck == 0.0
    assert all("but for those rho enters" not in r.message for r in recs[2:])  # c_k > 0 there
    for r in recs:
        if r.truncated:
            assert "rho set to" in r.message


def test_held_inside_in_full_at_x_zero_the_problem_is_empty(dm, monkeypatch):
    """What the step above avoids: with the blocks of ρ held inside too, the problem at k = 1 is empty.
    Cut short after 19 iterations the iterate has drifted out of (53) while the solver certifies that, and
    the step falls back; given 30, the certificate holds only for the problem held inside (it proves
    nothing of the problem as formulated), so that problem is solved in the time left and applied.
    With the iterate's own ρ (no ρ put at 0) a cut-short step falls back even after 4 iterations."""
    real = ipm_backend._tightened
    monkeypatch.setattr(ipm_backend, "_tightened", lambda b, cones, s, margin, held=None: real(b, cones, s, margin))
    short = _rest_run(dm, 19)
    assert short[1].fallback and "LMI (53)" in short[1].message
    longer = _rest_run(dm, 30)
    assert not longer[1].fallback and longer[1].verified
    assert "held inside, empty after" in longer[1].message and "solved as formulated" in longer[1].message
    monkeypatch.setattr(lsolve, "_least_rho", lambda vals, data, **kw: (vals, None))
    plain = _rest_run(dm, 4)
    assert plain[1].fallback and all(r.verified for r in plain)


def test_the_blend_places_rho_at_a_tenth_of_its_interval_and_is_inside_every_cone(dm, monkeypatch):
    """ConicSolver.feasible_blend (Rust) on the per-step problems of a run, against numpy: the point is
    the blend (1 − θ) x_prev + θ x_c but for ρ's variable, its slack is b − A x and inside every cone
    (numpy's eigenvalues), and ρ's variable sits at FEASIBLE_START_RHO_FRACTION of the interval where the
    blocks it enters are inside (its ends found here by bisection on numpy's eigenvalues, not by the
    Schur complement the solver uses). A θ tried before the one returned gave no such point."""
    from fjms import conic

    seen = []
    real = conic.ConicSolver.feasible_blend

    def spy(ws, data, b, x_prev, x_c, j, thetas, fraction, margin):
        out = real(ws, data, b, x_prev, x_c, j, thetas, fraction, margin)
        if out is not None and len(seen) < 6:
            seen.append((ws, np.array(data), np.array(b), np.array(x_prev), np.array(x_c), j, tuple(thetas),
                         fraction, margin, out))
        return out

    monkeypatch.setattr(conic.ConicSolver, "feasible_blend", spy)
    _budget_run(dm, 0.0, 3)
    assert seen
    import scipy.sparse as sp

    for ws, data, b, x_prev, x_c, j, thetas, fraction, margin, (x, s, theta) in seen:
        A = sp.csc_matrix((data, ws.indices, ws.indptr), shape=ws.shape)
        cones = ws.cones
        assert theta in thetas and fraction == fs.FEASIBLE_START_RHO_FRACTION
        blend = (1.0 - theta) * x_prev + theta * x_c
        others = np.arange(x.size) != j
        assert np.allclose(x[others], blend[others], rtol=0, atol=1e-15 * (1 + np.abs(blend).max()))
        assert np.abs(s - (b - A @ x)).max() <= 1e-12 * (1.0 + np.abs(b).max())
        assert (_min_eigs(s, cones) > 0.0).all()
        rows = set(A.indices[A.indptr[j]:A.indptr[j + 1]].tolist())
        entered = [i for i, (_, _, lo, hi) in enumerate(fs._blocks(cones)) if rows & set(range(lo, hi))]

        def inside(v):
            y = x.copy()
            y[j] = v
            return bool((_min_eigs(b - A @ y, cones)[entered] > 0.0).all())

        def end(direction):
            v, step = x[j], 1e-8 * (1.0 + abs(x[j]))
            while inside(v + direction * step):
                step *= 2.0
                if step > 1e12:
                    return direction * np.inf
            a_in, a_out = v, v + direction * step
            for _ in range(200):
                mid = 0.5 * (a_in + a_out)
                if mid in (a_in, a_out):
                    break
                a_in, a_out = (mid, a_out) if inside(mid) else (a_in, mid)
            return a_in

        lo, hi = end(-1.0), end(1.0)
        assert np.isfinite(lo)
        want = lo + fraction * (hi - lo) if np.isfinite(hi) else lo + max(0.1 * abs(lo), 1e-6)
        width = (hi - lo) if np.isfinite(hi) else max(0.1 * abs(lo), 1e-6)
        assert abs(x[j] - want) <= 1e-6 * width, (x[j], lo, hi)
        for t in thetas[:thetas.index(theta)]:  # the weights tried first gave nothing
            assert real(ws, data, b, x_prev, x_c, j, [t], fraction, margin) is None


def test_feasible_blend_refuses_bad_arguments_by_name():
    import scipy.sparse as sp

    from fjms import conic

    A = sp.csc_matrix(np.array([[1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]))
    ws = conic.ConicSolver(A, [("l", 3)])
    b, z = np.array([1.0, 1.0, 1.0]), np.zeros(2)
    x, s, theta = ws.feasible_blend(A.data, b, z, z, 0, [0.5], 0.1, 0.0)
    assert theta == 0.5 and x[0] == pytest.approx(0.9) and s == pytest.approx([0.1, 1.0, 1.0])
    assert ws.supports_feasible_blend(A.data, 1) and not ws.supports_feasible_blend(A.data, 2)
    for kw, name in [({"x_prev": np.array([np.nan, 0.0])}, r"x_prev\[0\]"), ({"x_c": np.zeros(3)}, "x_c"),
                     ({"j": 2}, "j"), ({"j": True}, "j"), ({"thetas": [1.5]}, "thetas"),
                     ({"thetas": [float("nan")]}, "thetas"), ({"fraction": 1.0}, "fraction"),
                     ({"margin": -1.0}, "margin"), ({"b": np.ones(2)}, "b"), ({"data": np.ones(2)}, "A.data")]:
        args = {"data": A.data, "b": b, "x_prev": z, "x_c": z, "j": 0, "thetas": [0.5], "fraction": 0.1,
                "margin": 0.0, **kw}
        with pytest.raises((ParameterError, ValueError), match=name):
            ws.feasible_blend(**args)
    # a PSD block entered off its diagonal: no closed-form interval, no blend
    A2 = sp.csc_matrix(np.array([[0.0], [-1.0], [0.0]]))
    ws2 = conic.ConicSolver(A2, [("s", 2)])
    assert not ws2.supports_feasible_blend(A2.data, 0)
    assert ws2.feasible_blend(A2.data, np.array([1.0, 0.0, 1.0]), np.zeros(1), np.zeros(1), 0, [0.5], 0.1, 0.0) is None


def test_the_feasible_start_is_used_where_the_deadline_leaves_few_iterations(dm):
    """Under a deadline the feasible start is used where the step's first solve is expected to get fewer than
    FEASIBLE_START_BELOW iterations, by the time per iteration the controller measured on its last solves
    (after reset: the last solve of its warm-up). With 1 s for ~2,500 iterations of this machine the usual
    warm start is used; with none measured it is used; with a measured 0.2 s an iteration (a slow machine)
    too. Without feasible_start it is never used."""
    from fjms.controllers.deadline import FEASIBLE_START_BELOW, ITERATION_WINDOW

    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1.0)
    ctrl.reset(XS[0])
    assert len(ctrl._iteration_times) == 1  # the warm-up's last solve
    recs = [ctrl.step(x)[1] for x in XS[:3]]
    assert all("feasible start" not in r.message for r in recs), [r.message for r in recs]
    assert 1 <= len(ctrl._iteration_times) <= ITERATION_WINDOW
    assert 1.0 > FEASIBLE_START_BELOW * max(ctrl._iteration_times)  # this machine: plenty of iterations
    ctrl._iteration_times = []  # nothing measured
    assert "feasible start (theta=" in ctrl.step(XS[3])[1].message
    ctrl._iteration_times = [0.2]  # 0.2 s an iteration: under 1 s, fewer than FEASIBLE_START_BELOW of them
    rec = ctrl.step(XS[4])[1]
    assert "feasible start (theta=" in rec.message and rec.verified
    off = RCMHHC(dm, rho_f=RHO_F, deadline=1.0, feasible_start=False)
    off.reset(XS[0])
    assert all("feasible start" not in off.step(x)[1].message for x in XS[:3])


def test_after_a_fallback_the_next_steps_start_feasible(dm, monkeypatch):
    """A step that falls back under a deadline (here: its answers refused) makes the next FEASIBLE_START_AFTER
    steps start primal feasible, however many iterations the deadline leaves; then the usual start again."""
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1.0)
    ctrl.reset(XS[0])
    real = ctrl._attempt

    def refused_at_2(x, sigma, ck, solver, coords, retry, warm=None):
        sol = real(x, sigma, ck, solver, coords, retry, warm)
        return dataclasses.replace(sol, status="unknown", message="refused") if ctrl.k == 2 else sol

    monkeypatch.setattr(ctrl, "_attempt", refused_at_2)
    n = controllers.FEASIBLE_START_AFTER
    recs = [ctrl.step(x)[1] for x in XS[:4 + n]]
    assert [r.fallback for r in recs[:3]] == [False, False, True]
    assert "feasible start" not in recs[1].message
    assert all("feasible start (theta=" in r.message for r in recs[3:3 + n]), [r.message for r in recs]
    assert "feasible start" not in recs[3 + n].message and all(r.verified for r in recs)


def test_the_feasible_start_is_used_only_under_a_deadline(dm):
    ctrl = RCMHHC(dm, rho_f=RHO_F)  # no deadline: the usual warm start, and no interior point is sought
    ctrl.reset(XS[0])
    for x in XS[:3]:
        ctrl.step(x)
    assert not any("feasible start" in h.message for h in ctrl.history)
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1.0, feasible_start=False)
    ctrl.reset(XS[0])
    for x in XS[:3]:
        ctrl.step(x)
    assert not any("feasible start" in h.message for h in ctrl.history)


@pytest.mark.parametrize("bad", [1, 0, "yes", None, 1.0])
def test_bad_feasible_start_is_named(dm, bad):
    with pytest.raises(ParameterError, match="feasible_start"):
        RCMHHC(dm, rho_f=RHO_F, feasible_start=bad)


def test_the_margin_is_used_only_under_a_deadline_and_from_a_warm_start(dm):
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline_margin=1e-6)  # no deadline: the problem as formulated
    ctrl.reset(XS[0])
    for x in XS[:3]:
        ctrl.step(x)
    assert not any("held" in h.message for h in ctrl.history)
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1.0, deadline_margin=0.0)
    ctrl.reset(XS[0])
    for x in XS[:3]:
        ctrl.step(x)
    assert not any("held" in h.message for h in ctrl.history)
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=1.0, warm_start=False)  # cold: no slack to scale by
    ctrl.reset(XS[0])
    for x in XS[:3]:
        ctrl.step(x)
    assert not any("held" in h.message for h in ctrl.history)


@pytest.mark.parametrize("bad", [-1e-6, float("nan"), float("inf"), 1e-3, 0.5, True, "1e-6", [1e-6], None])
def test_bad_deadline_margin_is_named(dm, bad):
    with pytest.raises(ParameterError, match="deadline_margin"):
        RCMHHC(dm, deadline=0.008, deadline_margin=bad)


# ------------------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("bad", [0, -0.008, float("nan"), float("inf"), True, "0.008", [0.008], None])
def test_bad_deadline_and_time_limit_are_named(dm, bad):
    if bad is not None:
        with pytest.raises(ParameterError, match="deadline"):
            RCMHHC(dm, deadline=bad)
    if bad is None or isinstance(bad, (int, float)) and not isinstance(bad, bool) and math.isfinite(bad):
        lmi.WarmState().set_time_limit(bad)  # a spent (<= 0) budget is a tiny positive one, None: no limit
    else:
        with pytest.raises(ParameterError, match="time_limit"):
            lmi.WarmState().set_time_limit(bad)


def test_bad_state_under_a_deadline_raises(dm):
    ctrl = RCMHHC(dm, rho_f=RHO_F, deadline=0.5)
    ctrl.reset(np.zeros(8))
    with pytest.raises(ParameterError, match="x"):
        ctrl.step(np.full(8, np.nan))
    with pytest.raises(ParameterError, match="x0"):
        ctrl.reset(np.full(8, np.inf))


@pytest.mark.parametrize("limit, runs_second", [(0.5, True), (0.02, False)])
def test_the_stages_of_one_solve_share_its_time_limit(dm, monkeypatch, limit, runs_second):
    """A first stage that took 30 ms and was not verified: a second stage gets what is left of the limit (given
    the whole limit again, a paced step's second stage had run 5 ms past its deadline), none if nothing is."""
    seen: list[float] = []
    real = lsolve._one_stage

    def one_stage(*a, warm=None, **kw):
        seen.append(warm.time_limit)
        raw, vals, ver = real(*a, warm=warm, **kw)
        if len(seen) == 1:
            time.sleep(0.03)  # at least 30 ms in the first stage
            ver = dataclasses.replace(ver, passed=False, reasons=("made to fail (test)",))
        return raw, vals, ver

    lmi.solve_rcmhhc(dm, X1, rho_f=RHO_F, sigma=0.0, ck=None)  # compiled before the timed solve
    monkeypatch.setattr(lsolve, "_one_stage", one_stage)
    w = lmi.WarmState()
    w.set_time_limit(limit)
    sol = lmi.solve_rcmhhc(dm, X1, rho_f=RHO_F, sigma=0.0, ck=None, warm=w, max_stages=2)
    assert seen[0] == limit
    if runs_second:
        assert len(seen) == 2 and seen[1] <= limit - 0.03 and sol.stages == 2
    else:
        assert len(seen) == 1 and sol.stages == 1 and sol.status == "unverified"
    assert w.time_limit == limit  # the caller's limit, as it was
