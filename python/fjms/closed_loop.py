"""The closed loop on the nonlinear plant: :func:`run`, :func:`run_realtime`, :class:`ClosedLoopResult`, and
:func:`build_controller`.

:func:`run` closes the loop of any controller with the ``reset(x0)`` / ``step(x) -> (K, record)`` protocol on the
*nonlinear* two-link flexible-joint plant of eq. (3)-(4) (Rust core, :mod:`fjms.plant`) over a
:class:`fjms.scenario.Scenario` and returns a :class:`ClosedLoopResult` with per-sample arrays. It reads as
set-up (:func:`_set_up`, :class:`_Samples`), the step loop (:func:`_loop_per_step`, or :func:`_loop_batched` for a
fixed gain) and the assembly of the result (:func:`_assemble`).  :func:`run_realtime` is the same set-up,
per-step loop and assembly, paced at ``scenario.Ts`` of wall-clock time by a :class:`_Clock`, with a per-step
deadline given to the controller and the previous gain applied when a step overruns Ts.

This module owns the loop and its result, not the scenario: :class:`Scenario` and its validation live in
:mod:`fjms.scenario` and are re-exported here (``fjms.closed_loop.Scenario`` keeps working). It imports only
:mod:`fjms.scenario`, the model/plant layer and (inside :func:`build_controller`) :mod:`fjms.controllers`; never
campaign, report, plots or cli. (About 870 lines, over the ~600 guide: the result's summaries and long-format
frame and the paced loop are kept beside the loop that fills their arrays.)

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
  done in ``reset`` is not timed).  The loop sleeps until the due instant; if it is already past (the previous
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
* :func:`run` is not paced: ``deadline_met`` is all True, ``deadline_misses`` 0, ``realtime`` False,
  ``sample_lag`` NaN; ``compute_time`` is still measured.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import model, plant
from ._validate import real_array, real_scalar
from .errors import ParameterError, ShapeError, StateError
from .params import Params, params_or_default
from .scenario import CONSTRAINT_MODES, MAX_STEPS, Scenario, _check_scenario  # noqa: F401 (re-exported)

__all__ = [
    "Scenario",
    "ClosedLoopResult",
    "run",
    "run_realtime",
    "build_controller",
    "CONSTRAINT_MODES",
    "CONTROLLER_NAMES",
]

#: Names understood by :func:`build_controller`.
CONTROLLER_NAMES = ("rchc", "rcmhhc")

#: run_realtime: a controller without a deadline gets this fraction of Ts as its per-step budget.
DEFAULT_DEADLINE_FRACTION = 0.8

#: Step-record statuses meaning "the applied gain is a verified optimum of this (or, RCHC, the one) solve".
_SOLVED_STATUSES = ("optimal", "almost_optimal", "fixed")


# ---------------------------------------------------------------------------------------------- the result
@dataclass
class ClosedLoopResult:
    """Per-sample record of one closed-loop run (S = scenario.steps, k = 0 … S−1).

    Attributes
    ----------
    scenario : Scenario
    t : ndarray (S,)
        Sample times k·Ts [s].
    x : ndarray (S+1, 8)
        Nonlinear plant states x(0) … x(S) [rad, rad/s].
    u : ndarray (S, 2)
        Applied torques u(k) = K(k) x(k) [N·m].
    K : ndarray (S, 2, 8)
        Gains applied at each sample.
    w : ndarray (S, 2)
        Disturbance ω(k) of eq. (64).
    k_real : ndarray (S, 2)
        Real joint stiffnesses of eq. (63) [N·m/rad].
    z2 : ndarray (S, 2)
        Performance output q̈(k) from the nonlinear model at (x(k), u(k), ω(k), k_real(k)) [rad/s²].
    zinf : ndarray (S, 4)
        Constrained output [u1/u1,max, u2/u2,max, q1/q1,max, q2/q2,max] at sample k (dimensionless).
    lam, rho, sigma, solve_time, ellipsoid : ndarray (S,)
        From the controller's step records: λ_k, ρ_k, σ_k, solve time [s], x(k)ᵀH_k x(k)/ρ_k.
    status : list of str
        Solver status per sample (``"not_run"`` after a divergence).
    verified, fallback, certified : ndarray (S,) bool
    records : list
        The controller's step records (StepRecord), one per sample that was run.
    lam_bar : ndarray (S,)
        λ̄_k = max_{i<=k} λ_i (Theorem 1, property 3).
    dissipation : ndarray (S,)
        D(k) = Σ_{i=0..k} (‖z2(i)‖² − λ̄_k² ‖ω(i)‖²), the left side of Theorem 1 property 3 (eq. 62 without
        the x(k+1)ᵀH_k x(k+1) >= 0 term).  The property claims D(k) <= ``dissipation_bound`` for every k.
    dissipation_bound : float
        x(0)ᵀH_0 x(0), read from the first record as ρ_0 · ellipsoid_0.  **With x(0) = 0 it is 0**, and the
        property reduces to Σ‖z2‖² <= λ̄_k² Σ‖ω‖², i.e. ``energy_gain[k] <= lam_bar[k]``.
    energy_gain : ndarray (S,)
        sqrt(Σ_{i<=k}‖z2(i)‖² / Σ_{i<=k}‖ω(i)‖²), the realised ℓ2 gain from ω to z2 up to k; NaN while no
        disturbance energy has entered yet (Σ‖ω‖² = 0).  Note the mixed units (rad/s² per unit of ω), as
        in the paper; the LMIs certify the *linear discretised* model, so along the nonlinear plant this is
        a measured check, not a guarantee.
    diverged_at : int
        −1 if the run completed; otherwise the first sample j whose state x(j) is non-finite or whose gain or
        input is non-finite (no plant call was made with it).  Arrays hold NaN from there on.
    compute_time : ndarray (S,)
        Wall time of each ``controller.step`` call [s] (NaN where no step was called); compare ``solve_time``,
        the solver's share as the controller reports it.
    deadline_met : ndarray (S,) bool
        False where :func:`run_realtime` counted a miss (``compute_time[k] > Ts``; the previous gain was
        applied, see the module notes).  Always True for :func:`run` and for samples that were not run.
    truncated : ndarray (S,) bool
        The step record's ``truncated`` (the controller applied a verified answer cut at its deadline).
    sample_lag : ndarray (S,)
        :func:`run_realtime`: start of the step call minus its due instant t0 + k·Ts [s] (>= 0 up to the
        clock's resolution; large after an overrun, while the loop catches up).  NaN for :func:`run`.
    u_max, q_max : ndarray (2,)
        Limits of z∞ [N·m], [rad].
    wall_time : float
        Wall-clock time of the run [s].
    realtime : bool
        The run was paced (:func:`run_realtime`).
    deadline : float or None
        The controller's per-step deadline during the run [s] (None: it has none, or :func:`run`).
    """

    scenario: Scenario
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    w: np.ndarray
    k_real: np.ndarray
    z2: np.ndarray
    zinf: np.ndarray
    lam: np.ndarray
    rho: np.ndarray
    sigma: np.ndarray
    solve_time: np.ndarray
    ellipsoid: np.ndarray
    status: list[str]
    verified: np.ndarray
    fallback: np.ndarray
    certified: np.ndarray
    records: list[Any]
    lam_bar: np.ndarray
    dissipation: np.ndarray
    dissipation_bound: float
    energy_gain: np.ndarray
    diverged_at: int
    compute_time: np.ndarray
    deadline_met: np.ndarray
    truncated: np.ndarray
    sample_lag: np.ndarray
    u_max: np.ndarray = field(default_factory=lambda: np.array([100.0, 50.0]))
    q_max: np.ndarray = field(default_factory=lambda: np.array([0.15, 0.15]))
    wall_time: float = 0.0
    realtime: bool = False
    deadline: float | None = None

    @property
    def steps_run(self) -> int:
        """Number of samples whose input was applied (S unless the run diverged)."""
        return self.scenario.steps if self.diverged_at < 0 else self.diverged_at

    @property
    def deadline_misses(self) -> int:
        """Number of samples with ``deadline_met`` False (0 for :func:`run`)."""
        return int(np.count_nonzero(~self.deadline_met))

    def violations(self) -> dict[str, list[int]]:
        """Samples k at which |z∞,i(k)| > 1, per constraint (keys u1, u2, q1, q2)."""
        out = {}
        for i, name in enumerate(("u1", "u2", "q1", "q2")):
            out[name] = [int(k) for k in np.flatnonzero(np.abs(self.zinf[:, i]) > 1.0)]
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary of the run (the per-controller block of ``summary.json``).

        Keys
        ----
        peak_u_norm, peak_q_norm : [2]
            max_k |z∞,i(k)| for (u1, u2) and (q1, q2).
        violations : {u1, u2, q1, q2: list of k}
            Samples with |z∞,i(k)| > 1 (strict, no tolerance).
        lambda : {min, max, final}
            λ_k over the run.
        sigma_steps, fallback_steps, truncated_steps : list of k
            σ_k > 0; the previous (certified) gain was re-used; the applied answer was cut at the controller's
            deadline (verified, not run to tolerance).
        n_fallback, n_truncated : int
            Their counts.
        realtime, deadline_s, deadline_misses, deadline_missed_steps
            Whether the run was paced (:func:`run_realtime`), the controller's deadline [s] (None: none), the
            number of misses (compute time > Ts: the previous gain was applied) and their k (0 and [] for
            :func:`run`, which is not paced).
        compute_time_ms : {median, p95, max}
            Wall time of the ``step`` calls [ms] (all samples that were run; max = the worst step).
        max_sample_lag_ms : float or None
            Largest delay of a sample behind its due instant t0 + k·Ts [ms] (None for :func:`run`).
        solver_failures : list of k
            No verified solve produced the applied gain: status not "optimal"/"fixed" (e.g. "fallback") or
            verified False.
        solve_time_ms : {median, p95, max, samples_with_solves}
            Over the samples at which the controller solved (RCHC: only k = 0, the one solve of (51)).
        final_state_norm, final_state, diverged_at, steps_run, dissipation, wall_time_s
            ‖x(S)‖₂ (None if not finite), x(S), see :class:`ClosedLoopResult`.

        Statistics are over the samples that were run; NaN never appears (None instead).
        """
        n = self.steps_run

        def fin(v: float) -> float | None:
            v = float(v)
            return v if math.isfinite(v) else None

        def stat(a: np.ndarray, f: Callable[[np.ndarray], float]) -> float | None:
            a = a[:n]
            a = a[np.isfinite(a)]
            return fin(f(a)) if a.size else None

        zi = np.abs(self.zinf[:n])
        peak = lambda c: fin(np.max(zi[:, c])) if n else None  # noqa: E731
        st = self.solve_time[:n] * 1e3
        solved = np.isfinite(st) & (st > 0)
        st = st[solved] if solved.any() else st  # RCHC solves once: statistics over the samples that solved
        ct = self.compute_time[np.isfinite(self.compute_time)] * 1e3  # every step called (a diverging one too)
        lag = self.sample_lag[np.isfinite(self.sample_lag)] * 1e3
        truncated = [int(k) for k in np.flatnonzero(self.truncated[:n])]
        fallback = [int(k) for k in np.flatnonzero(self.fallback[:n])]
        last = self.x[n]
        return {
            "peak_u_norm": [peak(0), peak(1)],
            "peak_q_norm": [peak(2), peak(3)],
            "violations": self.violations(),
            "lambda": {
                "min": stat(self.lam, np.min),
                "max": stat(self.lam, np.max),
                "final": fin(self.lam[n - 1]) if n else None,
            },
            "sigma_steps": [int(k) for k in np.flatnonzero(self.sigma[:n] > 0)],
            "fallback_steps": fallback,
            "truncated_steps": truncated,
            "n_fallback": len(fallback),
            "n_truncated": len(truncated),
            "solver_failures": [
                k for k in range(n) if self.status[k] not in _SOLVED_STATUSES or not self.verified[k]
            ],
            "solve_time_ms": {
                "median": fin(np.median(st)) if st.size else None,
                "p95": fin(np.percentile(st, 95)) if st.size else None,
                "max": fin(np.max(st)) if st.size else None,
                "samples_with_solves": int(solved.sum()),
            },
            "compute_time_ms": {
                "median": fin(np.median(ct)) if ct.size else None,
                "p95": fin(np.percentile(ct, 95)) if ct.size else None,
                "max": fin(np.max(ct)) if ct.size else None,
            },
            "realtime": bool(self.realtime),
            "deadline_s": None if self.deadline is None else fin(self.deadline),
            "deadline_misses": self.deadline_misses,
            "deadline_missed_steps": [int(k) for k in np.flatnonzero(~self.deadline_met)],
            "max_sample_lag_ms": fin(np.max(lag)) if lag.size else None,
            "final_state_norm": fin(np.linalg.norm(last)) if np.all(np.isfinite(last)) else None,
            "final_state": [fin(v) for v in last],
            "diverged_at": int(self.diverged_at),
            "steps_run": int(n),
            "dissipation": {
                "bound_x0_H0_x0": fin(self.dissipation_bound),
                "max_D": stat(self.dissipation, np.max),
                "final_D": fin(self.dissipation[n - 1]) if n else None,
                "holds_all_k": bool(np.all(self.dissipation[:n] <= self.dissipation_bound + 1e-12)),
                "final_energy_gain": fin(self.energy_gain[n - 1]) if n else None,
                "final_lambda_bar": fin(self.lam_bar[n - 1]) if n else None,
            },
            "wall_time_s": float(self.wall_time),
        }

    def to_frame(self, controller_name: str):
        """Long-format table, one row per sample k = 0 … S−1 (pandas.DataFrame).

        Columns: controller, k, t, x1…x8 (= x(k)), u1, u2, K11…K18, K21…K28, z2_1, z2_2, zinf_1…zinf_4,
        w1, w2, k1, k2 (real stiffness), lambda, rho, sigma, ellipsoid, solve_time [s], status, verified,
        fallback, certified, truncated, compute_time [s], deadline_met.  The final state x(S) is not a row (it
        has no input); it is ``self.x[-1]``.
        """
        import pandas as pd

        S = self.scenario.steps
        cols: dict[str, Any] = {
            "controller": pd.Categorical([controller_name] * S),
            "k": np.arange(S, dtype=np.int64),
            "t": self.t,
        }
        for i in range(8):
            cols[f"x{i + 1}"] = self.x[:S, i]
        cols["u1"], cols["u2"] = self.u[:, 0], self.u[:, 1]
        for r in range(2):
            for c in range(8):
                cols[f"K{r + 1}{c + 1}"] = self.K[:, r, c]
        cols["z2_1"], cols["z2_2"] = self.z2[:, 0], self.z2[:, 1]
        for i in range(4):
            cols[f"zinf_{i + 1}"] = self.zinf[:, i]
        cols["w1"], cols["w2"] = self.w[:, 0], self.w[:, 1]
        cols["k1"], cols["k2"] = self.k_real[:, 0], self.k_real[:, 1]
        cols["lambda"] = self.lam
        cols["rho"] = self.rho
        cols["sigma"] = self.sigma
        cols["ellipsoid"] = self.ellipsoid
        cols["solve_time"] = self.solve_time
        cols["status"] = list(self.status)
        cols["verified"] = self.verified
        cols["fallback"] = self.fallback
        cols["certified"] = self.certified
        cols["truncated"] = self.truncated
        cols["compute_time"] = self.compute_time
        cols["deadline_met"] = self.deadline_met
        return pd.DataFrame(cols)


# ------------------------------------------------------------------------------------------------ building
def build_controller(
    name: str,
    scenario: Scenario | None = None,
    *,
    params: Params | None = None,
    W: tuple[float, float] = (0.2, 0.2),
    **kw: Any,
):
    """The paper's controller ``name`` for ``scenario`` (model, Ts, ρ_f, χ1, χ2, constraint mode).

    Parameters
    ----------
    name : {"rchc", "rcmhhc"}
        ``"rchc"``: the fixed gain of (51) (the paper's §6 calls it "(52)"); ``"rcmhhc"``: the moving-horizon
        controller of (59).
    scenario : Scenario, optional
        Supplies disturbance channel, Ts, rho_f, chi1, chi2, constraint_mode (default: the paper's).
    params : Params, optional
        Nominal plant parameters (default: Table 2).
    W : (float, float)
        Stiffness uncertainty weights W_k1, W_k2 of eq. (13) (paper: 0.2, 0.2).
    **kw
        Passed on to the controller (e.g. ``solver``, ``form``); a keyword given here overrides the
        scenario's value of the same name (``rho_f``, ``chi1``, ``chi2``, ``constraint_mode``).

    Raises
    ------
    fjms.errors.ParameterError
        Unknown ``name`` or keyword, bad ``params``/``W``, or a value the controller rejects.
    fjms.errors.ScenarioError
        ``scenario`` is not a :class:`Scenario`.
    """
    import inspect

    from . import controllers

    scenario = _check_scenario(scenario)
    params = params_or_default(params)
    key = name.lower() if isinstance(name, str) else None
    if key not in CONTROLLER_NAMES:
        raise ParameterError(f"controller name must be one of {CONTROLLER_NAMES}, got {name!r}")
    cls = controllers.RCHC if key == "rchc" else controllers.RCMHHC
    accepted = [p for p in inspect.signature(cls).parameters if p != "dmodel"]
    unknown = sorted(k for k in kw if k not in accepted)
    if unknown:
        raise ParameterError(f"unknown keyword(s) {unknown} for the {key.upper()} controller (accepted: {accepted})")
    dmodel = model.lft_model(params=params, W=W, disturbance=scenario.disturbance).discretize(scenario.Ts)
    opts: dict[str, Any] = {"rho_f": scenario.rho_f}
    if key == "rcmhhc":
        opts.update(chi1=scenario.chi1, chi2=scenario.chi2, constraint_mode=scenario.constraint_mode)
    opts.update(kw)  # explicit keywords win over the scenario's values
    return cls(dmodel, **opts)


def _is_fixed_gain(controller: Any) -> bool:
    try:
        from .controllers import RCHC
    except ImportError:  # pragma: no cover - controllers not importable
        return False
    return type(controller) is RCHC  # exact type: a subclass may make the gain state dependent


def _rec(record: Any, name: str, default: Any) -> Any:
    return getattr(record, name, default)


def _rec_float(record: Any, name: str, k: int) -> float:
    """A numeric record field (missing: NaN); anything else is a ParameterError naming the field."""
    v = getattr(record, name, np.nan)
    if isinstance(v, (str, bytes, complex, bool, np.bool_)) or (
        isinstance(v, np.ndarray) and (v.ndim != 0 or np.iscomplexobj(v))
    ):
        raise ParameterError(f"controller step record field {name!r} must be a real number at k={k}, got {v!r}")
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ParameterError(
            f"controller step record field {name!r} must be a real number at k={k}, got {v!r}"
        ) from None


def _rec_bool(record: Any, name: str, k: int) -> bool:
    """A boolean record field (missing: False); anything but a bool is a ParameterError naming the field."""
    v = getattr(record, name, False)
    if not isinstance(v, (bool, np.bool_)):
        raise ParameterError(f"controller step record field {name!r} must be a bool at k={k}, got {v!r}")
    return bool(v)


def _dissipation(n, lam, z2, w_seq, lam_bar, dissipation, energy_gain) -> None:
    """Fill λ̄_k, D(k) and the realised gain for k < n in place (Theorem 1, property 3)."""
    if not n:
        return
    lam_bar[:n] = np.fmax.accumulate(lam[:n])
    z_energy = np.cumsum(np.sum(z2[:n] ** 2, axis=1))
    w_energy = np.cumsum(np.sum(w_seq[:n] ** 2, axis=1))
    dissipation[:n] = z_energy - lam_bar[:n] ** 2 * w_energy
    has_w = w_energy > 0
    energy_gain[:n] = np.where(has_w, np.sqrt(z_energy / np.where(has_w, w_energy, 1.0)), np.nan)


# ------------------------------------------------------------------------------------------------- the loop
def run(
    controller: Any,
    scenario: Scenario | None = None,
    *,
    params: Params | None = None,
    W: tuple[float, float] = (0.2, 0.2),
    progress: Callable[[int, int], None] | None = None,
    batched: bool | None = None,
) -> ClosedLoopResult:
    """Close the loop of ``controller`` on the nonlinear plant over ``scenario``.

    Parameters
    ----------
    controller
        Any object with ``reset(x0)`` and ``step(x) -> (K, record)``, K of shape (2, 8), record with the
        fields of :class:`fjms.controllers.StepRecord` (missing fields read as NaN/False).
    scenario : Scenario, optional
        Default: the paper's section 6.
    params : Params, optional
        Nominal plant parameters (default: Table 2); the real stiffness follows ``scenario.stiffness``.
    W : (float, float)
        Uncertainty weights, only used to build the model that supplies u_max, q_max.
    progress : callable(done, total), optional
        Called after every sample with the number of samples done and S (the CLI drives a progress bar).
    batched : bool, optional
        Use the batched fixed-gain Rust path (:func:`fjms.plant.simulate_fixed_gain`): the gain of
        ``step(x(0))`` is applied over the whole run in one Rust call; afterwards ``step`` is called at every
        x(k) for the per-sample records, and a gain that differs from the first raises StateError.  Default: True exactly for
        :class:`fjms.controllers.RCHC`, whose gain is fixed by construction.  Must not be used with a
        controller whose gain depends on the state.

    Returns
    -------
    ClosedLoopResult
        ``compute_time`` holds the wall time of every ``step`` call; the run is not paced, so nothing can miss
        a deadline: ``deadline_met`` is all True, ``deadline_misses`` 0, ``realtime`` False (see
        :func:`run_realtime` for the paced loop).

    Raises
    ------
    fjms.errors.ShapeError
        The controller returned a gain of the wrong shape.
    fjms.errors.ParameterError
        ``controller`` lacks callable ``reset``/``step``; ``params``, ``W``, ``progress`` or ``batched`` of the
        wrong type or value; the controller returned something other than ``(K, record)``, a non-real K, or a
        record field that is not a number/bool.
    fjms.errors.ScenarioError
        ``scenario`` is not a :class:`Scenario`.
    fjms.errors.StateError
        Whatever the controller raises (e.g. SolverError without certified fallback) propagates, with a note
        naming the sample k.
    """
    scenario, params = _check_run_arguments(controller, scenario, params, progress, batched)
    t_start, setup, samples = _start(controller, scenario, params, W, "run")
    if batched is None:
        batched = _is_fixed_gain(controller)
    loop = _loop_batched if batched else _loop_per_step
    diverged_at = loop(controller, scenario, params, setup, samples, progress)
    return _assemble(scenario, params, setup, samples, diverged_at, t_start)


def run_realtime(
    controller: Any,
    scenario: Scenario | None = None,
    *,
    params: Params | None = None,
    W: tuple[float, float] = (0.2, 0.2),
    progress: Callable[[int, int], None] | None = None,
    deadline_fraction: float = DEFAULT_DEADLINE_FRACTION,
) -> ClosedLoopResult:
    """:func:`run` paced at ``scenario.Ts`` of wall-clock time, with a per-step deadline and deadline misses.

    The plant, the disturbance, the stiffness schedule and the result are those of :func:`run` (always the
    per-step loop, never the batched one).  Sample k is taken at t0 + k·Ts (sleeping until then), the
    ``controller.step(x(k))`` call is timed (``compute_time[k]``), and a step that took longer than Ts is a
    miss: the previous sample's gain is applied at k (k = 0: the late gain, the miss still counted) and
    ``deadline_met[k] = False``.  The schedule is not shifted after an overrun (see the module notes, "Real
    time").  The plant integration itself takes microseconds per sample.

    Parameters
    ----------
    controller
        As for :func:`run`.  If it has a ``deadline`` attribute that is None, it is set to
        ``deadline_fraction · scenario.Ts`` [s] for the run and restored to None afterwards (also when the run
        raises); a deadline already set is kept; without the attribute the controller just runs.
    scenario, params, W, progress
        As for :func:`run` (``progress`` is called inside the paced loop: keep it cheap).
    deadline_fraction : float
        Share of Ts given to a controller without a deadline, 0 < deadline_fraction <= 1 (default 0.8).

    Returns
    -------
    ClosedLoopResult
        With ``realtime=True``, ``deadline`` the controller's deadline during the run (None without the
        attribute), ``compute_time``, ``deadline_met``, ``deadline_misses`` and ``sample_lag``.

    Raises
    ------
    fjms.errors.ParameterError
        As :func:`run`; ``deadline_fraction`` not a real number in (0, 1]; a controller ``deadline`` that is
        neither None nor a number, or that cannot be set.
    fjms.errors.ScenarioError
        ``scenario`` is not a :class:`Scenario`.
    fjms.errors.StateError
        Whatever the controller raises propagates, with a note naming the sample k.
    """
    scenario, params = _check_run_arguments(controller, scenario, params, progress, None)
    fraction = real_scalar("deadline_fraction", deadline_fraction, " in (0, 1]")
    if not 0.0 < fraction <= 1.0:  # NaN fails too
        raise ParameterError(f"deadline_fraction must be in (0, 1] (a share of Ts), got {deadline_fraction!r}")
    with _deadline_for_run(controller, fraction * scenario.Ts) as deadline:
        t_start, setup, samples = _start(controller, scenario, params, W, "run_realtime")
        diverged_at = _loop_per_step(controller, scenario, params, setup, samples, progress,
                                     clock=_Clock(scenario.Ts))
    res = _assemble(scenario, params, setup, samples, diverged_at, t_start)
    res.realtime, res.deadline = True, deadline
    return res


# ------------------------------------------------------------------------------------------ run: set-up
def _check_run_arguments(controller: Any, scenario: Any, params: Any, progress: Any, batched: Any):
    """The argument checks of :func:`run`, in the order they are reported."""
    scenario = _check_scenario(scenario)
    params = params_or_default(params)
    for meth in ("reset", "step"):
        if not callable(getattr(controller, meth, None)):
            raise ParameterError(f"controller must have a callable {meth}() (the reset/step protocol), "
                                 f"got {type(controller).__name__}")
    if progress is not None and not callable(progress):
        raise ParameterError(f"progress must be None or a callable(done, total), got {type(progress).__name__}")
    if batched is not None and not isinstance(batched, (bool, np.bool_)):
        raise ParameterError(f"batched must be None or a bool, got {batched!r}")
    return scenario, params


@dataclass(frozen=True)
class _SetUp:
    """What a run computes once before the first sample: limits, Bω and the scenario's signals."""

    u_max: np.ndarray
    q_max: np.ndarray
    Bw: np.ndarray
    w_seq: np.ndarray
    k_seq: np.ndarray
    x0: np.ndarray


def _set_up(scenario: Scenario, params: Params, W: Any) -> _SetUp:
    lft = model.lft_model(params=params, W=W, disturbance=scenario.disturbance)
    return _SetUp(
        u_max=np.asarray(lft.u_max, dtype=float).reshape(2),
        q_max=np.asarray(lft.q_max, dtype=float).reshape(2),
        Bw=scenario.Bw(params),
        w_seq=scenario.disturbance_sequence(),
        k_seq=scenario.stiffness_sequence(params),
        x0=np.asarray(scenario.x0, dtype=float),
    )


def _start(controller: Any, scenario: Scenario, params: Params, W: Any, who: str) -> tuple[float, _SetUp, _Samples]:
    """The start of a run: its clock, the set-up, the empty per-sample arrays and ``controller.reset(x0)``."""
    t_start = time.perf_counter()
    setup = _set_up(scenario, params, W)
    samples = _Samples(scenario.steps, setup.x0)
    try:
        controller.reset(setup.x0.copy())
    except Exception as e:
        e.add_note(f"fjms.closed_loop.{who}: controller.reset(x0) failed")
        raise
    return t_start, setup, samples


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


class _Clock:
    """The wall-clock schedule of :func:`run_realtime`: sample k is due at t0 + k·Ts (``time.perf_counter``).

    ``wait(k)`` sleeps until the due instant (at once if it is past: the schedule is never shifted) and returns
    how late the sample is taken [s]; the first call fixes t0.
    """

    def __init__(self, Ts: float) -> None:
        self.Ts = Ts
        self.t0: float | None = None

    def wait(self, k: int) -> float:
        now = time.perf_counter()
        if self.t0 is None:
            self.t0 = now - k * self.Ts
        due = self.t0 + k * self.Ts
        while now < due:  # sleep() may wake a little early
            time.sleep(due - now)
            now = time.perf_counter()
        return now - due


class _Samples:
    """The per-sample arrays a run fills (NaN / False / ``"not_run"`` where no sample was taken)."""

    def __init__(self, S: int, x0: np.ndarray) -> None:
        self.X = np.full((S + 1, 8), np.nan)
        self.X[0] = x0
        self.U = np.full((S, 2), np.nan)
        self.Ks = np.full((S, 2, 8), np.nan)
        self.lam = np.full(S, np.nan)
        self.rho = np.full(S, np.nan)
        self.sigma = np.full(S, np.nan)
        self.solve_time = np.full(S, np.nan)
        self.ellipsoid = np.full(S, np.nan)
        self.verified = np.zeros(S, dtype=bool)
        self.fallback = np.zeros(S, dtype=bool)
        self.certified = np.zeros(S, dtype=bool)
        self.status = ["not_run"] * S
        self.records: list[Any] = []
        self.truncated = np.zeros(S, dtype=bool)
        self.compute_time = np.full(S, np.nan)
        self.deadline_met = np.ones(S, dtype=bool)
        self.sample_lag = np.full(S, np.nan)

    def take(self, k: int, answer: tuple[Any, Any, float]) -> np.ndarray:
        """Check the controller's answer (K, record, compute time) at sample k, store it, and return K as a
        (2, 8) float array."""
        K, record, self.compute_time[k] = answer
        K = real_array("the gain K returned by controller.step", K, f" at k={k}")
        if K.shape != (2, 8):
            raise ShapeError(f"controller returned a gain K of shape {K.shape} at k={k}, expected (2, 8)")
        self.Ks[k] = K
        self.lam[k] = _rec_float(record, "lam", k)
        self.rho[k] = _rec_float(record, "rho", k)
        self.sigma[k] = _rec_float(record, "sigma", k)
        self.solve_time[k] = _rec_float(record, "solve_time", k)
        self.ellipsoid[k] = _rec_float(record, "ellipsoid", k)
        self.verified[k] = _rec_bool(record, "verified", k)
        self.fallback[k] = _rec_bool(record, "fallback", k)
        self.certified[k] = _rec_bool(record, "certified", k)
        self.truncated[k] = _rec_bool(record, "truncated", k)
        self.status[k] = str(_rec(record, "status", "unknown"))
        self.records.append(record)
        return K


def _call_step(controller: Any, k: int, x: np.ndarray, Ts: float) -> tuple[Any, Any, float]:
    """``controller.step(x)`` at sample k and its wall time [s]: (K, record, seconds); a failure gets a note
    naming k, a bad return a ParameterError."""
    xc = x.copy()
    t = time.perf_counter()
    try:
        out = controller.step(xc)
    except Exception as e:
        e.add_note(f"fjms.closed_loop: controller.step failed at sample k={k} (t={k * Ts:.4g} s)")
        raise
    dt = time.perf_counter() - t
    if not isinstance(out, (tuple, list)) or len(out) != 2:
        raise ParameterError(f"controller.step(x) must return a tuple (K, record), got {type(out).__name__} "
                             f"at k={k}")
    return out[0], out[1], dt


# ------------------------------------------------------------------------------------------ run: the loop
def _loop_batched(controller: Any, scenario: Scenario, params: Params, setup: _SetUp, s: _Samples,
                  progress: Callable[[int, int], None] | None) -> int:
    """The gain of step(x(0)) over the whole run in one Rust call; returns diverged_at (−1: none)."""
    S, Ts = scenario.steps, scenario.Ts
    K = s.take(0, _call_step(controller, 0, s.X[0], Ts))
    if not np.all(np.isfinite(K)):
        return 0
    traj = plant.simulate_fixed_gain(
        K,
        s.X[0][None, :],
        setup.w_seq[None],
        setup.k_seq[None],
        params=params,
        Bw=setup.Bw,
        Ts=Ts,
        substeps=scenario.substeps,
    )
    states = np.asarray(traj.states)[0]
    d = int(np.asarray(traj.diverged_at)[0])
    n_applied = S if d < 0 else d  # inputs u(0) … u(n_applied − 1) were applied
    s.X[: n_applied + 1] = states[: n_applied + 1]
    if d >= 0:
        s.X[d] = np.nan  # the plant's non-finite state, normalised to NaN
    for k in range(1, n_applied):
        # Real per-sample records (e.g. the ellipsoid value at x(k)); the gain must not change.
        Kk = s.take(k, _call_step(controller, k, s.X[k], Ts))
        if not np.array_equal(Kk, K):
            raise StateError(
                f"closed_loop.run(batched=True): the controller's gain changed at k={k}; "
                "use batched=False for a state-dependent controller"
            )
    with np.errstate(over="ignore", invalid="ignore"):  # a huge finite state before divergence
        s.U[:n_applied] = s.X[:n_applied] @ K.T
    if progress is not None:
        progress(S, S)
    return d


def _loop_per_step(controller: Any, scenario: Scenario, params: Params, setup: _SetUp, s: _Samples,
                   progress: Callable[[int, int], None] | None, clock: _Clock | None = None) -> int:
    """step(x(k)) and one plant sample per k; returns diverged_at (−1: none).

    With a ``clock`` (:func:`run_realtime`) sample k waits for its due instant, and a step slower than Ts is a
    miss: the gain applied at k − 1 is applied again (module notes, "Real time").
    """
    S, Ts = scenario.steps, scenario.Ts
    applied: np.ndarray | None = None  # the gain applied at the previous sample
    for k in range(S):
        if clock is not None:
            s.sample_lag[k] = clock.wait(k)
        x = s.X[k]
        K = s.take(k, _call_step(controller, k, x, Ts))
        if not np.all(np.isfinite(K)):
            return k
        if clock is not None and s.compute_time[k] > Ts:
            s.deadline_met[k] = False
            if applied is not None:  # k = 0: nothing older to apply, the late gain is used
                K = s.Ks[k] = applied
        applied = K
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
            u = K @ x
        if not np.all(np.isfinite(u)):
            return k
        s.U[k] = u
        x_next = np.asarray(
            plant.rk4_step(
                x, u, setup.w_seq[k], params=params, k=setup.k_seq[k], Bw=setup.Bw, Ts=Ts,
                substeps=scenario.substeps,
            ),
            dtype=float,
        )
        if not np.all(np.isfinite(x_next)):
            return k + 1
        s.X[k + 1] = x_next
        if progress is not None:
            progress(k + 1, S)
    return -1


# ------------------------------------------------------------------------------- run: the result
def _assemble(scenario: Scenario, params: Params, setup: _SetUp, s: _Samples, diverged_at: int,
              t_start: float) -> ClosedLoopResult:
    """Derived outputs (z2, z∞, dissipation) of the samples whose input was applied, and the result."""
    S = scenario.steps
    n = S if diverged_at < 0 else diverged_at  # samples with x(k), u(k) finite
    if diverged_at >= 0:
        s.Ks[n:] = np.nan  # a gain returned at the diverging sample was never applied
    w_seq, k_seq = setup.w_seq, setup.k_seq
    z2 = np.full((S, 2), np.nan)
    for k in range(n):
        xdot = np.asarray(plant.dynamics(s.X[k], s.U[k], w_seq[k], params=params, k=k_seq[k], Bw=setup.Bw),
                          dtype=float)
        z2[k] = xdot[[1, 3]]
    zinf = np.full((S, 4), np.nan)
    zinf[:n, 0:2] = s.U[:n] / setup.u_max
    zinf[:n, 2:4] = s.X[:n][:, [0, 2]] / setup.q_max

    lam_bar = np.full(S, np.nan)
    dissipation = np.full(S, np.nan)
    energy_gain = np.full(S, np.nan)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # inf/NaN here are documented
        _dissipation(n, s.lam, z2, w_seq, lam_bar, dissipation, energy_gain)
    dissipation_bound = float(s.rho[0] * s.ellipsoid[0]) if s.records else float("nan")
    if not np.any(setup.x0):
        dissipation_bound = 0.0  # x(0) = 0 ⇒ x(0)ᵀH_0x(0) = 0 whatever H_0 is.

    return ClosedLoopResult(
        scenario=scenario,
        t=np.arange(S) * scenario.Ts,
        x=s.X,
        u=s.U,
        K=s.Ks,
        w=w_seq,
        k_real=k_seq,
        z2=z2,
        zinf=zinf,
        lam=s.lam,
        rho=s.rho,
        sigma=s.sigma,
        solve_time=s.solve_time,
        ellipsoid=s.ellipsoid,
        status=s.status,
        verified=s.verified,
        fallback=s.fallback,
        certified=s.certified,
        records=s.records,
        lam_bar=lam_bar,
        dissipation=dissipation,
        dissipation_bound=dissipation_bound,
        energy_gain=energy_gain,
        diverged_at=diverged_at,
        compute_time=s.compute_time,
        deadline_met=s.deadline_met,
        truncated=s.truncated,
        sample_lag=s.sample_lag,
        u_max=setup.u_max,
        q_max=setup.q_max,
        wall_time=time.perf_counter() - t_start,
    )
