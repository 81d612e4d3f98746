"""RCMHHC's work between samples under a deadline: :func:`run`, the body of
:meth:`fjms.controllers.RCMHHC.idle`, which :func:`fjms.closed_loop.run_realtime` calls before it waits for the
next sample.

Owns the two jobs the time before a sample is used for, and how a solve there leaves the step's warm-start
memory (:class:`fjms.lmi.WarmState`) as it found it unless it has something verified to hand on:

* **σ = 0 of a σ > 0 step.** Under a deadline such a step solves σ_fb first; without this, σ = 0 then got
  the time left, which was rarely enough for a certificate, and every step of a σ > 0 phase spent the rest
  of its deadline on a σ = 0 solve cut short. Here that sample's σ = 0 problem is solved, and a certificate
  found is kept: the next step checks it on its own data without a solve and, where it proves σ = 0
  infeasible, solves σ_fb alone.
* **Re-anchoring the coordinates.** The warm starts stay in the congruence coordinates of the solve they
  began from; a paced run kept the warm-up's for the whole run, and its warm solves near rest took 7
  iterations where a run in coordinates from a recent N_k takes 5. After a σ = 0 step answered to tolerance,
  that sample's problem is solved cold in coordinates from its N_k; at a verified optimum its point and
  coordinates become the warm start's.

A solve cut short by the next sample goes on from its last iterate at the next call (on that sample's data),
so that short idle times add up. Nothing solved here is applied: the sample it answers has passed. Each solve
is in ``history``, and the next step's record says what it found ("between samples after k=…").
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from .. import lmi
from .._validate import real_scalar
from ..errors import ParameterError, SolverError
from .deadline import ANCHOR_MIN_ITERATIONS, IDLE_MIN_ITERATIONS, IDLE_RESERVE_FACTOR

__all__ = ["run", "ANCHOR_TAG"]

#: The certificate tag (:attr:`fjms.lmi.WarmState.tag`) of the re-anchoring solves.
ANCHOR_TAG = "anchor"


def run(ctrl: Any, until: float) -> bool:
    """Do the work of :meth:`fjms.controllers.RCMHHC.idle` for ``ctrl`` (documented there).

    Parameters
    ----------
    ctrl : fjms.controllers.RCMHHC
        The controller whose jobs between samples are done.
    until : float
        As for the method.

    Returns
    -------
    bool
        As for the method.
    """
    until = real_scalar("until", until)
    if not math.isfinite(until):
        raise ParameterError(f"until must be a finite time.perf_counter() instant [s], got {until!r}")
    ctrl._idle_active = True
    job, ctrl._sigma0_job = ctrl._sigma0_job, None
    anchor, ctrl._anchor_job = ctrl._anchor_job, None
    if anchor is None:
        ctrl._anchor = None  # a re-anchoring goes on over consecutive σ = 0 samples only
    if ctrl.deadline is None or not ctrl._iteration_times:
        return False
    left = until - time.perf_counter() - IDLE_RESERVE_FACTOR * ctrl.deadline_reserve
    if left < IDLE_MIN_ITERATIONS * max(ctrl._iteration_times):
        return False
    if job is not None:
        return _idle_sigma0(ctrl, job, left)
    # the median time per iteration of the last solves: the largest (the feasible start's rule, cautious)
    # is a short solve's fixed cost spread over its 1-2 iterations about one time in ten
    step_iterations = (ctrl.deadline - ctrl.deadline_reserve) / float(np.median(ctrl._iteration_times))
    if anchor is not None and ctrl.k >= ctrl._feasible_until and step_iterations >= ANCHOR_MIN_ITERATIONS:
        return _idle_anchor(ctrl, anchor, left)
    return False


def _idle_solve(ctrl: Any, x: np.ndarray, ck: float | None, coords: Any, points: dict | None,
                left: float, tag: Any) -> tuple[lmi.LMISolution, dict]:
    """One σ = 0 solve between samples in ``coords``, from ``points`` added to (None: in place of) the kept
    ones, within ``left`` seconds, under the certificate tag ``tag`` (:attr:`fjms.lmi.WarmState.tag`); the
    warm state as it was afterwards but for the certificates of that tag. Returns the solution and the
    points the solve left in ``coords``."""
    w = ctrl._warm
    kept = (dict(w.points), w.coords, w.pending, w.margin, w.interior, w.hold_rho_blocks)
    if points is None or coords is not w.coords:
        w.points.clear()
    if points:
        w.points.update(points)
    w.coords = coords
    w.set_time_limit(left)
    w.margin, w.interior, w.hold_rho_blocks, w.tag = 0.0, False, True, tag
    try:
        # one stage: a second one would get the whole time limit again and run past the sample
        sol = ctrl._attempt(x, 0.0, ck, ctrl.solver, coords, False, w, max_stages=1)
        ours = {key: p for key, p in w.points.items() if kept[0].get(key) is not p} if w.coords is coords else {}
    finally:
        w.points.clear()
        w.points.update(kept[0])
        w.coords, w.pending, w.margin, w.interior, w.hold_rho_blocks = kept[1:]
        w.set_time_limit(None)
    ctrl._keep(sol)
    return sol, ours


def _idle_sigma0(ctrl: Any, job: tuple, left: float) -> bool:
    x, ck, coords, k = job
    cont = ctrl._idle_points[1] if ctrl._idle_points is not None and ctrl._idle_points[0] is coords else {}
    sol, ours = _idle_solve(ctrl, x, ck, coords, cont, left, 0.0)  # σ = 0's certificates
    undecided = sol.status != "infeasible" and not sol.accepted
    ctrl._idle_points = (coords, ours) if ours and undecided else None
    ctrl._idle_sigma0_feasible = sol.accepted
    if sol.status == "infeasible":
        found = "certified infeasible"
    elif sol.accepted:
        found = "feasible (not applied: its sample had passed)"
    else:
        found = f"not decided ({sol.raw_status})"
    ctrl._idle_note = (f"between samples after k={k}: sigma=0 {found}, {max(sol.iterations, 0)} iterations "
                       f"in {sol.solve_time * 1e3:.1f} ms")
    return True


def _idle_anchor(ctrl: Any, job: tuple, left: float) -> bool:
    x, ck, N, k = job
    if ctrl._anchor is None:
        try:
            C = lmi.Coordinates.from_N(N, lmi.model_matrices(ctrl.dmodel), source="anchor")
        except (SolverError, np.linalg.LinAlgError):
            return False
        ctrl._anchor = (C, {})
    C, pts = ctrl._anchor
    # cold (no points in C) the first time; under a tag of its own: the problem was feasible a moment ago,
    # and a σ = 0 certificate tried on it would only be dropped
    sol, ours = _idle_solve(ctrl, x, ck, C, pts, left, ANCHOR_TAG)
    if sol.accepted and sol.status == "optimal" and ours:
        # a verified optimum in C: its point and C are the next step's warm start; what was kept in the old
        # coordinates (the points, a pending one, a σ = 0 solve's iterate) goes
        w = ctrl._warm
        w.points.clear()
        w.points.update(ours)
        w.coords, w.pending = C, None
        ctrl._anchor, ctrl._idle_points = None, None
        what = "warm start re-anchored on N"
    else:
        ctrl._anchor = (C, ours) if ours else None
        what = f"re-anchoring on N cut short ({sol.status})"
    ctrl._idle_note = (f"between samples after k={k}: {what}, {max(sol.iterations, 0)} iterations "
                       f"in {sol.solve_time * 1e3:.1f} ms")
    return True
