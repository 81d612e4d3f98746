"""Monte Carlo robustness campaigns over the stiffness uncertainty δ: plan → runner → store.

A campaign asks how often a controller keeps its constraints |z∞,i| ≤ 1 (eq. 16, section 6:
|u1| ≤ 100 N·m, |u2| ≤ 50 N·m, |q1|, |q2| ≤ 0.15 rad) on the *nonlinear* plant when the real joint
stiffness is k = k̄(1 + W δ) (eq. 13), constant over the run, and the disturbance amplitude, phase and
initial state vary.

Three parts, each ignorant of the others' internals:

* **Plan** (:func:`plan`): the list of :class:`Case` objects.  Case ``i``'s random draws come from
  ``numpy.random.SeedSequence(seed, spawn_key=(i,))`` (identical to ``SeedSequence(seed).spawn(n)[i]``), so a
  case depends only on ``(seed, i)`` (and, for ``lhs``/``grid`` designs, on the plan size), never on the
  worker that ran it.
* **Runner** (:func:`run`): executes tasks (lists of cases) through an *evaluator* — any picklable object
  with ``name``, ``batch_size``, ``prepare(out_dir)`` and ``evaluate(cases, prepared) -> list[dict]``.  The
  runner does not care what a case computes.  Executors: local processes (default,
  ``concurrent.futures.ProcessPoolExecutor`` with a ``forkserver`` context, ``workers = os.cpu_count()``),
  or Dask distributed (``scheduler="tcp://HOST:PORT"``).  A worker that dies is replaced and its cases are
  rerun (up to ``max_attempts`` attempts per case).
* **Store** (:class:`Store`): SQLite in WAL mode with ``synchronous=FULL`` (every commit is fsync'd) in
  ``DIR/store.sqlite``; each finished task is committed at once; :meth:`Store.compact` writes
  ``DIR/runs.parquet`` atomically (temporary file, fsync, ``os.replace``).  ``DIR/campaign.json`` records the
  arguments, seed, versions and plan size; a resumed run skips finished case ids and refuses different
  arguments.

Evaluators provided here: :class:`FixedGainEvaluator` (RCHC: the gain of (51) is solved once per campaign,
cases run in batches through the Rust batched closed loop ``fjms.plant.simulate_fixed_gain``),
:class:`MovingHorizonEvaluator` (RCMHHC, one case per task through ``fjms.closed_loop.run``; warm-started
steps and no deadline by default, so rows are reproducible; ``CampaignConfig.warm_start``, ``.deadline``) and
:class:`LinearTestEvaluator` (a cheap deterministic linear closed loop for testing and benchmarking the
machinery itself).  Fault injection for tests (``FJMS_FAULT_INJECT``): see :mod:`fjms.campaign.faults`.

Campaigns over any discrete LFT system (``run(..., system=...)``; issue 16): each case is the linear closed
loop :func:`fjms.closed_loop.run_lft` of the system under RCHC or RCMHHC with δ constant or switching every j
samples, x(0) and the disturbance drawn from the case's stream (:mod:`fjms.campaign.lft_plan`), evaluated by
:class:`LFTEvaluator` (:mod:`fjms.campaign.lft_cases`); seeded, durable and resumable like the others.

Modules, low to high: ``lft_plan`` (an LFT campaign's system record and cases) · ``config`` (configuration
and plan) · ``metrics`` · ``case_scenario``, ``gain_record``, ``row_metrics`` (what the evaluators share) · ``evaluators`` · ``lft_cases`` · ``faults`` (and the worker-side task) · ``store`` · ``dask_runner``, ``processes`` (the runners) · ``runner`` (:func:`run`) ·
``search`` (:func:`worst_case`).  This ``__init__`` only re-exports; it defines nothing.
"""

from __future__ import annotations

from .config import (
    CONSTRAINT_MODES,
    CONTROLLERS,
    DELTA_DESIGNS,
    EXECUTION_COLUMNS,
    CampaignConfig,
    Case,
    plan,
)
from .evaluators import (
    FixedGainEvaluator,
    LinearTestEvaluator,
    MovingHorizonEvaluator,
    _base_scenario,
    _case_scenario,
    _moving_horizon_columns,
    _params,
    default_evaluator,
)
from .lft_cases import LFTEvaluator, lft_metrics
from .lft_plan import DEFAULT_LFT_STEPS, LFTCase, system_from_spec, system_spec
from .faults import FAULT_ACTIONS, FAULT_ENV, InjectedFault, _run_task, parse_faults
from .metrics import CONSTRAINTS, metrics_batch, metrics_from_trajectory
from .runner import CampaignResult, run
from .search import WorstCaseResult, worst_case
from .store import Store

__all__ = [
    "CONTROLLERS",
    "CONSTRAINT_MODES",
    "DELTA_DESIGNS",
    "EXECUTION_COLUMNS",
    "FAULT_ENV",
    "Case",
    "CampaignConfig",
    "CampaignResult",
    "FixedGainEvaluator",
    "InjectedFault",
    "LFTCase",
    "LFTEvaluator",
    "DEFAULT_LFT_STEPS",
    "LinearTestEvaluator",
    "MovingHorizonEvaluator",
    "Store",
    "WorstCaseResult",
    "default_evaluator",
    "lft_metrics",
    "metrics_batch",
    "metrics_from_trajectory",
    "parse_faults",
    "plan",
    "run",
    "system_from_spec",
    "system_spec",
    "worst_case",
]
