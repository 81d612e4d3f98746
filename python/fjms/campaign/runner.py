"""The campaign driver :func:`run`: checks, ``campaign.json``, plan, then a runner, then compaction.

Owns the arguments of a run, the resume rules (``DIR/campaign.json`` must match) and :class:`CampaignResult`;
the execution itself is :mod:`fjms.campaign.processes` (local) or :mod:`fjms.campaign.dask_runner`.  May
import every module of this package except the worst-case search; must not import ``fjms.report`` or the CLI.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .._io import atomic_write_text
from ..errors import ParameterError
from .config import (
    CampaignConfig,
    _check_params,
    _check_path,
    _check_progress,
    _finite,
    _integer,
    _Planner,
    _scenario_dict,
)
from .dask_runner import _connect_dask, _execute_dask
from .evaluators import _base_scenario, _check_backend, _package_version, default_evaluator
from .lft_plan import system_record
from .faults import FAULT_ENV, _Recorder, parse_faults
from .processes import _execute
from .store import _RUNS_NAME, Store, _prepare_dir


_META_NAME = "campaign.json"

_FORMAT = 1


@dataclass(frozen=True)
class CampaignResult:
    """Outcome of :func:`run`.

    Attributes
    ----------
    out : Path
        Campaign directory.
    n_total : int
        Plan size.
    n_skipped : int
        Cases already finished before this run (resume).
    n_run : int
        Cases finished by this run.
    n_errors : int
        Stored cases whose row carries an error text (all runs).
    runs_path : Path
        ``DIR/runs.parquet``.
    wall_time : float
        Seconds spent in this run.
    """

    out: Path
    n_total: int
    n_skipped: int
    n_run: int
    n_errors: int
    runs_path: Path
    wall_time: float


def _versions() -> dict[str, str]:
    out = {"fjms": _package_version(), "python": sys.version.split()[0]}
    for mod in ("numpy", "scipy", "cvxpy", "clarabel", "pandas", "pyarrow"):
        try:
            out[mod] = __import__(mod).__version__
        except Exception:
            out[mod] = "unavailable"
    return out


#: Arguments that ``campaign.json`` files written before they existed do not hold, and the value those
#: campaigns ran with: RCMHHC solved every step cold and ran to tolerance (issue 10 added both).  RCHC
#: rows do not depend on them, so an older RCHC campaign takes the current defaults.
_ABSENT_ARGUMENTS = {"rcmhhc": {"warm_start": False, "deadline": None},
                     "rchc": {"warm_start": True, "deadline": None}}


def _stored_arguments(meta: Any) -> dict[str, Any]:
    """The arguments of a stored ``campaign.json``, with the values implied for arguments it predates."""
    old = meta.get("arguments", {}) if isinstance(meta, dict) else {}
    if not isinstance(old, dict) or not old:
        return {}
    out = {**_ABSENT_ARGUMENTS.get(old.get("controller"), {}), **old}
    if out.get("deadline") is not None:
        # a campaign with a deadline from before deadline_margin existed solved the problem as formulated,
        # and one from before feasible_start existed started its warm solves as usual
        out.setdefault("deadline_margin", 0.0)
        out.setdefault("feasible_start", False)
    return out


def _check_meta(out: Path, config: CampaignConfig) -> None:
    meta_path = out / _META_NAME
    args = config.to_dict()
    if meta_path.exists():
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, ValueError) as exc:
            raise ParameterError(f"{meta_path} exists but cannot be read ({exc}); refusing to resume") from None
        old = _stored_arguments(meta)
        if old != args:
            diff = sorted(k for k in set(old) | set(args) if old.get(k) != args.get(k))
            detail = ", ".join(f"{k}: stored {old.get(k)!r} vs given {args.get(k)!r}" for k in diff)
            raise ParameterError(
                f"{out} holds a campaign with different arguments ({detail}); refusing to resume — "
                f"use another --out directory or the original arguments"
            )
        return
    meta = {
        "format": _FORMAT,
        "arguments": args,
        "seed": config.seed,
        "plan_size": config.n,
        # how RCMHHC solved its steps (also in "arguments"; unused by RCHC): with a deadline the rows depend
        # on the machine's speed, see CampaignConfig
        "controller_options": {"backend": config.backend, "warm_start": config.warm_start,
                               "deadline": config.deadline,
                               "deadline_margin": None if config.deadline is None else config.deadline_margin,
                               "feasible_start": None if config.deadline is None else config.feasible_start,
                               "reproducible": config.deadline is None},
        "versions": _versions(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "fault_env": FAULT_ENV,
    }
    atomic_write_text(meta_path, json.dumps(meta, indent=2))


def run(
    out: str | os.PathLike[str],
    n: int,
    seed: int,
    *,
    controller: str = "rchc",
    constraint_mode: str = "paper",
    scenario: Any = None,
    steps: int | None = None,
    delta: str = "uniform",
    delta_scale: float = 1.0,
    disturbance_scale: float = 1.0,
    random_phase: bool = False,
    x0_scale: float = 0.0,
    W: tuple[float, float] = (0.2, 0.2),
    backend: str = "ipm",
    warm_start: bool = True,
    deadline: float | None = None,
    deadline_margin: float = CampaignConfig.deadline_margin,
    feasible_start: bool = CampaignConfig.feasible_start,
    system: Any = None,
    delta_switch: int = 0,
    rho_f: float | None = None,
    chi1: float | None = None,
    chi2: float | None = None,
    params: Any = None,
    workers: int | None = None,
    scheduler: str | None = None,
    evaluator: Any = None,
    batch_size: int | None = None,
    max_attempts: int = 3,
    connect_timeout: float = 5.0,
    progress: Callable[[int, int], None] | None = None,
) -> CampaignResult:
    """Run (or resume) a campaign in directory ``out``.

    Parameters
    ----------
    out : path
        Campaign directory (created); holds ``campaign.json``, ``store.sqlite``, ``runs.parquet``.
    n : int
        Plan size N (number of cases), 1 ≤ N < 2**31 (see :class:`CampaignConfig`).
    seed : int
        Root seed S ≥ 0 of the per-case ``numpy.random.SeedSequence`` streams.
    controller : {"rchc", "rcmhhc"}
        Fixed gain of (51) or moving-horizon controller of (59).
    constraint_mode : {"paper", "consistent"}
        Form of the constraint LMI (54) (see :class:`CampaignConfig`).
    scenario : closed_loop.Scenario, dict, path to a TOML file, or None
        Base scenario (None = the paper's section 6); manipulator campaigns only.
    steps : int or None
        Number of samples, ≥ 1 (None: the scenario's; 100 for a campaign over a system).
    delta : {"uniform", "vertices", "grid", "lhs"}
        Design of δ over [−F, F]^nd (see :class:`CampaignConfig`; "uniform" or "vertices" with ``system``).
    delta_scale : float
        F ≥ 0 with F·W_i < 1 (F ≤ 1 with ``system``).
    disturbance_scale : float
        A ≥ 0; the disturbance amplitude factor a ~ U[0, A].
    random_phase : bool
        Disturbance phase ~ U[0, 2π) [rad] instead of the scenario's.
    x0_scale : float
        X ≥ 0; scale of the random initial-state offset (see :class:`CampaignConfig`).
    W : (float, float)
        Normalised uncertainty weights W_k1, W_k2 of eq. (13), each in (0, 1).
    backend : str
        SDP backend of the per-step problem (a key of ``fjms.lmi.BACKENDS``); recorded in ``campaign.json``.
    warm_start : bool
        RCMHHC warm-starts each step's solve from the previous one (default True); recorded.
    deadline : float or None
        RCMHHC per-step wall-time budget [s]; None (default) keeps the rows reproducible; recorded.
    deadline_margin : float
        With a deadline: RCMHHC's ``deadline_margin`` (default 3e-7, see :class:`CampaignConfig`); recorded.
    feasible_start : bool
        With a deadline: RCMHHC's ``feasible_start`` (default True, see :class:`CampaignConfig`); recorded.
    system : fjms.lft.DiscreteLFTSystem, path to a TOML file, or None
        None (default): the manipulator.  Else every case is the linear closed loop
        :func:`fjms.closed_loop.run_lft` of this system (a TOML file is read by
        :func:`fjms.lft.system_from_toml`) under ``controller``; the system is recorded in ``campaign.json``
        and a resume with another one is refused.  See :class:`CampaignConfig` for what a case draws and
        :mod:`fjms.campaign.lft_cases` for the columns of its rows.
    delta_switch : int
        Campaigns over a system only: δ constant (0, the default) or redrawn every ``delta_switch`` samples.
    rho_f : float or None
        Campaigns over a system only: ellipsoid level ρ_f > 0 (None = 10).
    chi1 : float or None
        Campaigns over a system only: RCMHHC objective weight χ1 ≥ 0 (None = 0.1).
    chi2 : float or None
        Campaigns over a system only: RCMHHC objective weight χ2 ≥ 0 (None = 1); not both χ1, χ2 zero.
    params : fjms.Params, optional
        Plant parameters (Table 2 by default).
    workers : int, optional
        Local worker processes (default ``os.cpu_count()``); ignored with ``scheduler``.
    scheduler : str, optional
        Dask scheduler address ``tcp://HOST:PORT``; checked before any work starts.
    evaluator : object, optional
        What a case computes (default: :func:`default_evaluator`); must be picklable.
    batch_size : int, optional
        Cases per task (default: the evaluator's, reduced so every worker gets work).
    max_attempts : int
        Attempts per case when workers die; then the case is stored with an error.
    connect_timeout : float
        Seconds to wait for the Dask scheduler.
    progress : callable(done, total), optional
        Called after every stored task (the CLI passes a tqdm bar here).

    Returns
    -------
    CampaignResult
        Directory, counts of cases (total, skipped as already stored, run now, stored with an error), path
        of ``runs.parquet`` and the wall time [s] of this call.

    Raises
    ------
    fjms.errors.ParameterError
        Invalid argument, unwritable ``out``, unreachable scheduler, or ``out`` holds a campaign with other
        arguments — all raised before any case is run.
    KeyboardInterrupt
        After storing every finished case and compacting ``runs.parquet``.
    """
    t_start = time.perf_counter()
    _check_path("out", out)
    _check_progress(progress)
    if evaluator is not None:
        missing = [a for a in ("prepare", "evaluate", "batch_size") if not hasattr(evaluator, a)]
        is_dc = dataclasses.is_dataclass(evaluator) and not isinstance(evaluator, type)
        if missing or not is_dc or "config" not in {f.name for f in dataclasses.fields(evaluator)}:
            raise ParameterError(
                "evaluator must be a dataclass instance with a config field and prepare, evaluate, batch_size "
                f"(like LinearTestEvaluator), got {type(evaluator).__name__}"
                + (f" missing {', '.join(missing)}" if missing else "")
            )
    _check_params(params)
    scen_dict = _scenario_dict(scenario)
    spec = system_record(system)
    name = getattr(evaluator, "name", None) if evaluator is not None else None
    config = CampaignConfig(
        n=n,
        seed=seed,
        controller=controller,
        constraint_mode=constraint_mode,
        scenario=scen_dict,
        steps=steps,
        delta=delta,
        delta_scale=delta_scale,
        disturbance_scale=disturbance_scale,
        random_phase=random_phase,
        x0_scale=x0_scale,
        W=W,
        evaluator=name or ("lft" if spec is not None else "fixed_gain" if controller == "rchc" else "moving_horizon"),
        backend=backend,
        warm_start=warm_start,
        deadline=deadline,
        deadline_margin=deadline_margin,
        feasible_start=feasible_start,
        system=spec,
        delta_switch=delta_switch,
        rho_f=rho_f,
        chi1=chi1,
        chi2=chi2,
    )
    if (config.controller == "rcmhhc" or config.system is not None) and evaluator is None:
        _check_backend(config.backend)
    if workers is None:
        workers = os.cpu_count() or 1
    workers = _integer("workers", workers)
    if workers < 1:
        raise ParameterError(f"workers must be >= 1, got {workers}")
    max_attempts = _integer("max_attempts", max_attempts)
    if max_attempts < 1:
        raise ParameterError(f"max_attempts must be >= 1, got {max_attempts}")
    if batch_size is not None and (_integer("batch_size", batch_size) < 1):
        raise ParameterError(f"batch_size must be >= 1, got {batch_size}")
    connect_timeout = _finite("connect_timeout", connect_timeout)
    if connect_timeout <= 0:
        raise ParameterError(f"connect_timeout must be > 0 seconds, got {connect_timeout}")
    if scheduler is not None and not isinstance(scheduler, str):
        raise ParameterError(f"scheduler must be an address string like tcp://HOST:PORT, got {scheduler!r}")
    if evaluator is None and config.system is None:
        _base_scenario(config)  # a scenario that fails validation is refused before DIR is touched
    faults = parse_faults(os.environ.get(FAULT_ENV))
    out_path = Path(out)
    _prepare_dir(out_path)

    client = _connect_dask(scheduler, connect_timeout) if scheduler is not None else None
    try:
        if evaluator is None:
            threads = None if client is not None else max(1, (os.cpu_count() or 1) // workers)
            evaluator = default_evaluator(config, params=params, threads=threads)
        elif getattr(evaluator, "config", config) != config:
            evaluator = dataclasses.replace(evaluator, config=config)
        _check_meta(out_path, config)
        with Store(out_path) as store:
            done_before = store.finished_ids()
            todo = [i for i in range(config.n) if i not in done_before]
            if progress is not None:
                progress(len(done_before), config.n)
            n_run, known = 0, None
            if todo:
                prepared = evaluator.prepare(out_path)
                cases = _Planner(config, todo)  # drawn chunk by chunk as tasks are submitted
                bs = batch_size or max(1, min(int(evaluator.batch_size), math.ceil(len(todo) / (4 * workers))))
                pending = [todo[k : k + bs] for k in range(0, len(todo), bs)]
                rec = _Recorder(store, cases, config, faults, max_attempts, progress, len(done_before), config.n)
                try:
                    if client is not None:
                        _execute_dask(client, store, evaluator, prepared, cases, pending, faults, rec)
                    else:
                        _execute(store, evaluator, prepared, cases, pending, workers, faults, rec)
                except KeyboardInterrupt:
                    store.compact(rec.known)  # every finished case is already durable in the store
                    raise
                n_run, known = rec.n_new, rec.known
            store.compact(known)
            n_err = store.error_count()
    finally:
        if client is not None:
            client.close()
    return CampaignResult(
        out=out_path,
        n_total=config.n,
        n_skipped=len(done_before),
        n_run=n_run,
        n_errors=n_err,
        runs_path=out_path / _RUNS_NAME,
        wall_time=time.perf_counter() - t_start,
    )
