"""RCMHHC: the robust constrained moving-horizon H∞ controller of eq. (59) with (53)-(56), (60), and its
failure policy (the package's notes: solve, retry, raise σ, fall back) under an optional deadline."""

from __future__ import annotations

import math
import time
from typing import Any, Mapping

import numpy as np

from .. import lmi
from .._validate import flag
from ..errors import SolverError, StateError
from ..lmi.warm import SolvePhases
from .deadline import (ANYTIME_SIGMA_SLACK, DEADLINE_MARGIN, FEASIBLE_START_AFTER, FEASIBLE_START_BELOW,
                       ITERATION_WINDOW, MIN_SOLVE_FRACTION, SEED_STEPS, _Reserve)
from .protocol import (_accepted_parts, _check_dmodel, _check_weight, _fallback_sigma, _frozen,
                       _inv_spd, _known_iterations, _record_status, check_deadline,
                       check_deadline_margin, check_state)
from . import idle as _idle
from .rchc import RCHC
from .records import StepRecord

__all__ = ["RCMHHC", "HISTORY_LIMIT"]

#: :attr:`RCMHHC.history` keeps at least this many of the latest solves and at most twice as many
#: (the oldest are dropped in blocks of this size, so that appending stays O(1)). A solve's record is
#: about 3.2 kB (tracemalloc, the paper scenario): a paced run at 100 Hz kept over 1 GB an hour of them
#: without the bound, and every full garbage collection walked all of them.
HISTORY_LIMIT = 5000


