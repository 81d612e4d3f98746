"""Evaluators — what a campaign case computes: fixed gain (RCHC), moving horizon (RCMHHC), linear test.

An evaluator is a picklable dataclass with ``config``, ``name``, ``batch_size``, ``prepare(out_dir)`` and
``evaluate(cases, prepared) -> list[dict]``.  Owns the evaluators of a campaign on the manipulator
(:class:`FixedGainEvaluator`, :class:`MovingHorizonEvaluator`, :class:`LinearTestEvaluator`), the choice
among them and the LFT one (:func:`default_evaluator`), the per-thread RCMHHC of moving-horizon cases, the
rows' assembly and their non-metric columns (``wall_time``, ``error``, ``fjms_version``), and the backend
check.  The per-case scenario is :mod:`fjms.campaign.case_scenario`'s, the RCHC gain record ``DIR/gain.json``
:mod:`fjms.campaign.gain_record`'s, the columns computed from a run :mod:`fjms.campaign.row_metrics`' and
:mod:`fjms.campaign.metrics`'; their names used here before (``_case_scenario``, ``_moving_horizon_columns``,
...) are re-exported.  Imports config, metrics, case_scenario, gain_record and row_metrics of this package
and, lazily, ``fjms.closed_loop``, ``fjms.params``, ``fjms.plant``, ``fjms.lmi``; must not import the
store, the runners or the worst-case search (they use evaluators, not the other way round).

Columns of a row (every evaluator returns all of them; ``fjms.report`` and ``runs.parquet`` read them):

* identifying (:meth:`Case.columns`): ``case_id``, ``seed``, ``delta1``, ``delta2``, ``delta_scale``,
  ``disturbance_scale``, ``amplitude_scale``, ``phase`` [rad, NaN = the scenario's], ``x0_scale``,
  ``x0_q1``, ``x0_dq1``, ``x0_q2``, ``x0_dq2``, ``controller``, ``constraint_mode``;
* constraint metrics (:func:`fjms.campaign.metrics.metrics_from_trajectory`): ``peak_u_norm_1/2``,
  ``peak_q_norm_1/2``, ``viol_steps_u1/u2/q1/q2``, ``violation_steps``, ``worst_peak_norm``,
  ``max_violation``, ``diverged``, ``diverged_at``;
* controller, over the samples that were run: ``lambda_min``, ``lambda_max`` (λ_k), ``sigma_steps``
  (σ_k > 0), ``fallback_steps`` (previous gain re-used), ``solver_failures`` (status other than
  ``optimal`` or ``almost_optimal``, or an unverified answer; a truncated answer is verified and
  ``optimal``, so it is not one), ``warm_steps`` (applied answer from a warm-started solve),
  ``truncated_steps`` (applied answer cut at the deadline), ``retry_steps`` (applied answer from the
  retry solver, see :func:`_moving_horizon_columns`), ``almost_steps`` (applied answer the solver's
  reduced-accuracy ``almost_optimal``, verified like any other), ``iterations_total`` (interior-point
  iterations of every solve, -1 if none reported), ``gap_max`` (largest relative duality gap of an
  applied answer, NaN where unknown); for RCHC rows the gain's solve (``iterations_total``) and zero
  counts;
* execution (:data:`fjms.campaign.config.EXECUTION_COLUMNS`, may differ between runs of the same case):
  ``solve_time_median``, ``solve_time_max``, ``solve_time_total`` [s] (solver time per sample, RCHC: the
  gain's), ``wall_time`` [s per case], ``attempts``; and ``error`` (empty, or the exception text of a case
  that raised), ``fjms_version``.

With ``CampaignConfig.deadline`` None every column but the execution ones is a function of (arguments,
seed, case id); with a deadline, which steps are truncated depends on the machine's speed and load.
"""

from __future__ import annotations

import functools
import json
import math
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .._io import atomic_write_text
from ..errors import ParameterError, SolverError
from .config import CampaignConfig, Case
from .metrics import metrics_batch, metrics_from_trajectory
# Defined in the modules of their topic; imported here under the names the rest of the package, the benches
# and the tests use (fjms.campaign.evaluators._case_arrays, ...).
from .case_scenario import _base_scenario, _case_arrays, _case_scenario, _limits, _params  # noqa: F401
from .gain_record import _gain_record, _load_gain
from .row_metrics import DEFAULT_RETRY_SOLVER, _fixed_gain_columns, _moving_horizon_columns  # noqa: F401


@functools.lru_cache(maxsize=1)
def _package_version() -> str:
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("fjms")
    except Exception:  # PackageNotFoundError or a broken metadata install
        return "unknown"


