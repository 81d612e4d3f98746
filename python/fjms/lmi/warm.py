"""Warm-start memory and per-solve time budget of one controller run (issue 10).

Owns :class:`WarmState`: what a warm-starting backend keeps between the per-step solves of one
controller (the previous optimal solve's point, the previous infeasibility certificate, the
congruence coordinates both are expressed in) and the time budget of the solve at hand. The
controller owns one, clears it in ``reset``, and passes it down through
:func:`fjms.lmi.solve_rcmhhc`; nothing here is global, so two controllers in one process (or the
cases of a campaign on any worker) never share a start point.

Imports nothing of :mod:`fjms.lmi` but :mod:`.coordinates` (for the type); the backends read and
write a WarmState, the staged solve only hands it on.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ParameterError
from .coordinates import Coordinates

__all__ = ["WarmState", "WARM_MAX_ITER", "SPENT_BUDGET", "SolvePhases"]

#: Iterations a warm-started solve may take before it is abandoned for the cold start (its
#: iterations still count). On the paper run of ``benches/warm_bench.py --quick`` a warm solve
#: takes a median of 6 iterations (9 before session 13's unit point; a cold one 24–28, at most
#: about 50); one still running at 40 has stalled.
WARM_MAX_ITER = 40

#: Seconds a spent (<= 0) budget becomes: a positive limit the solver reaches at its first check,
#: so the call returns its start point at once (the caller verifies it, or falls back).
SPENT_BUDGET = 1e-6


@dataclass(frozen=True)
class SolvePhases:
    """Wall seconds of the phases of one budgeted attempt (one :meth:`WarmState.set_time_limit`
    followed by one staged solve), from the WarmState's time stamps.

    Attributes
    ----------
    set_data : float
        From the budget being set to the solver's start: the problem's data set in its
        coordinates, the conic data, a kept certificate projected and checked (the whole attempt
        when there was no solver call).
    solve : float
        From the first solver call's start to the last one's return (0 without a solver call;
        with two stages or a warm start abandoned for the cold one, what lies between the calls
        is counted here too).
    verify : float
        From the last solver call's return to the end of the attempt: the point read back and
        transformed, :func:`fjms.lmi.verify`, and whatever the caller did before it took the time.
    solved : bool
        The solver was called (False: e.g. a kept certificate answered the attempt).
    """

    set_data: float
    solve: float
    verify: float
    solved: bool

    @property
    def around(self) -> float:
        """Seconds of the attempt outside the solver (``set_data + verify``)."""
        return self.set_data + self.verify


@dataclass(eq=False)
class WarmState:
    """What a warm-starting backend keeps across the per-step solves of one run.

    Attributes
    ----------
    coords : Coordinates or None
        The congruence coordinates the kept points are in. A point is used only for a solve in
        these very coordinates (the caller holds them fixed while warm starts succeed).
    points : dict
        ``id(sdp) -> (sdp, point)``: the backend's start point for the next solve of that
        compiled problem (for backend ``"ipm"`` a :class:`fjms.conic.WarmPoint`).
    certificates : dict
        ``(id(sdp), tag) -> (sdp, z)``: the last infeasibility certificate met on that problem
        under that tag (the σ = 0 problems are often infeasible several samples in a row); tried
        on the new data before a solve under the same tag.
    tag : hashable
        Set by the caller before a solve: which family of problems it belongs to (RCMHHC: its σ,
        so a σ = 0 certificate is tried on the next σ = 0 problem only).
    stage_coords : Coordinates or None
        The coordinates of the solve at hand (set by the staged solve before each backend call).
    time_limit : float or None
        Seconds the solve at hand may take (set by the controller from its deadline; None: run
        to the tolerances).
    max_iter : int
        :data:`WARM_MAX_ITER` by default.
    margin : float
        Relative margin (>= 0) by which a warm-started solve under :attr:`time_limit` holds the cone
        constraints inside their boundary (backend ``"ipm"``: ``b − margin·‖s_i‖ e_i`` per block,
        ``s`` the start point's slack), so that an iterate cut short by the limit can pass
        :func:`fjms.lmi.verify`; set by the controller (0: the problem as formulated). Ignored
        without a time limit or a start point.
    hold_rho_blocks : bool
        With :attr:`margin`: also hold the cone blocks that ρ_k's variable enters ((55), (56), (60)) inside
        (default True). The controller sets False where they have no inside (c_k = 0, x(k) = 0: ρ = 0 is
        forced); held inside, the problem would then be empty, and its iterates drift out of the other
        blocks while the solver certifies that.
    held_empty : bool
        Set by backend ``"ipm"`` when the last solve certified the problem held inside its cones
        (:attr:`margin`) empty while the problem as formulated was not certified so; cleared by
        :meth:`set_time_limit`. RCMHHC then starts its next steps primal feasible (:attr:`interior`), which
        finds that out without a solve.
    interior : bool
        Backend ``"ipm"``: under :attr:`time_limit`, start a warm solve primal feasible, inside the
        cones, where a kept interior point of the problem allows (so that an iterate cut short is a
        feasible point); without a time limit, find and keep that interior point (one extra solve per
        set of A's values). Set by the controller (RCMHHC's ``feasible_start``, in its warm-up).
    certificate_only : bool
        Backend ``"ipm"``: only try the kept certificate (:meth:`certificate`) on the new data; where it does
        not decide the problem, return at once without a solve (status ``"unknown"``, raw status
        ``"not_decided"``). Set by the controller for one attempt (RCMHHC: σ = 0 under a deadline, where a
        certificate found between samples may settle it for the cost of its check).
    pending : tuple or None
        ``(sdp, coords, point)``: the last iterate of a solve cut short by :attr:`time_limit` that did not
        start primal feasible, kept only once its answer passes verification (:meth:`keep_pending`).
        The solve keeps the older point instead (an unverified iterate outside (53)–(54) spoils the next
        blend), but an older point kept for good went stale as x(k) moved: its blends left the cones
        step after step, every later iterate was held back in turn, and a σ > 0 phase fell back for 20
        steps and more (issue 15). A verified iterate is inside the cones to the checks' tolerance.
    budget_set_at, solve_started, solve_ended : float
        ``time.perf_counter()`` when the time limit was last set, and when the backend's last solve
        under it began and returned (NaN before any): what the controller needs to learn how much
        of a deadline goes to work outside the solver (setting the data before, verifying after).
    """

    coords: Coordinates | None = None
    points: dict[int, tuple[Any, Any]] = field(default_factory=dict)
    certificates: dict[tuple[int, Any], tuple[Any, np.ndarray]] = field(default_factory=dict)
    tag: Any = None
    stage_coords: Coordinates | None = None
    time_limit: float | None = None
    max_iter: int = WARM_MAX_ITER
    margin: float = 0.0
    hold_rho_blocks: bool = True
    held_empty: bool = False
    interior: bool = False
    certificate_only: bool = False
    pending: tuple[Any, Any, Any] | None = None
    budget_set_at: float = math.nan
    solve_started: float = math.nan
    solve_ended: float = math.nan

    def clear(self) -> None:
        """Forget every point, certificate and the coordinates (a new run, or a cold restart)."""
        self.coords = None
        self.stage_coords = None
        self.points.clear()
        self.certificates.clear()
        self.tag = None
        self.time_limit = None
        self.pending = None

    def point(self, sdp: Any, coords: Coordinates) -> Any | None:
        """The kept start point of ``sdp`` if it is in ``coords``, else None.

        Parameters
        ----------
        sdp : HinfSDP
            The compiled problem.
        coords : Coordinates
            The coordinates of the solve at hand; must be the kept :attr:`coords` (identity).

        Returns
        -------
        object or None
            The kept point (backend ``"ipm"``: a :class:`fjms.conic.WarmPoint`), or None.
        """
        if coords is not self.coords:
            return None
        kept = self.points.get(id(sdp))
        return kept[1] if kept is not None and kept[0] is sdp else None

    def keep_point(self, sdp: Any, coords: Coordinates, point: Any) -> None:
        """Keep ``point`` for the next solve of ``sdp``; points in other coordinates are dropped.

        Parameters
        ----------
        sdp : HinfSDP
            The compiled problem.
        coords : Coordinates
            The coordinates ``point`` is in; become :attr:`coords`.
        point : object
            The backend's start point for the next solve.
        """
        if coords is not self.coords:
            self.points.clear()
            self.coords = coords
        self.points[id(sdp)] = (sdp, point)

    def keep_pending(self) -> bool:
        """Keep the :attr:`pending` point (its answer was verified) as :meth:`keep_point` would.

        Returns
        -------
        bool
            False if there was no pending point. The pending point is dropped either way.
        """
        pending, self.pending = self.pending, None
        if pending is None:
            return False
        self.keep_point(*pending)
        return True

    def certificate(self, sdp: Any) -> np.ndarray | None:
        """The last certificate met on ``sdp`` under the current tag.

        Kept in any coordinates: it is re-checked on the new data.

        Parameters
        ----------
        sdp : HinfSDP
            The compiled problem.

        Returns
        -------
        ndarray or None
            The certificate z, or None if none is kept.
        """
        kept = self.certificates.get((id(sdp), self.tag))
        return kept[1] if kept is not None and kept[0] is sdp else None

    def keep_certificate(self, sdp: Any, z: np.ndarray) -> None:
        """Keep the infeasibility certificate ``z`` of ``sdp`` under the current tag.

        Parameters
        ----------
        sdp : HinfSDP
            The compiled problem.
        z : ndarray
            The certificate (stored as a float copy).
        """
        self.certificates[(id(sdp), self.tag)] = (sdp, np.array(z, dtype=float))

    def drop_certificate(self, sdp: Any) -> None:
        """Forget the certificate of ``sdp`` under the current tag (it no longer proves anything).

        Parameters
        ----------
        sdp : HinfSDP
            The compiled problem.
        """
        self.certificates.pop((id(sdp), self.tag), None)

    def set_time_limit(self, seconds: float | None) -> None:
        """The budget of the next solve: None, or seconds (> 0; a spent budget is a tiny positive one).

        Also restarts the time stamps that :meth:`phases` reads (with ``None`` too, so that the
        phases of a solve without a time limit can be measured).

        Parameters
        ----------
        seconds : float or None
            The time limit in seconds; None: run to the tolerances.

        Raises
        ------
        ParameterError
            ``seconds`` not a real number (a bool, a string, ...), NaN or ±inf.
        """
        if seconds is not None:
            if isinstance(seconds, (bool, np.bool_)) or not isinstance(seconds, (int, float, np.integer, np.floating)):
                raise ParameterError(f"time_limit must be None or a number of seconds, got {seconds!r}")
            v = float(seconds)
            if not math.isfinite(v):  # None is "no limit"
                raise ParameterError(f"time_limit must be None or a finite number of seconds, got {v}")
        self.budget_set_at, self.solve_started, self.solve_ended = time.perf_counter(), math.nan, math.nan
        self.time_limit = None if seconds is None else max(v, SPENT_BUDGET)
        self.held_empty = False

    def phases(self, now: float | None = None) -> SolvePhases | None:
        """The phases of the attempt since the last :meth:`set_time_limit`, up to ``now``.

        Parameters
        ----------
        now : float, optional
            End of the attempt, a ``time.perf_counter()`` value (default: the current one).

        Returns
        -------
        SolvePhases or None
            The phases; None if no budget was ever set.
        """
        if math.isnan(self.budget_set_at):
            return None
        t = time.perf_counter() if now is None else float(now)
        if math.isnan(self.solve_started) or math.isnan(self.solve_ended):
            return SolvePhases(max(t - self.budget_set_at, 0.0), 0.0, 0.0, False)
        return SolvePhases(max(self.solve_started - self.budget_set_at, 0.0),
                           max(self.solve_ended - self.solve_started, 0.0),
                           max(t - self.solve_ended, 0.0), True)
