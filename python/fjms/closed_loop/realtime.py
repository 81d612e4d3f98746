"""The closed loop paced at Ts of wall-clock time: :func:`run_realtime`, its :class:`_Clock`, the deadline it
gives a controller for the run and :class:`_IdleCollector`, which moves Python's garbage collection into the
time between steps (the package's notes, "Real time").
"""

from __future__ import annotations

import contextlib
import gc
import time
from collections.abc import Callable, Iterator
from typing import Any

from .._validate import real_scalar
from ..errors import ParameterError
from ..params import Params
from ..scenario import Scenario
from .nonlinear import _assemble, _check_run_arguments, _loop_per_step, _start
from .result import ClosedLoopResult

__all__ = ["run_realtime", "DEFAULT_DEADLINE_FRACTION", "WAITS"]

#: run_realtime: a controller without a deadline gets this fraction of Ts as its per-step budget.
DEFAULT_DEADLINE_FRACTION = 0.8

#: run_realtime's ways to wait for a sample: ``"spin"`` (the default) polls ``time.perf_counter`` until the
#: sample is due, keeping its core busy; ``"sleep"`` gives the core away with ``time.sleep``. Measured on a
#: 2-core machine of the project's kind (the paper's RCMHHC, ``fjms paper --realtime``'s run, load 0.7–1.1,
#: alternated, 17 and 14 runs): after sleeping, the steps ran slower in most runs (step median 7.0–7.5 ms
#: against 5.3–5.9, 30–100 steps cut short by the deadline in 12 runs of 17); spinning, in 2 runs of 14.
#: Spinning only the last 0.5 or 1 ms of the wait was no better than sleeping; under benches/load.py
#: (one core busy) spinning kept its gain (10 and 10 steps cut short, against 91 and 15).
WAITS = ("spin", "sleep")


def run_realtime(
    controller: Any,
    scenario: Scenario | None = None,
    *,
    params: Params | None = None,
    W: tuple[float, float] = (0.2, 0.2),
    progress: Callable[[int, int], None] | None = None,
    deadline_fraction: float = DEFAULT_DEADLINE_FRACTION,
    wait: str = "spin",
) -> ClosedLoopResult:
    """:func:`run` paced at ``scenario.Ts`` of wall-clock time, with a per-step deadline and deadline misses.

    The plant, the disturbance, the stiffness schedule and the result are those of :func:`run` (always the
    per-step loop, never the batched one).  Sample k is taken at t0 + k·Ts (waiting until then), the
    ``controller.step(x(k))`` call is timed (``compute_time[k]``), and a step that took longer than Ts is a
    miss: the previous sample's gain is applied at k (k = 0: the late gain, the miss still counted) and
    ``deadline_met[k] = False``.  The schedule is not shifted after an overrun (see the module notes, "Real
    time").  The plant integration itself takes microseconds per sample.

    Parameters
    ----------
    controller : fjms.controllers.Controller
        As for :func:`run`.  If it has a ``deadline`` attribute that is None, it is set to
        ``deadline_fraction · scenario.Ts`` [s] for the run and restored to None afterwards (also when the run
        raises); a deadline already set is kept; without the attribute the controller just runs.  If it has an
        ``idle(until)`` method, the loop calls it before waiting for a sample that is not yet due, with the
        sample's due instant (a ``time.perf_counter()`` value): work between samples, which must return by
        then (:meth:`fjms.controllers.RCMHHC.idle` decides σ = 0 there for the next step).
    scenario : Scenario, optional
        As for :func:`run` (default: the paper's section 6); Ts is the pace of the loop.
    params : Params, optional
        As for :func:`run`: nominal plant parameters (default: Table 2).
    W : (float, float)
        As for :func:`run`: uncertainty weights of the model that supplies u_max, q_max.
    progress : callable(done, total), optional
        As for :func:`run`; it is called inside the paced loop: keep it cheap.
    deadline_fraction : float
        Share of Ts given to a controller without a deadline, 0 < deadline_fraction <= 1 (default 0.8).
    wait : {"spin", "sleep"}
        How the loop waits for a sample that is not yet due (:data:`WAITS`): ``"spin"`` keeps the core
        busy until then (the default: the steps run faster after it), ``"sleep"`` gives the core away.

    Returns
    -------
    ClosedLoopResult
        With ``realtime=True``, ``deadline`` the controller's deadline during the run (None without the
        attribute), ``compute_time``, ``deadline_met``, ``deadline_misses`` and ``sample_lag``.

    Raises
    ------
    fjms.errors.ParameterError
        As :func:`run`; ``deadline_fraction`` not a real number in (0, 1]; ``wait`` not one of :data:`WAITS`;
        a controller ``deadline`` that is neither None nor a number, or that cannot be set.
    fjms.errors.ScenarioError
        ``scenario`` is not a :class:`Scenario`.
    fjms.errors.StateError
        Whatever the controller raises propagates, with a note naming the sample k.

    Notes
    -----
    While the paced loop runs, Python's automatic garbage collection is off and the objects that exist after
    ``reset`` are frozen (``gc.freeze``).  Collections run in the time left before a sample is due, at
    CPython's own rate, when that time is at least twice the longest recent collection
    (:class:`_IdleCollector`).  Without this, a full collection of the ~90,000 objects alive after a
    moving-horizon controller's ``reset`` takes 28–44 ms, and in a 3,000-sample run of the paper's RCMHHC one
    fell inside a step and took 84 ms, eight sampling periods.  The collector's settings are restored
    afterwards, also when the run raises.
    """
    scenario, params = _check_run_arguments(controller, scenario, params, progress, None)
    fraction = real_scalar("deadline_fraction", deadline_fraction, " in (0, 1]")
    if not 0.0 < fraction <= 1.0:  # NaN fails too
        raise ParameterError(f"deadline_fraction must be in (0, 1] (a share of Ts), got {deadline_fraction!r}")
    if not isinstance(wait, str) or wait not in WAITS:
        raise ParameterError(f"wait must be one of {WAITS}, got {wait!r}")
    with _deadline_for_run(controller, fraction * scenario.Ts) as deadline:
        t_start, setup, samples = _start(controller, scenario, params, W, "run_realtime")
        with _IdleCollector() as collector:
            diverged_at = _loop_per_step(controller, scenario, params, setup, samples, progress,
                                         clock=_Clock(scenario.Ts, collector, spin=wait == "spin",
                                                      idle=_idle_hook(controller)))
    res = _assemble(scenario, params, setup, samples, diverged_at, t_start)
    res.realtime, res.deadline = True, deadline
    return res


