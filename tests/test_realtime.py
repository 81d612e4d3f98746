"""closed_loop.run_realtime: the paced loop, its deadline misses and the controller's deadline; benches/load.py.

Timing is asserted only where it cannot be ambiguous: a stub step that sleeps five periods counts as a miss, a
step that returns at once (microseconds against a 50 ms period) does not. No test asserts a duration.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import fjms
from fjms import closed_loop
from fjms.closed_loop import Scenario, run, run_realtime
from fjms.controllers import StepRecord
from fjms.errors import ParameterError, ScenarioError, SolverError

TS = 0.05  # s: a step that returns at once is ~1e4 times faster than this
LATE = 5 * TS  # s: a sleeping step overruns by four periods
SHORT = Scenario(steps=8, Ts=TS, w_amplitude=0.05, w_windows=((0, 3, 1.0),), stiffness=((0, 1.0, 1.0),))
LOAD = Path(__file__).resolve().parents[1] / "benches" / "load.py"


def Rec(lam: float = 1.0, truncated: bool = False, fallback: bool = False, status: str = "optimal") -> StepRecord:
    """A StepRecord of the real class with the fields these tests vary."""
    return StepRecord(lam=lam, rho=10.0, sigma=0.0, solver="stub", status=status, iterations=0, solve_time=1e-4,
                      min_eig=0.0, verified=True, fallback=fallback, certified=True, ellipsoid=0.0,
                      truncated=truncated)


#: A small motor-position feedback: any gain does for 8 samples from x(0) = 0 under a weak ω (finite states).
K0 = np.zeros((2, 8))
K0[0, 4], K0[1, 6] = -20.0, -10.0


class Stub:
    """reset/step with a distinct gain per sample (K0·(1 + 0.01k)); sleeps LATE at the samples in ``late``.

    Records the deadline it saw at every step; ``deadline`` is an attribute unless ``has_deadline`` is False.
    """

    def __init__(self, late=(), deadline=None, truncated=(), fallback=(), fail_at=None):
        self.late, self.truncated, self.fallback, self.fail_at = set(late), set(truncated), set(fallback), fail_at
        self.deadline = deadline
        self.k = 0
        self.seen_deadline: list = []
        self.x0 = None

    def gain(self, k: int) -> np.ndarray:
        return K0 * (1.0 + 0.01 * k)

    def reset(self, x0):
        self.x0, self.k = np.array(x0), 0

    def step(self, x):
        k, self.k = self.k, self.k + 1
        self.seen_deadline.append(getattr(self, "deadline", "absent"))
        if k == self.fail_at:
            raise SolverError("no verified gain")
        if k in self.late:
            time.sleep(LATE)
        return self.gain(k), Rec(lam=1.0 + k, truncated=k in self.truncated, fallback=k in self.fallback,
                                 status="fallback" if k in self.fallback else "optimal")


class NoDeadline(Stub):
    def __init__(self, **kw):
        super().__init__(**kw)
        del self.deadline


# ------------------------------------------------------------------------------------------- deadline misses
@pytest.mark.parametrize("wait", closed_loop.WAITS)
def test_misses_are_counted_exactly_and_the_previous_gain_is_applied(wait):
    ctrl = Stub(late=(2, 5))
    r = run_realtime(ctrl, SHORT, wait=wait)
    assert r.realtime and r.diverged_at == -1
    assert r.deadline_misses == 2 and list(np.flatnonzero(~r.deadline_met)) == [2, 5]
    assert np.all(r.compute_time[[2, 5]] > TS)
    applied = [0, 1, 1, 3, 4, 4, 6, 7]  # the sample whose gain is applied at k
    for k, j in enumerate(applied):
        np.testing.assert_array_equal(r.K[k], ctrl.gain(j), err_msg=f"k={k}")
        np.testing.assert_allclose(r.u[k], r.K[k] @ r.x[k], rtol=1e-13, atol=0)
    # the late records still describe the controller's (late) answers
    np.testing.assert_array_equal(r.lam, 1.0 + np.arange(8))
    s = r.summary()
    assert s["realtime"] is True and s["deadline_misses"] == 2 and s["deadline_missed_steps"] == [2, 5]
    assert s["compute_time_ms"]["max"] == pytest.approx(1e3 * r.compute_time.max())
    assert s["compute_time_ms"]["max"] > 1e3 * TS


def test_plant_run_matches_run_on_the_same_gains():
    """Without misses run_realtime is run's per-step loop: the same states to the bit."""
    a = run_realtime(Stub(), SHORT)
    b = run(Stub(), SHORT, batched=False)
    assert a.deadline_misses == 0 and b.deadline_misses == 0
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.K, b.K)


