"""The per-case summary columns computed from a closed-loop run, for every kind of campaign row.

Owns the columns a row takes from the run itself (not from the case): the controller columns of a
moving-horizon run (:func:`_moving_horizon_columns`: λ range, σ/fallback/failure/warm/truncated/retry/almost
counts, iterations, duality gap, solve times) and of a run under one fixed gain
(:func:`_fixed_gain_columns`: the fixed-gain and linear-test rows), and the columns of a row over an LFT
system (:func:`lft_metrics`: peaks and violations of |z∞,i|, divergence, final state;
:func:`_lft_controller_columns`: the moving-horizon columns with ``solved_steps``).  The manipulator's
constraint metrics from (x, u) arrays are :mod:`fjms.campaign.metrics`'.  The column names, their meaning
and their order are those of the modules that assemble the rows (:mod:`fjms.campaign.evaluators`,
:mod:`fjms.campaign.lft_cases`).  Imports nothing of this package and, lazily, only the status sets of
:mod:`fjms.controllers` and :mod:`fjms.closed_loop.result`; must not import the evaluators, the store or the
runners.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


#: The RCMHHC's ``retry_solver`` when the controller does not say (the default of
#: :class:`fjms.controllers.RCMHHC` and of every campaign's controller).
DEFAULT_RETRY_SOLVER = "cvxopt"


def _moving_horizon_columns(res: Any, retry_solver: str | None = DEFAULT_RETRY_SOLVER) -> dict[str, Any]:
    """The controller columns of a moving-horizon row from a ``ClosedLoopResult`` (and its step records).

    Parameters
    ----------
    res : fjms.closed_loop.ClosedLoopResult
        Or anything with its attributes (``records``, ``steps_run``, ``lam``, ``sigma``, ``solve_time``,
        ``verified``, ``fallback``, ``status``); a record without a field counts as its default.
    retry_solver : str or None
        The controller's ``retry_solver`` (policy step 2 of :mod:`fjms.controllers`).

    Returns
    -------
    dict
        The controller columns of a row (:mod:`fjms.campaign.evaluators`, "Columns of a row"), in this
        order: ``lambda_min``, ``lambda_max``, ``sigma_steps``, ``fallback_steps``, ``solver_failures``,
        ``warm_steps``, ``truncated_steps``, ``retry_steps``, ``almost_steps``, ``iterations_total``,
        ``gap_max``, ``solve_time_median``, ``solve_time_max``, ``solve_time_total`` [s]; of which:

        ``retry_steps``
            Samples run whose applied answer came from the retry solver: a step record with
            ``retries > 0`` (a retry was made at this sample), ``fallback`` False (an answer was
            applied) and ``solver == retry_solver`` (``solver`` is the applied answer's solver; an
            answer of the first solver at a higher σ after a failed retry is not counted). With
            ``retry_solver`` None the retry re-uses the first solver and the records cannot tell
            its answer from the first try's: every non-fallback sample with ``retries > 0`` is
            counted (an upper bound).
        ``almost_steps``
            Samples run whose record has status ``"almost_optimal"``.
    """
    # only the samples that were run: after a divergence the rest hold status "not_run" and NaN, which is
    # neither a solver failure nor a solve time (as in ClosedLoopResult.summary)
    n = int(getattr(res, "steps_run", len(res.status)))
    lam = np.asarray(res.lam, dtype=float)[:n]
    sigma = np.asarray(res.sigma, dtype=float)[:n]
    st = np.asarray(res.solve_time, dtype=float)[:n]
    st = st[np.isfinite(st)]
    verified = np.asarray(res.verified, dtype=bool)[:n]
    from ..controllers import ACCEPTED_STATUSES  # an applied, verified answer: not a solver failure

    status_bad = np.array([str(s) not in ACCEPTED_STATUSES for s in list(res.status)[:n]], dtype=bool)
    fin = lam[np.isfinite(lam)]
    records = list(res.records)[:n]
    iters = [int(r.iterations) for r in records if int(r.iterations) >= 0]
    gaps = np.array([float(getattr(r, "gap", math.nan)) for r in records], dtype=float)
    gaps = gaps[np.isfinite(gaps)]

    def retried(r: Any) -> bool:
        if int(getattr(r, "retries", 0)) <= 0 or bool(getattr(r, "fallback", False)):
            return False
        return retry_solver is None or str(getattr(r, "solver", "")) == retry_solver

    return {
        "lambda_min": float(fin.min()) if fin.size else float("nan"),
        "lambda_max": float(fin.max()) if fin.size else float("nan"),
        "sigma_steps": int(np.count_nonzero(sigma > 0)),
        "fallback_steps": int(np.count_nonzero(np.asarray(res.fallback, dtype=bool)[:n])),
        "solver_failures": int(np.count_nonzero(status_bad | ~verified)),
        "warm_steps": sum(1 for r in records if bool(getattr(r, "warm", False))),
        "truncated_steps": sum(1 for r in records if bool(getattr(r, "truncated", False))),
        "retry_steps": sum(1 for r in records if retried(r)),
        "almost_steps": sum(1 for r in records if str(getattr(r, "status", "")) == "almost_optimal"),
        "iterations_total": sum(iters) if iters or not records else -1,
        "gap_max": float(gaps.max()) if gaps.size else float("nan"),
        "solve_time_median": float(np.median(st)) if st.size else float("nan"),
        "solve_time_max": float(st.max()) if st.size else float("nan"),
        "solve_time_total": float(st.sum()),
    }


def _fixed_gain_columns(lam: Any, iterations_total: Any, solve_time: Any) -> dict[str, Any]:
    """The controller columns of a row whose samples all applied one gain (no per-sample solve).

    The keys and their order are those of :func:`_moving_horizon_columns`; every per-sample count is 0,
    ``gap_max`` NaN.  The values are taken as they are (no conversion), so a row holds what the caller
    recorded.

    Parameters
    ----------
    lam : float
        The gain's λ, both ``lambda_min`` and ``lambda_max`` (NaN where there is none).
    iterations_total : int
        Interior-point iterations of the gain's solve (-1 if not reported, 0 where nothing was solved).
    solve_time : float
        The gain's solve time [s], as ``solve_time_median``, ``solve_time_max`` and ``solve_time_total``.

    Returns
    -------
    dict
        ``lambda_min``, ``lambda_max``, ``sigma_steps``, ``fallback_steps``, ``solver_failures``,
        ``warm_steps``, ``truncated_steps``, ``retry_steps``, ``almost_steps``, ``iterations_total``,
        ``gap_max``, ``solve_time_median``, ``solve_time_max``, ``solve_time_total``.
    """
    return {
        "lambda_min": lam,
        "lambda_max": lam,
        "sigma_steps": 0,
        "fallback_steps": 0,
        "solver_failures": 0,
        "warm_steps": 0,
        "truncated_steps": 0,
        "retry_steps": 0,
        "almost_steps": 0,
        "iterations_total": iterations_total,
        "gap_max": float("nan"),
        "solve_time_median": solve_time,
        "solve_time_max": solve_time,
        "solve_time_total": solve_time,
    }


def lft_metrics(res: Any) -> dict[str, Any]:
    """The constraint and state columns of an LFT row.

    Over the samples that were run (``steps_run``): peaks of |z∞,i| (inf when no sample was run),
    violation counts (strict |z∞,i| > 1), divergence, and the final state's norm and ratio to ‖x(0)‖
    (inf when the run diverged; the ratio NaN when x(0) = 0).

    Parameters
    ----------
    res : fjms.closed_loop.ClosedLoopResult
        Of :func:`fjms.closed_loop.run_lft` (or anything with ``steps_run``, ``zinf`` (S, ni) with at least
        ``steps_run`` rows, ``diverged_at`` (-1 = never) and ``x`` (S+1, n)).

    Returns
    -------
    dict
        The columns ``peak_zinf_<i>``, ``viol_steps_zinf_<i>`` (i = 1 … ni), ``violation_steps``,
        ``worst_peak_norm``, ``max_violation``, ``diverged``, ``diverged_at``, ``final_state_norm``,
        ``final_state_ratio``, in this order (|z∞,i| is normalised: 1 is the limit).
    """
    n = int(res.steps_run)
    zi = np.abs(np.asarray(res.zinf, dtype=float)[:n])
    ni = zi.shape[1]
    out: dict[str, Any] = {}
    peaks = zi.max(axis=0) if n else np.full(ni, np.inf)
    viol = zi > 1.0
    for i in range(ni):
        out[f"peak_zinf_{i + 1}"] = float(peaks[i])
    for i in range(ni):
        out[f"viol_steps_zinf_{i + 1}"] = int(np.count_nonzero(viol[:, i]))
    worst = float(peaks.max())
    diverged = int(res.diverged_at) >= 0
    x0 = float(np.linalg.norm(res.x[0]))
    xf = math.inf if diverged else float(np.linalg.norm(res.x[-1]))
    out.update({
        "violation_steps": int(np.count_nonzero(viol.any(axis=1))),
        "worst_peak_norm": worst,
        "max_violation": max(0.0, worst - 1.0),
        "diverged": diverged,
        "diverged_at": int(res.diverged_at),
        "final_state_norm": xf,
        "final_state_ratio": xf / x0 if x0 > 0 else math.nan,
    })
    return out


def _lft_controller_columns(res: Any, retry_solver: str | None) -> dict[str, Any]:
    """The controller columns of an LFT row: the moving-horizon ones, with ``solved_steps`` added.

    ``solver_failures`` is replaced: it counts RCHC's ``fixed`` steps (the verified gain re-applied) as
    solved, so it is the samples run minus ``solved_steps``.

    Parameters
    ----------
    res : fjms.closed_loop.ClosedLoopResult
        Of :func:`fjms.closed_loop.run_lft` (the attributes read by :func:`_moving_horizon_columns`).
    retry_solver : str or None
        The controller's ``retry_solver``.

    Returns
    -------
    dict
        The columns of :func:`_moving_horizon_columns` (their order) and then ``solved_steps``.
    """
    from ..closed_loop.result import SOLVED_STATUSES

    out = _moving_horizon_columns(res, retry_solver)
    n = int(res.steps_run)
    ok = [str(s) in SOLVED_STATUSES and bool(v) for s, v in zip(list(res.status)[:n], res.verified[:n])]
    out["solved_steps"] = int(sum(ok))
    out["solver_failures"] = int(n - sum(ok))
    return out