class RCMHHC:
    """Robust constrained moving-horizon H∞ controller, eq. (59) with (53)-(56), (60).

    Parameters
    ----------
    dmodel : fjms.lft.DiscreteLFTSystem
        Any discrete LFT system (n states, m inputs, …), e.g. the manipulator's
        :class:`fjms.model.DiscreteLFTModel` or one of :mod:`fjms.examples`.
    rho_f : float
        The constraint level ρ_f > 0 of (54) and (60) (paper: 10).
    chi1, chi2 : float
        Objective weights of χ1 ρ_k + χ2 λ_k², both >= 0, not both 0 (paper: 0.1, 1).
    constraint_mode : {"paper", "consistent"}
        (54) with ρ_f as printed, or with ρ_f(1 + σ) (keeps the constraint guarantee when σ > 0).
    form : {"reduced", "paper"}
        Form of (54)-(56): ``"reduced"`` drops the multipliers V_c and writes (56) as the scalar
        ρ <= c_k, ``"paper"`` keeps the LMIs as printed (docs/paper_errata.md, section 2).
    solver : {"clarabel", "cvxopt"}
        Solver of each step's first attempt (policy step 1).
    backend : str
        Key of :data:`fjms.lmi.BACKENDS` (default :data:`fjms.lmi.DEFAULT_BACKEND` = "ipm", the Rust
        interior-point solver; "cvxpy" = the reference path).
    retry_solver : {"cvxopt", "clarabel", None}
        Solver of the retry (policy step 2).
    sigma_max : float
        Cap of the σ schedule (policy step 3), >= 0.
    max_sigma_tries : int
        At most this many σ values per sample, >= 1.
    solver_opts : mapping, optional
        Options with str keys passed to ``solver`` (a retry with another ``retry_solver`` runs with its
        defaults), also for the RCHC gain (51) of the k = 0 fallback; None: the solver's defaults.
    warm_start : bool
        Start each step's solve from the previous step's point (backend ``"ipm"``; a backend without
        warm start runs cold and records ``warm=False``). False gives the cold solve of every step.
    deadline : float or None
        Seconds of wall time per step (> 0, finite). None: every solve runs to the solver's
        tolerances. With a deadline D the solver's time limit is what is left of D after the step's
        time so far and a measured reserve for setting data before the last solve and verifying
        after it (:attr:`deadline_reserve`: 1.25x the largest such time of the last 4 steps that
        measured one, halved at each step that did not, kept within 0.05 D and 0.5 D; first
        measured by the untimed warm-up of :meth:`reset`); a step's first solve gets at least
        0.25 D whatever the reserve says (:data:`MIN_SOLVE_FRACTION`), so no run of slow steps can
        stop the controller from solving. A solve that reaches its limit returns its last
        iterate, which is verified once (:func:`fjms.lmi.verify`) and applied if it passes
        (``truncated=True``, status kept, ``gap`` recorded), else the fallback (policy step 4),
        whose message names the phases that used the time. The last iterate is the "best" point:
        the embedding's residuals and gap fall monotonically, and one check is all the budget
        allows. In a paced loop the time between samples is used too (:meth:`idle`, which
        :func:`fjms.closed_loop.run_realtime` calls): a step that must raise σ then solves σ_fb
        alone and leaves σ = 0 to it.
    deadline_margin : float
        Under a deadline, a warm-started solve holds every cone constraint this much (relative to
        the start point's slack) inside its boundary, so that an iterate cut short can pass the
        verification of the problem as formulated (:data:`fjms.controllers.deadline.DEADLINE_MARGIN`
        = 3e-7, the default, says why and how it was measured, and what it costs); 0 solves the
        problem as formulated.
        In [0, :data:`~fjms.controllers.deadline.DEADLINE_MARGIN_MAX`). Without a deadline it is
        not used.
    feasible_start : bool
        Under a deadline (backend ``"ipm"``, warm start), start each warm solve primal feasible and
        inside the cones: the kept point blended with an interior point of the problem that the
        untimed warm-up of :meth:`reset` finds once (per set of the conic data's A). Every iterate
        is then a feasible point, so one cut short by the deadline passes verification far more
        often (the record's message says "feasible start"); a full solve takes a few iterations more.
        Used where the step's first solve is expected to get fewer than
        :data:`~fjms.controllers.deadline.FEASIBLE_START_BELOW` iterations (by the time per iteration of
        the last timed solves; before any, always): a faster machine solves to tolerance from the usual
        warm start instead. Where no blend is inside the cones, the usual warm start. Without a deadline
        it is not used.

    Attributes
    ----------
    deadline_reserve : float
        Seconds of the deadline kept back from the solver at the next step (0 without a deadline).
    last_step_time : float
        Wall seconds of the last :meth:`step` by the controller's own clock (NaN before any).
    last_phases : tuple of (float, fjms.lmi.warm.SolvePhases)
        σ and phases of each attempt of the last step that had a WarmState (warm start, or any
        attempt under a deadline); what the reserve is measured from.
    history : list of fjms.lmi.LMISolution
        The solves since :meth:`reset`, in order: the latest :data:`HISTORY_LIMIT` at least and
        2 · :data:`HISTORY_LIMIT` at most (a long run drops the oldest). Each step's
        :class:`StepRecord` says what was applied.
    """

    def __init__(
        self,
        dmodel: Any,
        rho_f: float = 10.0,
        chi1: float = 0.1,
        chi2: float = 1.0,
        constraint_mode: str = "paper",
        form: str = "reduced",
        solver: str = "clarabel",
        *,
        backend: str = lmi.DEFAULT_BACKEND,
        retry_solver: str | None = "cvxopt",
        sigma_max: float = 1e3,
        max_sigma_tries: int = 6,
        solver_opts: Mapping[str, Any] | None = None,
        warm_start: bool = True,
        deadline: float | None = None,
        deadline_margin: float = DEADLINE_MARGIN,
        feasible_start: bool = True,
    ) -> None:
        self.dmodel = _check_dmodel(dmodel)
        dims = lmi.model_dims(self.dmodel)  # the sizes the LMI layer reads off the matrices (cached)
        self.n, self.m = dims.n, dims.m
        self.rho_f = lmi.check_rho_f(rho_f)
        self.warm_start = flag("warm_start", warm_start)
        self.deadline = check_deadline(deadline)
        self.deadline_margin = check_deadline_margin(deadline_margin)
        self.feasible_start = flag("feasible_start", feasible_start)
        self._seed_interior = False
        self.chi1, self.chi2 = lmi.check_weights(chi1, chi2)
        self.constraint_mode = lmi._check_choice("constraint_mode", constraint_mode, lmi.CONSTRAINT_MODES)
        self.form = lmi._check_choice("form", form, lmi.FORMS)
        self.solver = lmi._check_choice("solver", solver, lmi.SOLVERS)
        self.backend = lmi._check_backend(backend)
        if retry_solver is not None:
            lmi._check_choice("retry_solver", retry_solver, lmi.SOLVERS)
        self.retry_solver = retry_solver
        self.sigma_max = _check_weight("sigma_max", sigma_max)
        # <= 100: the schedule doubles σ each try (2^100 exceeds any useful σ; unbounded would never end)
        self.max_sigma_tries = lmi._int_at_least("max_sigma_tries", max_sigma_tries, 1, 100)
        self.solver_opts = lmi.check_solver_opts(solver_opts)
        self._rchc: RCHC | None = None
        self._warm = lmi.WarmState()
        self._reserve = _Reserve()  # measured time around the last solve of recent steps
        # (σ, phases, perf_counter at its end) of this step's budgeted attempts
        self._phases: list[tuple[float, SolvePhases, float]] = []
        self._last_around: float | None = None  # this step's time around its last solve [s]
        self._seeding = False  # inside reset's warm-up (_seed)
        self._iteration_times: list[float] = []  # seconds per solver iteration of the latest timed solves
        self._interior_now = False  # this step's warm solves start primal feasible (_use_feasible_start)
        self._feasible_until = 0  # steps k below this start feasible (FEASIBLE_START_AFTER)
        # (x, c_k, coordinates, k) of the last step if it applied σ_fb's answer under a deadline: the σ = 0 problem
        # idle() solves; and idle()'s note for the next step's record
        self._sigma0_job: tuple[np.ndarray, float | None, lmi.Coordinates | None, int] | None = None
        self._idle_note = ""
        self._idle_points: tuple[Any, dict] | None = None  # (coordinates, points) of an undecided idle() solve
        # (x, c_k, N_k, k) of the last σ = 0 step answered to tolerance: what idle() re-anchors on; and the
        # re-anchoring under way: (its coordinates, the points of its last solve cut short)
        self._anchor_job: tuple[np.ndarray, float | None, np.ndarray, int] | None = None
        self._anchor: tuple[Any, dict] | None = None
        self._idle_sigma0_feasible = False  # idle() found σ = 0 feasible at the last sample
        self._idle_active = False  # idle() has been called since reset: σ = 0 is decided between samples
        self.last_step_time = math.nan
        self.last_phases: tuple[tuple[float, SolvePhases], ...] = ()
        self._reset_state()
        self._started = False

    # -- state ---------------------------------------------------------------------------------
    def _reset_state(self, keep_warm: bool = False) -> None:
        self.k = 0
        self.H_prev: np.ndarray | None = None  # H_{k-1}
        self.h0: float = 0.0
        self.h_prev: float = 0.0  # h_{k-1}
        # h0 - h_{k-1}, the slack (56) has accumulated, kept as its own sum: formed as h0 - h_prev it carries
        # the rounding of h0 (1e-16 h0), which swamps c_k once x'H x is that small (a converged regulator)
        self.h_slack: float = 0.0
        self.prev: dict[str, Any] | None = None  # last applied solution (K, N, lam, min_eig, solver)
        self._coords: lmi.Coordinates | None = None
        self._coords_N: np.ndarray | None = None  # N_k of the last answer, made coordinates when asked (coords)
        self.history: list[lmi.LMISolution] = []
        self._sigma0_job, self._idle_note, self._idle_sigma0_feasible, self._idle_points = None, "", False, None
        self._anchor_job, self._anchor = None, None
        if not keep_warm:
            self._warm.clear()

    @property
    def coords(self) -> lmi.Coordinates | None:
        """The coordinates of the next cold solve (L = chol(N_k) of the last applied answer).

        Built by :meth:`fjms.lmi.Coordinates.from_N` (source ``"previous"``) when first asked for:
        while warm starts hold their own coordinates fixed (:attr:`fjms.lmi.WarmState.coords`) no
        step needs them. None before any answer, or where N_k gives none.
        """
        if self._coords is None and self._coords_N is not None:
            N, self._coords_N = self._coords_N, None
            try:
                self._coords = lmi.Coordinates.from_N(N, lmi.model_matrices(self.dmodel), source="previous")
            except (SolverError, np.linalg.LinAlgError):
                self._coords = None
        return self._coords

    @coords.setter
    def coords(self, value: lmi.Coordinates | None) -> None:
        self._coords, self._coords_N = value, None

    def _rchc_gain(self) -> RCHC:
        if self._rchc is None:
            self._rchc = RCHC(self.dmodel, self.rho_f, solver=self.solver, form=self.form, backend=self.backend,
                              retry_solver=self.retry_solver, solver_opts=self.solver_opts)
        return self._rchc

    def reset(self, x0: Any) -> None:
        """Start a new run at k = 0 ((56) is absent at k = 0, h0 is set there).

        Clears the warm-start memory and solves the RCHC gain (51), the k = 0 fallback, here rather
        than inside a timed step (once per controller; if (51) has no verified solution the
        SolverError is raised only when that fallback is needed, as before). With ``warm_start``
        or a ``deadline`` it also runs :data:`SEED_STEPS` steps at x0 untimed and discards them but
        for their warm points and the deadline's reserve (:meth:`_seed`), so no timed step
        compiles a problem, starts cold or pays a first call, and the first timed step knows what
        setting data and verifying cost on this machine.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state x(0) of the run (validated; the warm-up steps are taken at it).
        """
        x0 = check_state(x0, "x0", self.n)
        self._reset_state()
        self._iteration_times = []  # measured again in this run's timed steps
        self._feasible_until = 0
        self._idle_active = False
        try:
            self._rchc_gain().solve()
        except SolverError:
            pass  # raised again by _fallback at k = 0 if (59) fails there too
        self._started = True
        if self.warm_start or self.deadline is not None:
            self._seed(x0)

    def _seed(self, x0: np.ndarray) -> None:
        """:data:`SEED_STEPS` steps at x0 without a deadline, then the state of a fresh run again,
        the warm points kept: the first timed steps find both per-step problems (without and with
        (56)) compiled, their conic-data maps and solver work spaces built and a start point for
        each. The reserve is the last seed step's time around its solve (the earlier ones carry
        the first-call costs); none measured: the ceiling. The time per solver iteration that the first
        timed step chooses its start by is the last seed solve's too. Nothing of these steps is applied
        or recorded."""
        deadline, self.deadline = self.deadline, None
        last: float | None = None
        self._seeding = True
        self._seed_interior = deadline is not None and self.feasible_start
        try:
            for _ in range(SEED_STEPS):
                self.step(x0)
                last = self._last_around
        except SolverError:
            self._warm.clear()  # no verified answer at x0 (raised at k = 0 again, in the run)
        finally:
            self.deadline = deadline
            self._seeding = False
            self._reset_state(keep_warm=True)
            self._reserve.clear()
            if last is not None:
                self._reserve.update(last, deadline)
            # the time per iteration of the last seed solve (the earlier ones pay first calls and find the
            # interior points): what the first timed step's choice of start goes by (FEASIBLE_START_BELOW)
            self._iteration_times = self._iteration_times[-1:]

    def sigma_schedule(self, x: np.ndarray) -> list[float]:
        """The σ values tried at this sample (policy step 3), ascending, all <= sigma_max.

        Parameters
        ----------
        x : ndarray, shape (n,)
            State x(k) of the sample.

        Returns
        -------
        list of float
            ``[0, σ_fb, 2σ_fb + 1, ...]`` (σ_fb only when > 0 and H_{k-1} exists), at most ``max_sigma_tries``
            values, those above ``sigma_max`` left out; ``[0.0]`` if none is left.
        """
        x = lmi._check_x_magnitude(check_state(x, "x", self.n))
        return self._sigma_schedule(None if self.H_prev is None else _fallback_sigma(self.H_prev, x, self.rho_f))

    def _sigma_schedule(self, sfb: float | None) -> list[float]:
        """:meth:`sigma_schedule` from σ_fb (None without H_{k-1})."""
        out = [0.0]
        s = 0.0
        if sfb is not None and sfb > 0.0:
            s = sfb
            out.append(s)
        while len(out) < self.max_sigma_tries:
            s = 2.0 * s + 1.0
            out.append(s)
        return [v for v in out if v <= self.sigma_max] or [0.0]

    def fallback_sigma(self, x: np.ndarray) -> float:
        """The fallback σ_fb = max(0, x(k)ᵀH_{k-1}x(k)/ρ_f − 1): the previous solution satisfies (60) with it.

        Parameters
        ----------
        x : ndarray, shape (n,)
            State x(k) of the sample.

        Returns
        -------
        float
            The fallback σ_fb >= 0 (σ of the fallback of policy step 4, not capped by ``sigma_max``).

        Raises
        ------
        SolverError
            There is no H_{k-1} yet (no gain applied since reset).
        """
        x = lmi._check_x_magnitude(check_state(x, "x", self.n))
        if self.H_prev is None:
            raise SolverError("fallback_sigma needs H_{k-1}: no gain has been applied since reset(x0)")
        return _fallback_sigma(self.H_prev, x, self.rho_f)

    # -- one sample ----------------------------------------------------------------------------
    def _keep(self, sol: lmi.LMISolution) -> None:
        """Append a solve to :attr:`history` (bounded by :data:`HISTORY_LIMIT`)."""
        self.history.append(sol)
        if len(self.history) > 2 * HISTORY_LIMIT:
            del self.history[:-HISTORY_LIMIT]

    def _attempt(self, x: np.ndarray, sigma: float, ck: float | None, solver: str,
                 coords: lmi.Coordinates | None, retry_seeds: bool,
                 warm: lmi.WarmState | None = None, max_stages: int = 2) -> lmi.LMISolution:
        # A crashing backend/solver is "unknown" inside lmi (narrow guard around the solver call).
        return lmi.solve_rcmhhc(
            self.dmodel, x, rho_f=self.rho_f, sigma=sigma, ck=ck, chi1=self.chi1, chi2=self.chi2,
            constraint_mode=self.constraint_mode, form=self.form, solver=solver, backend=self.backend,
            solver_opts=self.solver_opts if solver == self.solver else None, coords=coords,
            max_stages=max_stages, retry_seeds=retry_seeds, warm=warm,
        )

    def _budget(self, t_start: float, first: bool = False, ck: float | None = None) -> lmi.WarmState | None | bool:
        """The WarmState of the next attempt: the run's memory (warm start) or a fresh one carrying
        only the time budget (cold with a deadline), None (cold, no deadline); False when the
        deadline leaves no time for another solve. The attempt may use the time left; the step's
        ``first`` attempt gets at least :data:`MIN_SOLVE_FRACTION` of the deadline, even
        with no time left. Its time stamps (:meth:`fjms.lmi.WarmState.phases`) are restarted, with
        or without a deadline, so that the phases of the attempt can be measured. With c_k = 0
        (``ck``; x(k) = 0 after a step at rest, the paper run's k = 1) (55) and (56) pin ρ to 0, so
        their blocks have no inside: the margin holds only the others inside (held inside too, the
        problem is empty; a solve of 19 iterations then ended outside (53), issue 15)."""
        if self.deadline is None:
            if not self.warm_start:
                if not self._seeding:
                    return None
                w = lmi.WarmState()  # cold, but its phases measured for the reserve (no point to start from)
            else:
                w = self._warm
            w.set_time_limit(None)  # a deadline set for an earlier run (run_realtime) is over
            w.interior = self._seeding and self._seed_interior  # the warm-up finds the interior points
            return w
        left, limit = self._time_left(t_start, first)
        if not first and left <= 0.0:
            return False
        w = self._warm if self.warm_start else lmi.WarmState()
        w.set_time_limit(limit)
        w.margin = self.deadline_margin
        w.hold_rho_blocks = ck != 0.0
        w.interior = self._interior_now
        return w

    def _use_feasible_start(self, t_start: float) -> bool:
        """Whether this step's warm solves start primal feasible: ``feasible_start``, and the first solve's
        time limit expected to hold fewer than :data:`FEASIBLE_START_BELOW` iterations at the largest time
        per iteration of the last :data:`ITERATION_WINDOW` solves (none measured: True), or one of the
        :data:`FEASIBLE_START_AFTER` steps after a fallback or an empty held problem."""
        if not self.feasible_start or self.deadline is None:
            return False
        if not self._iteration_times or self.k < self._feasible_until:
            return True
        return self._time_left(t_start, True)[1] < FEASIBLE_START_BELOW * max(self._iteration_times)

    def _sigma0_certificate_kept(self) -> bool:
        """A σ = 0 infeasibility certificate is kept (:attr:`fjms.lmi.WarmState.certificates`, tag 0)."""
        return any(tag == 0.0 for _, tag in self._warm.certificates)

    def _certificate_attempt(self, x: np.ndarray, ck: float | None, coords: lmi.Coordinates | None,
                             t_start: float) -> lmi.LMISolution:
        """σ = 0 decided by the kept certificate alone (:attr:`fjms.lmi.WarmState.certificate_only`): status
        ``"infeasible"`` where the certificate, projected onto the new data, passes its check; else a non-answer
        without a solve. Its phases are measured as a budgeted attempt's."""
        warm = self._budget(t_start, first=True, ck=ck)
        if not isinstance(warm, lmi.WarmState):  # pragma: no cover - a deadline always gives a WarmState
            raise StateError("internal: no WarmState for the certificate attempt")
        warm.tag, warm.certificate_only = 0.0, True
        try:
            sol = self._attempt(x, 0.0, ck, self.solver, coords, False, warm)
        finally:
            warm.certificate_only = False
        t_done = time.perf_counter()
        ph = warm.phases(t_done)
        if ph is not None:
            self._phases.append((0.0, ph, t_done))
        return sol

    def idle(self, until: float) -> bool:
        """Use the time before the next sample: decide σ = 0 of the last sample, or re-anchor the warm start.

        The work is in :mod:`fjms.controllers.idle`.

        After a step that applied σ_fb's answer under a deadline, this solves that sample's σ = 0 problem (its
        x(k), c_k and coordinates, from the kept point, not held inside its cones); a certificate it finds is
        kept, and the next step tries it first on its own data (projected and checked there, without a solve):
        where it proves σ = 0 infeasible, σ_fb alone gets that step's budget; where σ = 0 was feasible, the next
        step solves σ = 0 in its time left after σ_fb. Once this method has been called, a σ > 0 step leaves
        σ = 0 to it (:meth:`fjms.controllers.RCMHHC.step`; without calls, it solves σ = 0 in its own time left,
        which was rarely enough to certify it: ``benches/warm_bench.py --quick``, ``[deadline]``).

        After a σ = 0 step answered to tolerance, it solves that sample's problem cold in coordinates from its
        N_k (:meth:`fjms.lmi.Coordinates.from_N`); at a verified optimum, that point and those coordinates are
        the next step's warm start. Not where the steps may start primal feasible (``feasible_start``), from the
        interior point the warm-up found in its coordinates, which new ones do not have: in the steps after a
        fallback, and where a step's budget holds fewer than
        :data:`fjms.controllers.deadline.ANCHOR_MIN_ITERATIONS` iterations at the median time per iteration of
        the last solves (a slower or loaded machine).

        The time limit of each solve is what is left before ``until`` after
        :data:`fjms.controllers.deadline.IDLE_RESERVE_FACTOR` times the reserve (:attr:`deadline_reserve`); cut
        short, it goes on from its last iterate at the next call. But for a certificate and a re-anchoring's
        verified optimum, nothing of a solve here is kept (the warm points, coordinates and a pending point
        stay the step's), and nothing of it is applied. The solve is in :attr:`history`, and the next step's
        record says what it found ("between samples after k=…").

        It does nothing (returns False) without a deadline, after a step that left no job, or where the time
        before ``until`` holds fewer than :data:`fjms.controllers.deadline.IDLE_MIN_ITERATIONS` solver
        iterations at the measured time per iteration.

        Parameters
        ----------
        until : float
            A ``time.perf_counter()`` instant [s]: the next sample's due time.

        Returns
        -------
        bool
            Whether a solve ran.

        Raises
        ------
        ParameterError
            ``until`` not a finite real number.
        """
        return _idle.run(self, until)

    def _time_left(self, t_start: float, first: bool) -> tuple[float, float]:
        """(seconds of the deadline left after the step's time so far and the reserve, the time limit of
        the next solve: that, but at least :data:`MIN_SOLVE_FRACTION` of the deadline for the step's
        ``first`` solve). Only under a deadline."""
        if self.deadline is None:
            raise StateError("internal: _time_left without a deadline")
        left = self.deadline - (time.perf_counter() - t_start) - self.deadline_reserve
        return left, max(left, MIN_SOLVE_FRACTION * self.deadline) if first else left

    @property
    def deadline_reserve(self) -> float:
        """Seconds of the deadline kept back from the solver now (0 without a deadline).

        1.25x the largest time around the last solve of the last 4 steps that measured one, within
        [0.05, 0.5] of the deadline (:data:`RESERVE_CAP_FRACTION` and the constants after it).
        """
        return 0.0 if self.deadline is None else self._reserve.value(self.deadline)

    def _time_note(self, t_start: float, t_end: float) -> str:
        """Where a step's time went, for the message of a fallback under a deadline: each budgeted
        attempt's phases in ms, the rest of the step, the reserve, and the phase that took the most."""
        ms = 1e3
        parts, largest = [], ("the controller outside the attempts", 0.0)
        inside = 0.0
        for sigma, ph, _ in self._phases:
            if ph.solved:
                parts.append(f"sigma={sigma:g}: set data {ph.set_data * ms:.1f} ms, solve {ph.solve * ms:.1f} ms, "
                             f"verify {ph.verify * ms:.1f} ms")
                named = (("set data", ph.set_data), ("solve", ph.solve), ("verify", ph.verify))
            else:
                parts.append(f"sigma={sigma:g}: set data and certificate check {ph.set_data * ms:.1f} ms (no solve)")
                named = (("set data", ph.set_data),)
            inside += ph.set_data + ph.solve + ph.verify
            for name, v in named:
                if v > largest[1]:
                    largest = (f"{name} (sigma={sigma:g})", v)
        rest = max((t_end - t_start) - inside, 0.0)
        if rest > largest[1]:
            largest = ("the controller outside the attempts", rest)
        return (f"deadline {self.deadline * ms:.3g} ms: {(t_end - t_start) * ms:.1f} ms used ("
                + "; ".join(parts + [f"outside the attempts {rest * ms:.1f} ms"])
                + f"), reserve {self.deadline_reserve * ms:.1f} ms; most in {largest[0]}: {largest[1] * ms:.1f} ms")

    def step(self, x: Any) -> tuple[np.ndarray, StepRecord]:
        """Solve (59) at x(k) with the failure policy (module notes, policy steps 1-4).

        Parameters
        ----------
        x : array_like, shape (n,)
            State x(k) of the plant at this sample, |x_i| <= 1e100.

        Returns
        -------
        K : ndarray, shape (m, n)
            Finite verified gain applied as u(k) = K x(k) (eq. 58): the answer of (59), or the previous
            gain in a fallback (k = 0: the RCHC gain (51)).
        record : StepRecord
            The step's λ_k, ρ_k, σ_k, status, solves, retries, times and whether it fell back.

        Raises
        ------
        ParameterError, ShapeError
            x not finite / not (n,), or some |x_i| > 1e100.
        SolverError
            Only at k = 0 if neither (59) nor the RCHC fallback (51) has a verified solution.
        StateError
            ``step`` before ``reset``.
        """
        x = lmi._check_x_magnitude(check_state(x, "x", self.n))
        if not self._started:
            raise StateError("RCMHHC.step(x) called before reset(x0): call reset(x0) to start a run")
        t_start = time.perf_counter()
        self._phases = []
        self._last_around = None
        try:
            return self._step(x, t_start)
        finally:
            # the reserve: the time around the step's last solve, its data set before it and all
            # after it (the answer read and verified, later attempts without a solver call, the
            # bookkeeping); a step without a solver call measures nothing (the reserve decays)
            now = time.perf_counter()
            self.last_step_time = now - t_start
            self.last_phases = tuple((sigma, ph) for sigma, ph, _ in self._phases)
            solved = [(ph, t_done) for _, ph, t_done in self._phases if ph.solved]
            if solved:
                ph, t_done = solved[-1]
                self._last_around = ph.set_data + ph.verify + max(now - t_done, 0.0)
            self._reserve.update(self._last_around, self.deadline)

    def _step(self, x: np.ndarray, t_start: float) -> tuple[np.ndarray, StepRecord]:
        self._sigma0_job = None  # the last step's σ = 0 is no longer this one's question
        self._anchor_job = None
        ck = None
        if self.H_prev is not None:
            ck = max(float(x @ self.H_prev @ x) + self.h_slack, 0.0)
        t, solves, retries, infeasible = 0.0, 0, 0, 0
        attempts: list[lmi.LMISolution] = []
        msgs: list[str] = []
        chosen: lmi.LMISolution | None = None
        sigma_used = 0.0
        last_solver = self.solver
        # warm: the coordinates the kept points are in, held fixed while warm starts succeed
        coords = self._warm.coords if (self.warm_start and self._warm.coords is not None) else self.coords
        # σ_fb once a step (x was checked by step)
        sfb = None if self.H_prev is None else _fallback_sigma(self.H_prev, x, self.rho_f)
        schedule = self._sigma_schedule(sfb)
        fb_next = len(schedule) > 1 and sfb is not None and schedule[1] == sfb
        # with a deadline, wherever σ_fb > 0 follows σ = 0: σ_fb first (the previous answer is
        # feasible there, so a warm start converges), then σ = 0 in the time left, whose verified
        # answer replaces σ_fb's. σ = 0 first spent the budget on a certificate most of the time,
        # also at the first step of a σ > 0 phase: with a deadline of 3-4 solver iterations a step
        # (benches/warm_bench.py --quick --budget 3,4) 4 fallbacks of 150 against 1 in this order
        anytime = self.deadline is not None and fb_next
        self._interior_now = self._use_feasible_start(t_start)
        settled0 = False  # σ = 0 certified infeasible at this step by a kept certificate
        feasible0, self._idle_sigma0_feasible = self._idle_sigma0_feasible, False
        if self._idle_note:
            msgs.append(self._idle_note)
            self._idle_note = ""
        # σ = 0 in the time left after σ_fb, at this step: where nothing decides it between samples (no idle()
        # calls), or where idle() found it feasible at the last sample (its answer is no longer this sample's).
        # Else idle() decides it: a σ = 0 solve in the time left rarely reached a certificate, and took the time
        # idle() needs (its solves go on from one sample to the next, so short idle times add up)
        in_step0 = not self._idle_active or feasible0
        if anytime and not feasible0 and self._sigma0_certificate_kept():
            # a σ = 0 certificate kept (found between samples by idle(), or at an earlier step) is tried on
            # this step's data first, for the cost of its check: where it proves σ = 0 infeasible, σ_fb
            # alone gets the budget, without a second solve of σ = 0 in the time left
            sol = self._certificate_attempt(x, ck, coords, t_start)
            attempts.append(sol)
            self._keep(sol)
            t += sol.solve_time
            solves += sol.stages
            if sol.status == "infeasible":
                infeasible += 1
                settled0 = True
            else:
                msgs.append(f"sigma=0 {sol.message}")
        if anytime:
            # from a feasible start, σ_fb a little inside (60)'s boundary (ANYTIME_SIGMA_SLACK)
            inside = self._interior_now or self.deadline_margin > 0.0
            first = (1.0 + schedule[1]) * (1.0 + ANYTIME_SIGMA_SLACK) - 1.0 if inside else schedule[1]
            anytime = in_step0 and not settled0  # else σ_fb alone: σ = 0 certified here, or left to idle()
            schedule = ([first, schedule[0]] if anytime else [first]) + schedule[2:]
        for i, sigma in enumerate(schedule):
            warm = self._budget(t_start, first=(i == 0), ck=ck)
            if warm is False:
                msgs.append(f"deadline {self.deadline:g} s reached before sigma={sigma:g}")
                break
            if warm is not None:
                warm.tag = sigma  # a kept certificate is tried on a problem of the same σ only
            sol = self._attempt(x, sigma, ck, self.solver, coords, False, warm)
            if warm is not None:
                t_done = time.perf_counter()
                ph = warm.phases(t_done)
                if warm.held_empty:
                    self._feasible_until = self.k + 1 + FEASIBLE_START_AFTER
                if ph is not None:
                    self._phases.append((float(sigma), ph, t_done))
                    if ph.solved and sol.iterations > 0 and (self.deadline is not None or self._seeding):
                        # the solver's time per iteration on this machine now (FEASIBLE_START_BELOW)
                        self._iteration_times = (self._iteration_times + [ph.solve / sol.iterations])[-ITERATION_WINDOW:]
            tries = [sol]
            if not sol.accepted and sol.status != "infeasible" and self.deadline is None:
                retries += 1
                if self.retry_solver is not None:
                    tries.append(self._attempt(x, sigma, ck, self.retry_solver, sol.coordinates, False))
                else:
                    tries.append(self._attempt(x, sigma, ck, self.solver, None, True))
            for s in tries:
                attempts.append(s)
                t += s.solve_time
                solves += s.stages
                last_solver = s.solver
                self._keep(s)
                if s.status == "infeasible":
                    infeasible += 1
                elif not s.accepted:
                    msgs.append(f"sigma={sigma:g} {s.solver}: {s.status}/{s.raw_status} {s.message}".strip())
            ok = [s for s in tries if s.accepted]
            if ok:
                chosen = ok[0]
                sigma_used = sigma
                if anytime and i == 0:
                    continue  # σ = 0 next, if the deadline leaves time for it
                break
            if anytime and chosen is not None:
                break  # σ = 0 gave no verified answer: σ_fb's stands
        if self.warm_start and any(s.message.startswith("warm start abandoned") for s in attempts):
            # a warm start stalled: the kept coordinates have gone stale; the next step starts cold
            # in fresh coordinates (from this step's N), which anchor the warm starts after it
            self._warm.clear()
        iters = _known_iterations(attempts)
        if chosen is not None and sigma_used > 0.0 and fb_next and self.deadline is not None and self.warm_start:
            # σ = 0 at this sample for idle() to decide, or to certify again (a certificate of this sample's data
            # holds on the next sample's more often than one of an earlier sample's)
            self._sigma0_job = (x.copy(), ck, coords, self.k)
        if chosen is not None and sigma_used == 0.0 and not chosen.truncated and ck is not None \
                and self.deadline is not None and self.warm_start and self._warm.coords is not None \
                and chosen.N is not None:
            # for idle() to re-anchor on; from k = 1 on, where the problem has (56) as at every later step (a
            # point of k = 0's problem, without it, would be no start for them)
            self._anchor_job = (x.copy(), ck, np.array(chosen.N, dtype=float), self.k)
        if chosen is not None:
            return self._apply(x, chosen, sigma_used, ck, iters, t, solves, retries, infeasible, msgs)
        if self.deadline is not None:
            msgs.append(self._time_note(t_start, time.perf_counter()))
            self._feasible_until = self.k + 1 + FEASIBLE_START_AFTER
        return self._fallback(x, iters, t, solves, retries, infeasible, msgs, last_solver)

    def _apply(self, x: np.ndarray, sol: lmi.LMISolution, sigma: float, ck: float | None, iters: int, t: float,
               solves: int, retries: int, infeasible: int, msgs: list[str]) -> tuple[np.ndarray, StepRecord]:
        """Accept a verified optimum: H_k = N_k⁻¹, h_k by the recursion of (56), next coordinates from N_k."""
        K, N, ver = _accepted_parts(sol)
        Hk = _inv_spd(N)
        xHx = float(x @ Hk @ x)
        if self.H_prev is None:
            self.h0 = xHx
            self.h_prev = xHx
            self.h_slack = 0.0
        else:
            drop = float(x @ self.H_prev @ x) - xHx  # h_{k-1} - h_k
            self.h_prev = self.h_prev - drop
            self.h_slack = self.h_slack + drop
        self.H_prev = Hk
        self._coords, self._coords_N = None, N
        self.prev = {"K": _frozen(K), "N": _frozen(N), "lam": sol.lam, "min_eig": ver.min_eig,
                     "solver": sol.solver}
        # an answer of a problem held inside its cones (deadline_margin), solved from a feasible start
        # (feasible_start) or with ρ put at its least value for N (a truncated one), says so in the
        # step's record too
        held = [part for part in sol.message.split("; ")
                if part.startswith(("cones held ", "cones not held ", "held inside, empty ", "feasible start ",
                                    "rho set to "))]
        rec = StepRecord(
            backend=self.backend,
            lam=sol.lam,
            rho=sol.rho,
            sigma=float(sigma),
            solver=sol.solver,
            status=_record_status(sol.status),
            iterations=iters,
            solve_time=t,
            min_eig=ver.min_eig,
            verified=True,
            fallback=False,
            certified=True,
            ellipsoid=(xHx / sol.rho) if sol.rho > 0 else 0.0,
            k=self.k,
            solves=solves,
            retries=retries,
            infeasible=infeasible,
            message="; ".join(msgs + held[:3]),
            ck=float("nan") if ck is None else float(ck),
            gap=float(sol.gap),
            truncated=sol.truncated,
            warm=sol.warm,
        )
        self.k += 1
        return K.copy(), rec

    def _fallback(self, x: np.ndarray, iters: int, t: float, solves: int, retries: int, infeasible: int,
                  msgs: list[str], last_solver: str) -> tuple[np.ndarray, StepRecord]:
        """Policy step 4: re-use the previous gain (k = 0: the RCHC gain) with H_k = H_{k-1}, h_k = h_{k-1}."""
        if self.prev is None:
            # k = 0: the previous gain of an empty history is the RCHC gain (51) (same ρ_f, form),
            # solved in reset (its iterations and time are not this step's)
            res = self._rchc_gain().solve()  # raises SolverError if there is none
            self.prev = {"K": res.K.copy(), "N": res.N.copy(), "lam": res.lam,
                         "min_eig": res.verification.min_eig, "solver": res.solver}
            H_prev = _inv_spd(res.N)
            self.H_prev = H_prev
            self.h0 = self.h_prev = float(x @ H_prev @ x)
            self.h_slack = 0.0
        elif self.H_prev is None:  # prev and H_prev are set together in _apply and above
            raise SolverError("internal: a previous gain without H_{k-1}")
        else:
            H_prev = self.H_prev
        sfb = _fallback_sigma(H_prev, x, self.rho_f)
        rho = float(x @ H_prev @ x)
        ck = rho + self.h_slack if self.k > 0 else float("nan")
        if self.constraint_mode == "paper":
            certified = True  # (53), (54) unchanged; (55) with ρ = xᵀH x; (56) as h0 >= h_{k-1}
        else:
            zb = lmi.ellipsoid_bounds(self.dmodel, self.prev["N"], self.prev["K"], self.rho_f * (1.0 + sfb))
            certified = bool(np.all(zb <= 1.0 + 1e-9))
        # H_k = H_{k-1}, h_k = h_{k-1}: nothing to update.
        rec = StepRecord(
            backend=self.backend,
            lam=float(self.prev["lam"]),
            rho=rho,
            sigma=sfb,
            solver=last_solver,
            status="fallback",
            iterations=iters,
            solve_time=t,
            min_eig=float(self.prev["min_eig"]),
            verified=True,
            fallback=True,
            certified=certified,
            ellipsoid=(rho / rho) if rho > 0 else 0.0,
            k=self.k,
            solves=solves,
            retries=retries,
            infeasible=infeasible,
            message="; ".join(msgs),
            ck=ck,
        )
        self.k += 1
        K = self.prev["K"].copy()
        if not np.all(np.isfinite(K)):  # pragma: no cover - verified gains are finite
            raise SolverError("internal: fallback gain not finite")
        return K, rec