@pytest.mark.parametrize("wait", closed_loop.WAITS)
def test_a_miss_at_k0_applies_the_late_gain_and_counts(wait):
    ctrl = Stub(late=(0,))
    r = run_realtime(ctrl, SHORT, wait=wait)
    assert list(np.flatnonzero(~r.deadline_met)) == [0]
    np.testing.assert_array_equal(r.K[0], ctrl.gain(0))
    np.testing.assert_array_equal(r.K[1], ctrl.gain(1))
    # the schedule is not shifted: the samples after the overrun were taken late, on the original grid
    assert np.all(np.isfinite(r.sample_lag)) and np.all(r.sample_lag >= 0)
    assert r.sample_lag[1] > TS  # taken at once, four periods after it was due


@pytest.mark.parametrize("wait", closed_loop.WAITS)
def test_both_waits_keep_the_schedule_and_only_sleep_sleeps(wait, monkeypatch):
    """A step that returns at once: every sample is taken on or after its instant t0 + k·Ts, so the run
    lasts at least 7 periods; "spin" never calls time.sleep, "sleep" does."""
    from fjms.closed_loop import realtime

    calls = []
    real_sleep = time.sleep
    monkeypatch.setattr(realtime.time, "sleep", lambda d: (calls.append(d), real_sleep(d)))
    t = time.perf_counter()
    r = run_realtime(Stub(), SHORT, wait=wait)
    assert time.perf_counter() - t >= 7 * TS
    assert r.deadline_misses == 0 and np.all(r.sample_lag >= 0) and np.all(np.isfinite(r.sample_lag))
    assert (len(calls) >= 7) == (wait == "sleep") and (calls == []) == (wait == "spin")


@pytest.mark.parametrize("bad", ["busy", "", None, 1, ("spin",), "SPIN"])
def test_bad_wait_is_a_ParameterError_naming_it(bad):
    ctrl = Stub()
    with pytest.raises(ParameterError, match="wait must be one of"):
        run_realtime(ctrl, SHORT, wait=bad)
    assert ctrl.seen_deadline == []  # refused before anything ran


def test_compute_time_is_measured_by_both_loops():
    for res in (run_realtime(Stub(), SHORT), run(Stub(), SHORT, batched=False), run(Stub(), SHORT)):
        assert res.compute_time.shape == (8,)
        assert np.all(np.isfinite(res.compute_time)) and np.all(res.compute_time > 0)
        assert res.deadline_met.dtype == bool and res.deadline_met.shape == (8,)
    r = run(Stub(late=(1,)), SHORT, batched=False)  # not paced: nothing can miss
    assert not r.realtime and r.deadline_misses == 0 and np.all(r.deadline_met)
    assert np.all(np.isnan(r.sample_lag)) and r.deadline is None
    s = r.summary()
    assert s["realtime"] is False and s["deadline_misses"] == 0 and s["deadline_s"] is None
    assert s["max_sample_lag_ms"] is None


def test_summary_and_frame_report_truncated_fallback_and_timing():
    r = run_realtime(Stub(truncated=(1, 4), fallback=(6,)), SHORT)
    s = r.summary()
    assert s["truncated_steps"] == [1, 4] and s["n_truncated"] == 2
    assert s["fallback_steps"] == [6] and s["n_fallback"] == 1
    ct = s["compute_time_ms"]
    assert 0 < ct["median"] <= ct["p95"] <= ct["max"]
    import json

    json.dumps(s, allow_nan=False)
    df = r.to_frame("stub")
    assert list(df["truncated"]) == [k in (1, 4) for k in range(8)]
    np.testing.assert_array_equal(df["compute_time"], r.compute_time)
    assert df["deadline_met"].all()


# -------------------------------------------------------------------------------------- the controller's deadline
def test_controller_without_deadline_gets_08_Ts_and_gets_None_back():
    ctrl = Stub()
    r = run_realtime(ctrl, SHORT)
    assert ctrl.seen_deadline == [pytest.approx(0.8 * TS)] * 8
    assert ctrl.deadline is None and r.deadline == pytest.approx(0.8 * TS)
    assert r.summary()["deadline_s"] == pytest.approx(0.8 * TS)
    ctrl = Stub()
    run_realtime(ctrl, SHORT, deadline_fraction=0.5)
    assert ctrl.seen_deadline[0] == pytest.approx(0.5 * TS) and ctrl.deadline is None


def test_a_deadline_already_set_is_kept():
    ctrl = Stub(deadline=0.003)
    r = run_realtime(ctrl, SHORT)
    assert ctrl.seen_deadline == [0.003] * 8 and ctrl.deadline == 0.003 and r.deadline == 0.003