def _idle_hook(controller: Any) -> Callable[[float], Any] | None:
    """The controller's ``idle(until)`` method, if it has a callable one (work between samples), else None."""
    fn = getattr(controller, "idle", None)
    return fn if callable(fn) else None


@contextlib.contextmanager
def _deadline_for_run(controller: Any, default: float) -> Iterator[float | None]:
    """Give a controller whose ``deadline`` is None the deadline ``default`` [s] while the block runs (restored
    to None afterwards, whatever happens); yields the deadline in force (None: the controller has none)."""
    if not hasattr(controller, "deadline"):
        yield None
        return
    old = controller.deadline
    if old is not None:
        v = real_scalar("controller.deadline", old, " (seconds) or None")
        yield v
        return
    try:
        controller.deadline = default
    except (AttributeError, TypeError) as e:
        raise ParameterError(f"controller.deadline is None and cannot be set to {default:g} s: {e}") from None
    try:
        yield default
    finally:
        controller.deadline = None


class _IdleCollector:
    """Python's cyclic garbage collector during a paced loop: off inside the steps, run between them.

    Entered after the controller's ``reset``: one full collection (outside the timed steps), then the objects
    alive are frozen (``gc.freeze``, unless the program has frozen some itself: it then manages them) and the
    automatic collection is disabled.  :meth:`collect_if_idle` is given the seconds left before the next sample
    is due.  It collects at CPython's own rate, in that time instead of inside a step: once half the first
    threshold of ``gc.get_threshold()`` of net allocations wait, the generation CPython would choose (the
    oldest whose count in ``gc.get_count()`` has reached its threshold), or a younger one, when the time left
    is at least twice the longest recent collection of that generation measured here (first on entering;
    each measurement decays by :data:`COST_DECAY` a call, so one slow collection does not stop them for the
    run) and at least
    :data:`MIN_IDLE_FRACTION` of Ts.  What survives a full collection is frozen as well.  After
    :data:`FORCE_FACTOR` thresholds of allocations without idle time, the youngest generation is collected
    regardless, so that memory stays bounded.  Leaving restores the collector: unfrozen (if frozen here) and
    enabled (if it was).
    """

    #: Per-call decay of the measured cost of a collection: a collection that measured slow (preempted, or a
    #: large unfrozen heap) is tried again after about 70 calls at half its cost.
    COST_DECAY = 0.99
    #: The least time before the due sample, as a share of Ts, in which a collection is started.
    MIN_IDLE_FRACTION = 0.05
    #: Waiting allocations, in first thresholds, after which generation 0 is collected without idle time.
    FORCE_FACTOR = 50

    def __init__(self) -> None:
        self.cost = [0.0, 0.0, 0.0]
        self.collections = 0
        self._was_enabled = False
        self._froze = False

    def __enter__(self) -> _IdleCollector:
        self._was_enabled = gc.isenabled()
        t = time.perf_counter()
        gc.collect()
        full = time.perf_counter() - t
        self._froze = gc.get_freeze_count() == 0
        if self._froze:
            gc.freeze()
        gc.disable()
        # the first estimates, measured here, before the timed steps: each generation once (after the freeze,
        # microseconds); a program that froze objects itself keeps the rest unfrozen, and a full collection
        # then scans all of it: the one just made
        for g in range(3):
            t = time.perf_counter()
            gc.collect(g)
            self.cost[g] = time.perf_counter() - t
        if not self._froze:
            self.cost[2] = max(self.cost[2], full)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._froze:
            gc.unfreeze()
        if self._was_enabled:
            gc.enable()

    def collect_if_idle(self, left: float, Ts: float) -> None:
        """Collect if the time before the next sample allows it (see the class notes).

        Parameters
        ----------
        left : float
            Seconds before the next sample is due (negative when it is late).
        Ts : float
            Sampling period [s].
        """
        self.cost = [c * self.COST_DECAY for c in self.cost]
        pending, gen0_runs, gen1_runs = gc.get_count()
        th0, th1, th2 = gc.get_threshold()
        if th0 <= 0 or 2 * pending < th0:  # thresholds off (the program's choice), or nothing due yet
            return
        gen = 0
        if gen0_runs >= th1:
            gen = 2 if gen1_runs >= th2 else 1
        floor = self.MIN_IDLE_FRACTION * Ts
        while gen >= 0 and left < max(2.0 * self.cost[gen], floor):
            gen -= 1
        if gen < 0:
            if pending <= self.FORCE_FACTOR * th0:
                return
            gen = 0
        t = time.perf_counter()
        gc.collect(gen)
        if gen == 2 and self._froze:
            # what survived a full collection is frozen too, as after reset: each full collection then
            # scans only what was made since the last one (over a run of 3,000 steps the history of the
            # steps grows, and the full collections with it, to 6 ms)
            gc.freeze()
        self.cost[gen] = max(self.cost[gen], time.perf_counter() - t)
        self.collections += 1