@dataclass
class FixedGainEvaluator:
    """RCHC cases: gain K of (51) solved once per campaign, cases in batches through the Rust closed loop.

    ``prepare(out_dir)`` solves the LMI problem (51) once (or loads ``DIR/gain.json`` written by an earlier
    run of the same campaign, so a resumed campaign uses the identical gain), records solver, status,
    iterations, solve time and verification there, and refuses a gain that failed its check
    (:class:`fjms.errors.SolverError`).  ``evaluate`` runs the cases through
    ``fjms.plant.simulate_fixed_gain`` (u(k) = K x(k), RK4 with ``substeps`` per sample) with each case's
    constant stiffness, disturbance sequence and x0.

    Parameters
    ----------
    config : CampaignConfig
        The campaign's arguments (scenario, steps, W, ...).
    params : fjms.Params or None
        Plant parameters (None = Table 2); kept as its ``as_dict()`` so the evaluator pickles.
    batch_size : int
        Cases per task.
    threads : int or None
        Rayon threads per batch call (None = all cores).
    name : str
        Evaluator name recorded in ``CampaignConfig.evaluator``.
    """

    config: CampaignConfig
    params: Any = None
    batch_size: int = 256
    threads: int | None = None
    name: str = "fixed_gain"

    def __post_init__(self) -> None:
        if self.params is not None and not isinstance(self.params, Mapping):
            self.params = self.params.as_dict()  # picklable

    def prepare(self, out_dir: str | os.PathLike[str] | None) -> dict[str, Any]:
        """Solve (or load from ``out_dir/gain.json``) the campaign's RCHC gain, once per campaign.

        Parameters
        ----------
        out_dir : path or None
            Campaign directory; the gain record is read from / written to ``gain.json`` there.  None: solved
            and not written.

        Returns
        -------
        dict
            ``gain`` (the record: ``K`` (2, 8), ``lam``, ``N``, ``status``, ``solver``, ``iterations``,
            ``solve_time`` [s], ``verification``, ``rho_f``), ``params`` (``Params.as_dict()``), ``scenario``
            (the base Scenario) and ``fjms_version``.

        Raises
        ------
        fjms.errors.SolverError
            The solver returned a non-finite or mis-shaped gain.
        fjms.errors.StateError
            ``gain.json`` exists but is unreadable or not a valid gain record.
        """
        from .. import closed_loop
        from ..params import Params

        params = Params(**self.params) if self.params is not None else Params()
        base = _base_scenario(self.config)
        gain_path = None if out_dir is None else Path(out_dir) / "gain.json"
        if gain_path is not None and gain_path.exists():
            rec = _load_gain(gain_path)
        else:
            ctrl = closed_loop.build_controller("rchc", base, params=params, W=self.config.W)
            res = ctrl.solve()
            K = np.asarray(res.K, dtype=float)
            if K.shape != (2, 8) or not np.isfinite(K).all():
                raise SolverError(f"RCHC returned a non-finite or mis-shaped gain (status {res.status!r})")
            rec = _gain_record(res, base.rho_f)
            if gain_path is not None:
                atomic_write_text(gain_path, json.dumps(rec, indent=2))
        # the version is looked up once here: importlib.metadata takes ~16 ms, in every worker otherwise
        return {"gain": rec, "params": params.as_dict(), "scenario": base, "fjms_version": _package_version()}

    def evaluate(self, cases: Sequence[Case], prepared: Mapping[str, Any]) -> list[dict[str, Any]]:
        """Rows of the given cases.

        Parameters
        ----------
        cases : sequence of Case
            The cases of one task.
        prepared : mapping
            What :meth:`prepare` returned.

        Returns
        -------
        list of dict
            One row per case, in the order of ``cases``, with every column of the module docstring.
        """
        from .. import plant

        params, base, rec = _params(prepared["params"]), prepared["scenario"], prepared["gain"]
        K = np.asarray(rec["K"], dtype=float)
        t0 = time.perf_counter()
        x0, w_seq, k_seq = _case_arrays(base, cases, self.config.W, params)
        Bw = base.Bw(params)
        traj = plant.simulate_fixed_gain(
            K, x0, w_seq, k_seq, params=params, Bw=Bw, Ts=base.Ts, substeps=base.substeps, threads=self.threads
        )
        wall = (time.perf_counter() - t0) / max(1, len(cases))
        u_max, q_max = _limits(params, self.config.W, base)
        metrics = metrics_batch(traj.states, traj.inputs, traj.diverged_at, u_max=u_max, q_max=q_max)
        # the columns every case of the task shares (one gain, one batch)
        same = _fixed_gain_columns(
            rec["lam"], int(rec["iterations"]) if rec.get("iterations") is not None else -1, rec["solve_time"]
        )
        same.update({"wall_time": wall, "error": "",
                     "fjms_version": prepared.get("fjms_version") or _package_version()})
        rows = []
        for b, c in enumerate(cases):
            row = c.columns(self.config)
            row.update(metrics[b])
            row.update(same)
            rows.append(row)
        return rows