def test_controller_without_deadline_attribute_just_runs():
    ctrl = NoDeadline(late=(3,))
    r = run_realtime(ctrl, SHORT)
    assert not hasattr(ctrl, "deadline") and ctrl.seen_deadline == ["absent"] * 8
    assert r.deadline is None and r.summary()["deadline_s"] is None
    assert list(np.flatnonzero(~r.deadline_met)) == [3]


def test_deadline_is_restored_when_step_raises():
    ctrl = Stub(fail_at=3)
    with pytest.raises(SolverError, match="no verified gain") as ei:
        run_realtime(ctrl, SHORT)
    assert any("k=3" in n for n in ei.value.__notes__)
    assert ctrl.seen_deadline == [pytest.approx(0.8 * TS)] * 4 and ctrl.deadline is None

    class FailsInReset(Stub):
        def reset(self, x0):
            raise SolverError("no RCHC gain")

    ctrl = FailsInReset()
    with pytest.raises(SolverError, match="RCHC"):
        run_realtime(ctrl, SHORT)
    assert ctrl.deadline is None


def test_rcmhhc_deadline_attribute_is_set_for_the_run(monkeypatch):
    """The real controller class: its deadline (None by default) is 0.8·Ts inside step, None afterwards."""
    from fjms import controllers

    ctrl = closed_loop.build_controller("rcmhhc", SHORT)
    assert ctrl.deadline is None
    seen = []

    def step(x):
        seen.append(ctrl.deadline)
        return K0, Rec()

    monkeypatch.setattr(ctrl, "reset", lambda x0: None)
    monkeypatch.setattr(ctrl, "step", step)
    run_realtime(ctrl, SHORT)
    assert isinstance(ctrl, controllers.RCMHHC)
    assert seen == [pytest.approx(0.8 * TS)] * 8 and ctrl.deadline is None


# -------------------------------------------------------------------------------------------- bad arguments
@pytest.mark.parametrize("bad", [0, 0.0, -0.1, 1.5, math.nan, math.inf, True, "0.8", None, [0.8]])
def test_bad_deadline_fraction_is_a_ParameterError_naming_it(bad):
    ctrl = Stub()
    with pytest.raises(ParameterError, match="deadline_fraction"):
        run_realtime(ctrl, SHORT, deadline_fraction=bad)
    assert ctrl.seen_deadline == []  # refused before anything ran


def test_bad_arguments_are_typed_and_named():
    with pytest.raises(ParameterError, match="controller"):
        run_realtime(object(), SHORT)
    with pytest.raises(ScenarioError, match="scenario"):
        run_realtime(Stub(), {"steps": 3})
    with pytest.raises(ParameterError, match="params"):
        run_realtime(Stub(), SHORT, params="table2")
    with pytest.raises(ParameterError, match="progress"):
        run_realtime(Stub(), SHORT, progress=3)
    with pytest.raises(ParameterError, match="controller.deadline"):
        run_realtime(Stub(deadline="soon"), SHORT)

    class ReadOnly:
        deadline = property(lambda self: None)  # None, and no setter

        def reset(self, x0):
            pass

        def step(self, x):
            return K0, Rec()

    with pytest.raises(ParameterError, match="controller.deadline"):
        run_realtime(ReadOnly(), SHORT)


def test_progress_and_package_export():
    calls = []
    run_realtime(Stub(), SHORT, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 8) for k in range(1, 9)]
    assert fjms.run_realtime is run_realtime and "run_realtime" in fjms.__all__


# -------------------------------------------------------------------------------------------- benches/load.py
def _load(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(LOAD), *args], capture_output=True, text=True, timeout=timeout)


def test_load_wraps_a_command_and_passes_its_exit_code():
    r = _load("--", sys.executable, "-c", "import sys; print('inside'); sys.exit(7)")
    assert r.returncode == 7 and r.stdout == "inside\n"
    assert r.stderr.count("load average:") == 2 and "busy process" in r.stderr
    r = _load("--seconds", "0.2")
    assert r.returncode == 0 and "1 busy process(es)" in r.stderr
    r = _load("--", str(LOAD.parent / "no-such-command"))
    assert r.returncode == 127 and "not found" in r.stderr