class _Clock:
    """The wall-clock schedule of :func:`run_realtime`: sample k is due at t0 + k·Ts (``time.perf_counter``).

    ``wait(k)`` waits until the due instant (at once if it is past: the schedule is never shifted), polling the
    clock with ``spin`` (see :data:`WAITS`), else sleeping, and returns how late the sample is taken [s]; the
    first call fixes t0.  With ``idle`` (the controller's ``idle(until)``, e.g. :meth:`fjms.controllers.RCMHHC.idle`)
    that runs first, given the due instant; with a ``collector`` (:class:`_IdleCollector`) the garbage
    collection then runs in the time left before it.
    """

    def __init__(self, Ts: float, collector: _IdleCollector | None = None, spin: bool = False,
                 idle: Callable[[float], Any] | None = None) -> None:
        self.Ts = Ts
        self.t0: float | None = None
        self.collector = collector
        self.spin = spin
        self.idle = idle

    def wait(self, k: int) -> float:
        now = time.perf_counter()
        if self.t0 is None:
            self.t0 = now - k * self.Ts
        due = self.t0 + k * self.Ts
        if self.idle is not None and now < due:
            self.idle(due)  # the controller's work between samples (RCMHHC.idle), before it returns
            now = time.perf_counter()
        if self.collector is not None:
            self.collector.collect_if_idle(due - now, self.Ts)
            now = time.perf_counter()
        if self.spin:
            while now < due:
                now = time.perf_counter()
            return now - due
        while now < due:  # sleep() may wake a little early
            time.sleep(due - now)
            now = time.perf_counter()
        return now - due
