"""The two controllers of the paper with one protocol: RCHC (eq. 51) and RCMHHC (eq. 59).

Both offer ``reset(x0)`` and ``step(x) -> (K, StepRecord)``; the closed loop applies
``u(k) = K x(k)`` (eq. 58). No gain is returned unless it passed :func:`fjms.lmi.verify`
(now, or when it was first computed, for the fallback), and ``step`` never returns a
non-finite K: if no verified gain exists at all a :class:`fjms.errors.SolverError` is raised.

RCMHHC failure policy (per sample k)
------------------------------------
1. Solve (59) with σ = 0 in the coordinates of the previous step's N (exact congruence).
2. *Retry*: an answer that is not a verified optimum and not an infeasibility certificate
   ("unknown": solver error, inaccurate, failed verification) is re-solved once at the same σ,
   with ``retry_solver`` (CVXOPT, ``kktsolver="robust"``, by default) or, if that is None, with the
   same solver from the LQR seed coordinates. Not with a ``deadline``: a CVXOPT solve takes
   10–100 times a real-time budget, and a solve cut short by the deadline is no solver failure.
3. *Raise σ* on infeasibility or a failed retry, by the schedule
   ``0 → σ_fb → 2σ+1 → ...`` (σ_fb = x(k)ᵀH_{k-1}x(k)/ρ_f − 1, the smallest σ for which the previous
   solution is feasible in the paper's mode; omitted when <= 0 or at k = 0 where the growth starts
   from 0), values above ``sigma_max`` are not tried.
   With a ``deadline``, wherever σ_fb > 0 follows σ = 0, σ_fb is tried first (the previous answer
   is feasible there; held inside its cones or from a feasible start, at
   (1 + σ_fb)(1 + :data:`ANYTIME_SIGMA_SLACK`) − 1, so that it is strictly inside (60); the feasible
   start is used where the deadline leaves fewer than :data:`FEASIBLE_START_BELOW` iterations and for
   :data:`FEASIBLE_START_AFTER` steps after a fallback) and then σ = 0 in the time left, whose verified answer replaces
   σ_fb's. An
   answer cut short by the deadline is applied if it passes :func:`fjms.lmi.verify` (``truncated``;
   its ρ first put at xᵀN⁻¹x, the least value (55) allows); no time left → step 4.
   The first attempt of a step is always made, with at least :data:`MIN_SOLVE_FRACTION` of the
   deadline; the time kept back for the work around a solve is measured and bounded
   (:data:`RESERVE_CAP_FRACTION` and the constants after it). A warm-started solve under a
   deadline holds the cone constraints :data:`DEADLINE_MARGIN` (relative) inside their boundary,
   so that an iterate cut short can pass the verification of the problem as formulated.
4. *Fallback*: the previous gain, with ``H_k = H_{k-1}``, ``h_k = h_{k-1}`` and σ = σ_fb (not capped).
   In ``constraint_mode="paper"`` it satisfies (53)-(56), (60) exactly (docs/paper_errata.md, section 2), so it is
   ``certified``; in ``"consistent"`` mode it is certified only if the tightened (54) still holds,
   which is checked in closed form. At k = 0 the "previous" gain is the RCHC gain (51).

Modules: :mod:`.protocol` (the ``reset``/``step`` protocol, argument checks, accepted statuses),
:mod:`.records` (:class:`StepRecord`, :class:`RCHCResult`), :mod:`.rchc`, :mod:`.rcmhhc`, :mod:`.deadline`
(the reserve of a step under a deadline).
"""

from __future__ import annotations

from .deadline import (ANCHOR_MIN_ITERATIONS, ANYTIME_SIGMA_SLACK, DEADLINE_MARGIN, DEADLINE_MARGIN_MAX, FEASIBLE_START_AFTER,
                       FEASIBLE_START_BELOW, IDLE_MIN_ITERATIONS, IDLE_RESERVE_FACTOR, ITERATION_WINDOW,
                       MIN_SOLVE_FRACTION, RESERVE_CAP_FRACTION, RESERVE_DECAY,
                       RESERVE_FLOOR_FRACTION, RESERVE_MARGIN, RESERVE_WINDOW, SEED_STEPS, _Reserve)  # noqa: F401
from .protocol import ACCEPTED_STATUSES, Controller, check_deadline, check_state
from .rchc import RCHC
from .rcmhhc import RCMHHC
from .records import RCHCResult, StepRecord

__all__ = ["StepRecord", "RCHCResult", "RCHC", "RCMHHC", "Controller", "check_deadline", "check_state",
           "ACCEPTED_STATUSES", "RESERVE_CAP_FRACTION", "RESERVE_FLOOR_FRACTION", "RESERVE_MARGIN",
           "RESERVE_WINDOW", "RESERVE_DECAY", "MIN_SOLVE_FRACTION", "SEED_STEPS",
           "DEADLINE_MARGIN", "DEADLINE_MARGIN_MAX", "ANYTIME_SIGMA_SLACK", "FEASIBLE_START_BELOW",
           "ITERATION_WINDOW", "FEASIBLE_START_AFTER", "IDLE_MIN_ITERATIONS", "IDLE_RESERVE_FACTOR",
           "ANCHOR_MIN_ITERATIONS"]