@pytest.mark.parametrize(
    "args, word",
    [((), "exactly one"), (("--",), "no command"), (("--seconds", "1", "--", "true"), "exactly one"),
     (("--seconds", "0"), "--seconds"), (("--seconds", "-1"), "--seconds"),
     (("--seconds", "nan"), "--seconds"), (("--seconds", "soon"), "--seconds"), (("--cores", "0", "--", "true"),
                                                                                  "--cores"),
     (("--cores", "1000", "--", "true"), "--cores"), (("--cores", "1.5", "--", "true"), "--cores")],
)
def test_load_refuses_bad_arguments(args, word):
    r = _load(*args)
    assert r.returncode == 2 and word in r.stderr and "load average" not in r.stderr


# ---------------------------------------------------------------------------- garbage collection between steps
class CyclicGarbage(Stub):
    """A Stub whose every step leaves ``per_step`` reference cycles behind (only the collector frees them), and
    which records whether a collection started while a step ran."""

    def __init__(self, per_step: int, **kw):
        super().__init__(**kw)
        self.per_step = per_step
        self.inside = False
        self.collections_inside = 0
        self.probe = None

    def step(self, x):
        self.inside = True
        try:
            for _ in range(self.per_step):
                a: list = []
                a.append(a)
            if self.k == 0:
                import weakref

                class Node:
                    pass

                n = Node()
                n.self = n
                self.probe = weakref.ref(n)  # cyclic garbage made in the first timed step
                del n
            return super().step(x)
        finally:
            self.inside = False


def _watch(ctrl: CyclicGarbage):
    import gc

    def cb(phase, info):
        if phase == "start" and ctrl.inside:
            ctrl.collections_inside += 1

    gc.callbacks.append(cb)
    return cb


def test_run_realtime_collects_garbage_between_steps_only_and_restores_the_collector():
    import gc

    assert gc.isenabled() and gc.get_freeze_count() == 0
    th0 = gc.get_threshold()[0]
    # each step leaves more cycles than CPython's first threshold: automatic collections would start in steps
    ctrl = CyclicGarbage(per_step=2 * th0)
    cb = _watch(ctrl)
    try:
        res = run_realtime(ctrl, SHORT)
    finally:
        gc.callbacks.remove(cb)
    assert res.deadline_misses == 0
    assert ctrl.collections_inside == 0  # none started inside a step
    assert ctrl.probe is not None and ctrl.probe() is None  # the first step's cycle was collected (between steps)
    assert gc.isenabled() and gc.get_freeze_count() == 0  # the collector as it was


def test_run_realtime_keeps_the_programs_own_collector_settings_also_when_the_step_raises():
    import gc

    keep = [[] for _ in range(10)]
    gc.freeze()  # the program froze objects of its own: run_realtime must not unfreeze them
    frozen = gc.get_freeze_count()
    gc.disable()
    try:
        with pytest.raises(SolverError):
            run_realtime(Stub(fail_at=3), SHORT)
        # still frozen (a frozen object may be freed meanwhile, so the count may drop a little, not to 0)
        assert not gc.isenabled()
        assert gc.get_freeze_count() > frozen // 2
        run_realtime(Stub(), SHORT)
        assert not gc.isenabled() and gc.get_freeze_count() > frozen // 2
    finally:
        gc.enable()
        gc.unfreeze()
    del keep
    with pytest.raises(SolverError):
        run_realtime(Stub(fail_at=2), SHORT)
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_idle_collector_collects_only_in_time_it_measured_or_when_garbage_piles_up():
    import gc

    from fjms.closed_loop.realtime import _IdleCollector

    th0 = gc.get_threshold()[0]
    with _IdleCollector() as col:
        assert not gc.isenabled()
        col.collect_if_idle(1.0, TS)
        assert col.collections == 0  # nothing due: fewer than half a threshold of allocations wait
        hold = [[] for _ in range(th0)]
        col.cost = [0.5, 0.5, 0.5]  # a collection measured at 0.5 s (0.495 s after decay): 1 s left is enough
        col.collect_if_idle(1.0, TS)
        assert col.collections == 1 and gc.get_count()[0] < th0 // 2
        hold += [[] for _ in range(th0)]
        col.cost = [0.5, 0.5, 0.5]
        col.collect_if_idle(0.5, TS)  # 0.5 s < 2 × 0.495 s: no time for it
        col.collect_if_idle(0.1 * TS, TS)
        assert col.collections == 1
        col.collect_if_idle(0.01 * TS, TS)  # under MIN_IDLE_FRACTION of Ts, whatever the cost
        assert col.collections == 1
        hold += [[] for _ in range(_IdleCollector.FORCE_FACTOR * th0)]
        col.cost = [10.0, 10.0, 10.0]
        col.collect_if_idle(0.0, TS)  # piled up: generation 0 without idle time
        assert col.collections == 2 and gc.get_count()[0] < th0 // 2
        del hold
    assert gc.isenabled() and gc.get_freeze_count() == 0