#: One RCMHHC per worker thread, re-used by consecutive cases of the same campaign: (key, controller).
_CONTROLLER_CACHE = threading.local()


def _moving_horizon_controller(config: CampaignConfig, base: Any, params: Any) -> Any:
    """The RCMHHC of a campaign for this thread, built once and ``reset`` by ``closed_loop.run`` per case.

    What a case changes (real stiffness, disturbance amplitude and phase, x0) is the plant's and the
    scenario's, not the controller's: model, Ts, ρ_f, χ1, χ2, constraint mode, backend, warm start and
    deadline are the campaign's.  Re-using the controller spares each case the model build and the RCHC
    gain of (51) (RCMHHC's k = 0 fallback), solved once per thread; ``reset(x0)`` clears every per-run
    state, warm start included, so a case's row does not depend on the cases the thread ran before it
    (``tests/test_campaign_mh.py`` checks it).  Thread-local: a Dask worker may run tasks in threads.
    """
    from .. import closed_loop

    key = json.dumps([config.to_dict(), params.as_dict()], sort_keys=True)
    held = getattr(_CONTROLLER_CACHE, "held", None)
    if held is not None and held[0] == key:
        return held[1]
    ctrl = closed_loop.build_controller(
        "rcmhhc", base, params=params, W=config.W, backend=config.backend, warm_start=config.warm_start,
        deadline=config.deadline, deadline_margin=config.deadline_margin, feasible_start=config.feasible_start,
    )
    _CONTROLLER_CACHE.held = (key, ctrl)
    return ctrl


@dataclass
class MovingHorizonEvaluator:
    """RCMHHC cases, one per task: ``fjms.closed_loop.run(controller, scenario)`` on the nonlinear plant.

    Per case: the case's Scenario (see :class:`Case`), the campaign's controller
    (``closed_loop.build_controller("rcmhhc", ...)`` with the config's backend, ``warm_start`` and
    ``deadline``; built once per worker thread, reset for each case, see :func:`_moving_horizon_controller`),
    and the closed loop of eq. (58)-(60).  The row records the constraint metrics plus the controller's
    per-case counts and times (module docstring, "Columns of a row").

    Parameters
    ----------
    config : CampaignConfig
        The campaign's arguments (scenario, steps, W, constraint mode, backend, warm start, deadline).
    params : fjms.Params or None
        Plant parameters (None = Table 2); kept as its ``as_dict()`` so the evaluator pickles.
    batch_size : int
        Cases per task (default 1: a case is a full moving-horizon run).
    name : str
        Evaluator name recorded in ``CampaignConfig.evaluator``.
    """

    config: CampaignConfig
    params: Any = None
    batch_size: int = 1
    name: str = "moving_horizon"

    def __post_init__(self) -> None:
        if self.params is not None and not isinstance(self.params, Mapping):
            self.params = self.params.as_dict()  # picklable

    def prepare(self, out_dir: str | os.PathLike[str] | None) -> dict[str, Any]:
        """What every case of the campaign shares: the plant parameters and the base scenario.

        Parameters
        ----------
        out_dir : path or None
            Campaign directory; unused (nothing is written).

        Returns
        -------
        dict
            ``params`` (``Params.as_dict()``) and ``scenario`` (the base Scenario).
        """
        from ..params import Params

        params = Params(**self.params) if self.params is not None else Params()
        return {"params": params.as_dict(), "scenario": _base_scenario(self.config)}

    def evaluate(self, cases: Sequence[Case], prepared: Mapping[str, Any]) -> list[dict[str, Any]]:
        """Rows of the given cases.

        Parameters
        ----------
        cases : sequence of Case
            The cases of one task.
        prepared : mapping
            What :meth:`prepare` returned.

        Returns
        -------
        list of dict
            One row per case, in the order of ``cases``, with every column of the module docstring.
        """
        from .. import closed_loop

        params, base = _params(prepared["params"]), prepared["scenario"]
        _check_backend(self.config.backend)
        u_max, q_max = _limits(params, self.config.W, base)
        rows = []
        for c in cases:
            t0 = time.perf_counter()
            sc = _case_scenario(base, c, self.config.W)
            ctrl = _moving_horizon_controller(self.config, base, params)
            res = closed_loop.run(ctrl, sc, params=params, W=self.config.W)
            row = c.columns(self.config)
            row.update(metrics_from_trajectory(res.x, res.u, int(res.diverged_at), u_max=u_max, q_max=q_max))
            row.update(_moving_horizon_columns(res, getattr(ctrl, "retry_solver", DEFAULT_RETRY_SOLVER)))
            row["wall_time"] = time.perf_counter() - t0
            row["error"] = ""
            row["fjms_version"] = _package_version()
            rows.append(row)
        return rows


