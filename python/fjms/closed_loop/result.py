"""The result of a closed-loop run: :class:`ClosedLoopResult` (per-sample arrays, summaries, long-format frame).

Filled by the loops of :mod:`fjms.closed_loop` (nonlinear plant, real time, linear LFT plant); knows nothing of
how they run. The conventions (samples, z2, z∞, divergence, compute time) are in the package's notes.

One class serves both kinds of run: a manipulator run (:func:`fjms.closed_loop.run`, ``run_realtime``) has a
``scenario``, ``k_real`` and the limits ``u_max``/``q_max``, and its z∞ columns are named u1, u2, q1, q2; a
linear LFT run (:func:`fjms.closed_loop.run_lft`) has ``scenario`` None, ``k_real`` None, ``u_max``/``q_max``
None, the uncertainty sequence in ``delta`` and the system in ``system``, and its constraints are named
z_inf_1 … z_inf_ni. Every size is read from the arrays (n from ``x``, m from ``u``, …).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario import Scenario

__all__ = ["ClosedLoopResult", "SOLVED_STATUSES", "MANIPULATOR_CONSTRAINTS"]

#: Names of the manipulator's four constrained outputs (eq. 16), in the order of z∞.
MANIPULATOR_CONSTRAINTS = ("u1", "u2", "q1", "q2")

#: Step-record statuses meaning "the applied gain is a verified optimum of this (or, RCHC, the one) solve".
SOLVED_STATUSES = ("optimal", "almost_optimal", "fixed")
_SOLVED_STATUSES = SOLVED_STATUSES


@dataclass
class ClosedLoopResult:
    """Per-sample record of one closed-loop run (S = ``len(t)`` samples, k = 0 … S−1).

    Sizes: n states, m inputs, nw disturbances, nz performance outputs, ni constrained outputs, nd
    uncertainty channels; the manipulator's run has n = 8, m = nw = nz = 2, ni = 4.

    Attributes
    ----------
    scenario : Scenario or None
        The manipulator's scenario; None for a linear LFT run (:func:`fjms.closed_loop.run_lft`).
    t : ndarray (S,)
        Sample times k·Ts [s].
    x : ndarray (S+1, n)
        Plant states x(0) … x(S) (manipulator: nonlinear plant [rad, rad/s]).
    u : ndarray (S, m)
        Applied inputs u(k) = K(k) x(k) (manipulator: torques [N·m]).
    K : ndarray (S, m, n)
        Gains applied at each sample.
    w : ndarray (S, nw)
        Disturbance: ω(k) of eq. (64) for the manipulator, the given w(k) for a linear run.
    k_real : ndarray (S, 2) or None
        Real joint stiffnesses of eq. (63) [N·m/rad]; None for a linear run (its δ(k) is ``delta``).
    z2 : ndarray (S, nz)
        Performance output: q̈(k) from the nonlinear model at (x(k), u(k), ω(k), k_real(k)) [rad/s²] for the
        manipulator; (C2d + E2d Δ(k) F1d) x(k) + (D2d + E2d Δ(k) F2d) u(k) + D2wd w(k) for a linear run.
    zinf : ndarray (S, ni)
        Constrained output, normalised so that the constraint is |z∞,i| <= 1: [u1/u1,max, u2/u2,max,
        q1/q1,max, q2/q2,max] for the manipulator, Cinfd x(k) + Dinfd u(k) for a linear run.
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
    u_max, q_max : ndarray (2,) or None
        The manipulator's limits of z∞ [N·m], [rad]; None for a linear run (its z∞ is normalised already).
    wall_time : float
        Wall-clock time of the run [s].
    realtime : bool
        The run was paced (:func:`run_realtime`).
    deadline : float or None
        The controller's per-step deadline during the run [s] (None: it has none, or :func:`run`).
    delta : ndarray (S, nd) or None
        The uncertainty δ(k) of a linear run, Δ(k) = diag(δ(k)) (also for a constant δ); None for the
        manipulator, whose real stiffness is ``k_real``.
    system : fjms.lft.DiscreteLFTSystem or None
        The system of a linear run; None for the manipulator (its model is the scenario's).
    """

    scenario: Scenario | None
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    w: np.ndarray
    k_real: np.ndarray | None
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
    u_max: np.ndarray | None = field(default_factory=lambda: np.array([100.0, 50.0]))
    q_max: np.ndarray | None = field(default_factory=lambda: np.array([0.15, 0.15]))
    wall_time: float = 0.0
    realtime: bool = False
    deadline: float | None = None
    delta: np.ndarray | None = None
    system: Any = None

    @property
    def steps(self) -> int:
        """S, the number of samples of the run (``len(t)``)."""
        return int(len(self.t))

    @property
    def steps_run(self) -> int:
        """Number of samples whose input was applied (S unless the run diverged)."""
        return self.steps if self.diverged_at < 0 else self.diverged_at

    @property
    def is_manipulator(self) -> bool:
        """True for a run of the manipulator (a scenario, its limits and four constraints u1, u2, q1, q2)."""
        return self.scenario is not None and self.u_max is not None and self.zinf.shape[1] == 4

    @property
    def constraint_names(self) -> tuple[str, ...]:
        """Names of the columns of z∞.

        ``("u1", "u2", "q1", "q2")`` for the manipulator, else ``("z_inf_1", …, "z_inf_ni")``.
        """
        if self.is_manipulator:
            return MANIPULATOR_CONSTRAINTS
        return tuple(f"z_inf_{i + 1}" for i in range(self.zinf.shape[1]))

    @property
    def deadline_misses(self) -> int:
        """Number of samples with ``deadline_met`` False (0 for :func:`run`)."""
        return int(np.count_nonzero(~self.deadline_met))

    def violations(self) -> dict[str, list[int]]:
        """Samples k at which |z∞,i(k)| > 1, per constraint.

        Returns
        -------
        dict of str to list of int
            Keys :attr:`constraint_names` (u1, u2, q1, q2 for the manipulator, z_inf_1 … z_inf_ni for a linear
            run), each with its violating samples k in ascending order (strict, no tolerance).
        """
        out = {}
        for i, name in enumerate(self.constraint_names):
            out[name] = [int(k) for k in np.flatnonzero(np.abs(self.zinf[:, i]) > 1.0)]
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary of the run (the per-controller block of ``summary.json``).

        Returns
        -------
        dict of str to Any
            The summary, with the keys:

            peak_u_norm, peak_q_norm : [2]
                max_k |z∞,i(k)| for (u1, u2) and (q1, q2) (manipulator runs only).
            peak_zinf : [ni]
                max_k |z∞,i(k)| for every constrained output (every run; the manipulator's is u1, u2, q1, q2).
            violations : {name: list of k}
                Samples with |z∞,i(k)| > 1 (strict, no tolerance), per :attr:`constraint_names`.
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
                No verified solve produced the applied gain: status not in :data:`SOLVED_STATUSES` (e.g.
                "fallback") or verified False.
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
        peaks: dict[str, Any] = {}
        if self.is_manipulator:
            peaks = {"peak_u_norm": [peak(0), peak(1)], "peak_q_norm": [peak(2), peak(3)]}
        peaks["peak_zinf"] = [peak(i) for i in range(self.zinf.shape[1])]
        st = self.solve_time[:n] * 1e3
        solved = np.isfinite(st) & (st > 0)
        st = st[solved] if solved.any() else st  # RCHC solves once: statistics over the samples that solved
        ct = self.compute_time[np.isfinite(self.compute_time)] * 1e3  # every step called (a diverging one too)
        lag = self.sample_lag[np.isfinite(self.sample_lag)] * 1e3
        truncated = [int(k) for k in np.flatnonzero(self.truncated[:n])]
        fallback = [int(k) for k in np.flatnonzero(self.fallback[:n])]
        last = self.x[n]
        return {
            **peaks,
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

        Parameters
        ----------
        controller_name : str
            Value of the ``controller`` column (categorical) in every row, e.g. ``"rchc"``.

        Returns
        -------
        pandas.DataFrame
            S rows. Columns: controller, k, t, x1…xn (= x(k)), u1…um, the gain K (``K{r}{c}``, 1-based,
            e.g. K11…K28 for the manipulator; ``K{r}_{c}`` when n or m >= 10), z2_1…z2_nz, zinf_1…zinf_ni,
            w1…wnw, k1, k2 (the manipulator's real stiffness; absent for a linear run), delta_1…delta_nd (a
            linear run's δ(k)), lambda, rho, sigma, ellipsoid, solve_time [s], status, verified, fallback,
            certified, truncated, compute_time [s], deadline_met.  The final state x(S) is not a row (it has
            no input); it is ``self.x[-1]``.
        """
        import pandas as pd

        S = self.steps
        n, m = self.x.shape[1], self.u.shape[1]
        cols: dict[str, Any] = {
            "controller": pd.Categorical([controller_name] * S),
            "k": np.arange(S, dtype=np.int64),
            "t": self.t,
        }
        for i in range(n):
            cols[f"x{i + 1}"] = self.x[:S, i]
        for i in range(m):
            cols[f"u{i + 1}"] = self.u[:, i]
        sep = "" if n < 10 and m < 10 else "_"
        for r in range(m):
            for c in range(n):
                cols[f"K{r + 1}{sep}{c + 1}"] = self.K[:, r, c]
        for i in range(self.z2.shape[1]):
            cols[f"z2_{i + 1}"] = self.z2[:, i]
        for i in range(self.zinf.shape[1]):
            cols[f"zinf_{i + 1}"] = self.zinf[:, i]
        for i in range(self.w.shape[1]):
            cols[f"w{i + 1}"] = self.w[:, i]
        if self.k_real is not None:
            for i in range(self.k_real.shape[1]):
                cols[f"k{i + 1}"] = self.k_real[:, i]
        if self.delta is not None:
            for i in range(self.delta.shape[1]):
                cols[f"delta_{i + 1}"] = self.delta[:, i]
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
