"""The closed loops: on the nonlinear plant (:func:`run`), paced in real time (:func:`run_realtime`), their
:class:`ClosedLoopResult`, and :func:`build_controller`.

:func:`run` closes the loop of any controller with the ``reset(x0)`` / ``step(x) -> (K, record)`` protocol on the
*nonlinear* two-link flexible-joint plant of eq. (3)-(4) (Rust core, :mod:`fjms.plant`) over a
:class:`fjms.scenario.Scenario` and returns a :class:`ClosedLoopResult` with per-sample arrays. It reads as
set-up (:func:`_set_up`, :class:`_Samples`), the step loop (:func:`_loop_per_step`, or :func:`_loop_batched` for a
fixed gain) and the assembly of the result (:func:`_assemble`).  :func:`run_realtime` is the same set-up,
per-step loop and assembly, paced at ``scenario.Ts`` of wall-clock time by a :class:`_Clock`, with a per-step
deadline given to the controller and the previous gain applied when a step overruns Ts.

This package owns the loops and their result, not the scenario: :class:`Scenario` and its validation live in
:mod:`fjms.scenario` and are re-exported here (``fjms.closed_loop.Scenario`` keeps working). It imports only
:mod:`fjms.scenario`, the model/plant layer and (inside :func:`build_controller`) :mod:`fjms.controllers`; never
campaign, report, plots or cli.

Conventions
-----------
* Samples k = 0 … S−1, t = k·Ts.  At sample k the controller sees the nonlinear state x(k); the input
  u(k) = K(k) x(k) and the disturbance ω(k) are held constant over [kTs, (k+1)Ts) and the plant is integrated
  with ``substeps`` classical RK4 steps (:func:`fjms.plant.rk4_step`), giving x(k+1).
* z2(k) = q̈(k) = rows 2 and 4 (1-based) of ẋ = f(x(k), u(k); k_real(k)) + Bω ω(k), the nonlinear model at
  the sample instant (eq. 21 defines z2 = [ẋ2, ẋ4]).  Unit: rad/s².
* z∞(k) = [u1/u1,max, u2/u2,max, q1/q1,max, q2/q2,max] (eq. 16 with the limits of section 6; the limits are
  taken from :func:`fjms.model.lft_model`).  A constraint is violated at k when |z∞,i(k)| > 1.
* No NaN or infinity is ever passed to the plant: if K(k) or u(k) is non-finite the run stops *before* the
  plant call and ``diverged_at = k``; if the plant returns a non-finite x(k+1) the run stops with
  ``diverged_at = k + 1``.  Samples that were not run hold NaN (status ``"not_run"``).
* ``compute_time[k]`` is the wall time of the ``controller.step(x(k))`` call [s] (time.perf_counter), measured by
  both loops; ``solve_time[k]`` is what the controller reports for its solver(s) alone.

Real time (:func:`run_realtime`)
--------------------------------
* Sample k is due at t0 + k·Ts, t0 being the wall-clock instant of sample 0 (taken after ``reset``, so a solve
  done in ``reset`` is not timed).  The loop waits until the due instant, by default polling the clock with its
  core kept busy (``wait="spin"``; ``"sleep"`` gives the core away, and the steps after a sleep ran slower on
  the project's 2-core machines: ``realtime.WAITS``); if it is already past (the previous
  sample overran Ts), sample k is taken at once.  **The schedule is not shifted**: after an overrun the loop
  catches up (samples back to back) until it is on the grid t0 + k·Ts again; ``sample_lag[k]`` = start of the
  step call − due instant [s] records how late each sample was taken.
* A step is a **deadline miss** when ``compute_time[k] > Ts``: its answer came after the next sample instant
  was due, so the gain *applied* at sample k (``K[k]``, ``u[k] = K[k] x(k)``) is the one applied at k − 1, and
  ``deadline_met[k] = False``.  The step record (λ_k, σ_k, status, …) still describes the controller's late
  answer, which the controller has adopted as its own state.  At k = 0 there is no previous gain: the late
  gain is applied and the miss is counted.  A non-finite returned gain stops the run (``diverged_at = k``)
  whether or not it was late.
* A controller with a ``deadline`` attribute that is None gets ``deadline = deadline_fraction · Ts`` (default
  0.8·Ts) for the run and None again afterwards, also when the run raises; a controller with a deadline keeps
  it; a controller without the attribute just runs.
* While the paced loop runs, Python's automatic garbage collection is off and the objects alive after ``reset``
  are frozen; the collection runs in the time before a sample is due, at CPython's own rate, when that time
  is at least twice the longest recent collection (``realtime._IdleCollector``).  Without it, an automatic
  full collection fell inside a step of a 3,000-sample RCMHHC run and took 84 ms.  The collector's settings
  are restored afterwards.
* :func:`run` is not paced: ``deadline_met`` is all True, ``deadline_misses`` 0, ``realtime`` False,
  ``sample_lag`` NaN; ``compute_time`` is still measured.

Modules: :mod:`.result` (:class:`ClosedLoopResult`), :mod:`._steps` (what every loop does per sample),
:mod:`.nonlinear` (:func:`run`, :func:`build_controller`), :mod:`.realtime` (:func:`run_realtime`),
:mod:`.linear` (:func:`run_lft`: any controller on a linear LFT plant of any size).
"""

from __future__ import annotations

from ..scenario import CONSTRAINT_MODES, MAX_STEPS, Scenario
from .linear import run_lft
from .nonlinear import CONTROLLER_NAMES, build_controller, run
from .realtime import DEFAULT_DEADLINE_FRACTION, WAITS, run_realtime
from .result import ClosedLoopResult

__all__ = [
    "Scenario",
    "ClosedLoopResult",
    "run",
    "run_realtime",
    "run_lft",
    "build_controller",
    "CONSTRAINT_MODES",
    "CONTROLLER_NAMES",
    "DEFAULT_DEADLINE_FRACTION",
    "WAITS",
    "MAX_STEPS",
]