@dataclass
class LinearTestEvaluator:
    """A cheap, deterministic stand-in case function for testing and benchmarking the machinery.

    Each case is a discrete linear closed loop ``x⁺ = A(δ) x + b ω(k)`` of two decoupled damped oscillators
    whose frequency scales with √(1 + W δ), driven by ω = a sin(kπ/10 + phase) for ``steps`` samples,
    started at the case's x0; "inputs" are u = −[100, 50]·x_angles.  Rows have the same columns as the
    real evaluators.  It is *not* the manipulator; it exists so that plan/runner/store can be tested
    without the plant and the SDP solvers.

    Parameters
    ----------
    config : CampaignConfig
        The campaign's arguments (only ``W`` is used, with the cases it plans).
    steps : int
        Samples per case (default 50; ``config.steps`` is not used).
    batch_size : int
        Cases per task.
    delay : float
        Seconds to sleep per case (to make tasks overlap in tests); 0 by default.
    name : str
        Evaluator name recorded in ``CampaignConfig.evaluator``.
    """

    config: CampaignConfig
    steps: int = 50
    batch_size: int = 4
    delay: float = 0.0
    name: str = "linear_test"

    def prepare(self, out_dir: str | os.PathLike[str] | None) -> dict[str, Any]:
        """The fixed constraint limits of the test cases.

        Parameters
        ----------
        out_dir : path or None
            Campaign directory; unused.

        Returns
        -------
        dict
            ``u_max`` (100, 50) and ``q_max`` (0.15, 0.15).
        """
        return {"u_max": (100.0, 50.0), "q_max": (0.15, 0.15)}

    def evaluate(self, cases: Sequence[Case], prepared: Mapping[str, Any]) -> list[dict[str, Any]]:
        """Rows of the given cases.

        Parameters
        ----------
        cases : sequence of Case
            The cases of one task.
        prepared : mapping
            What :meth:`prepare` returned.

        Returns
        -------
        list of dict
            One row per case, in the order of ``cases``, with every column of the module docstring.
        """
        rows = []
        for c in cases:
            t0 = time.perf_counter()
            if self.delay:
                time.sleep(self.delay)
            x = np.zeros((self.steps + 1, 8))
            x[0] = c.x0_offset
            u = np.zeros((self.steps, 2))
            phase = 0.0 if c.phase is None else c.phase
            for j in range(2):
                wn = 10.0 * math.sqrt(1.0 + self.config.W[j] * c.delta[j]) * (1 + j)
                Ts, zeta = 0.01, 0.05
                A = np.array([[1.0, Ts], [-(wn**2) * Ts, 1.0 - 2 * zeta * wn * Ts]])
                s = x[0, [2 * j, 2 * j + 1]].copy()
                for k in range(self.steps):
                    w = (math.pi / 6) * c.amplitude_scale * math.sin(k * math.pi / 10 + phase)
                    u[k, j] = -(100.0, 50.0)[j] * s[0]
                    s = A @ s + np.array([Ts * w, 0.0])
                    x[k + 1, 2 * j], x[k + 1, 2 * j + 1] = s
            row = c.columns(self.config)
            row.update(metrics_from_trajectory(x, u, -1, u_max=prepared["u_max"], q_max=prepared["q_max"]))
            row.update(_fixed_gain_columns(float("nan"), 0, 0.0))
            row.update({"wall_time": time.perf_counter() - t0, "error": "", "fjms_version": _package_version()})
            rows.append(row)
        return rows


def default_evaluator(config: CampaignConfig, *, params: Any = None, threads: int | None = None) -> Any:
    """The default evaluator of a campaign.

    RCHC → :class:`FixedGainEvaluator`, RCMHHC → :class:`MovingHorizonEvaluator`; a campaign over an LFT
    system (``config.system``) → :class:`fjms.campaign.lft_cases.LFTEvaluator`.

    Parameters
    ----------
    config : CampaignConfig
        The campaign's arguments.
    params : fjms.Params, optional
        Plant parameters (None = Table 2); unused for a campaign over an LFT system.
    threads : int, optional
        Rayon threads per batch call of :class:`FixedGainEvaluator` (None = all cores); unused otherwise.

    Returns
    -------
    FixedGainEvaluator, MovingHorizonEvaluator or LFTEvaluator
        The evaluator, built with ``config``.
    """
    if config.system is not None:
        from .lft_cases import LFTEvaluator  # it imports this module

        return LFTEvaluator(config)
    if config.controller == "rchc":
        return FixedGainEvaluator(config, params=params, threads=threads)
    return MovingHorizonEvaluator(config, params=params)


def _check_backend(backend: str) -> None:
    from .. import lmi

    if not isinstance(backend, str) or backend not in lmi.BACKENDS:
        raise ParameterError(f"backend must be one of {sorted(lmi.BACKENDS)}, got {backend!r}")
