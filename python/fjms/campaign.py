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
:class:`MovingHorizonEvaluator` (RCMHHC, one case per task through ``fjms.closed_loop.run``) and
:class:`LinearTestEvaluator` (a cheap deterministic linear closed loop for testing and benchmarking the
machinery itself).

Fault injection (tests)
-----------------------
The environment variable ``FJMS_FAULT_INJECT`` (read by the driver, shipped to the workers with each task)
holds comma-separated ``ACTION:CASE_ID`` items:

``kill:i``
    the worker process evaluating case ``i`` kills itself (SIGKILL) on the case's first attempt;
``kill-always:i``
    the same on every attempt (the case is finally stored with a ``WorkerLost`` error);
``raise:i``
    case ``i`` raises :class:`InjectedFault` on its first attempt (the case is stored with the error text);
``driver-kill:i``
    the driver kills itself (SIGKILL) right after case ``i`` has been stored;
``driver-int:i``
    the driver raises ``KeyboardInterrupt`` (as Ctrl-C would) right after case ``i`` has been stored.

Attempts are counted in the store, so "first attempt" survives a driver restart.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import dataclasses
import functools
import json
import math
import multiprocessing
import os
import signal
import sqlite3
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ._io import atomic_write_bytes, atomic_write_text, fsync_dir, json_safe
from .errors import FjmsError, ParameterError, ScenarioError, ShapeError, SolverError, StateError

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
    "LinearTestEvaluator",
    "MovingHorizonEvaluator",
    "Store",
    "WorstCaseResult",
    "default_evaluator",
    "metrics_batch",
    "metrics_from_trajectory",
    "parse_faults",
    "plan",
    "run",
    "worst_case",
]

CONTROLLERS = ("rchc", "rcmhhc")
CONSTRAINT_MODES = ("paper", "consistent")
DELTA_DESIGNS = ("uniform", "vertices", "grid", "lhs")
FAULT_ENV = "FJMS_FAULT_INJECT"
FAULT_ACTIONS = ("kill", "kill-always", "raise", "driver-kill", "driver-int")

#: Columns that legitimately differ between runs of the same case (timing and execution bookkeeping);
#: every other column of a row is a function of (arguments, seed, case id) only.
EXECUTION_COLUMNS = ("wall_time", "solve_time_median", "solve_time_max", "attempts")

#: Constraint names in the order of z∞ (eq. 16).
CONSTRAINTS = ("u1", "u2", "q1", "q2")

_STORE_NAME = "store.sqlite"
_META_NAME = "campaign.json"
_RUNS_NAME = "runs.parquet"
_FORMAT = 1
# Case ids are spawn keys; the LHS permutation uses a separate entropy word so it never collides with them.
_LHS_WORD = 0x4C485331


class InjectedFault(RuntimeError):
    """The error raised by a ``raise:i`` item of ``FJMS_FAULT_INJECT`` (test-only)."""


# --------------------------------------------------------------------------------------------------
# configuration and plan
# --------------------------------------------------------------------------------------------------


def _finite(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(v):
        raise ParameterError(f"{name} must be a finite real number, got {value!r}")
    return v


def _limit_pair(name: str, value: Any) -> tuple[float, float]:
    """Two finite, positive constraint limits (u_max or q_max of eq. 16)."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ShapeError(f"{name} must be a pair of limits, got {value!r}") from None
    out = (_finite(f"{name}[0]", a), _finite(f"{name}[1]", b))
    if min(out) <= 0:
        raise ParameterError(f"{name} must be two limits > 0, got {value!r}")
    return out


def _integer(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class CampaignConfig:
    """The arguments that define a campaign (and must match when it is resumed).

    Parameters
    ----------
    n : int
        Plan size N (number of cases), 1 ≤ N < 2**31.
    seed : int
        Root seed S ≥ 0 of ``numpy.random.SeedSequence``.
    controller : {"rchc", "rcmhhc"}
        RCHC = fixed gain of (51); RCMHHC = moving-horizon controller of (59).
    constraint_mode : {"paper", "consistent"}
        Form of the constraint LMI (54) used by RCMHHC (see ``FACTS.md``); recorded for RCHC.
    scenario : dict or None
        ``closed_loop.Scenario.to_dict()`` of the base scenario; None = the paper's section 6.
    steps : int or None
        Number of samples (overrides the scenario's), ≥ 1.
    delta : {"uniform", "vertices", "grid", "lhs"}
        Design of δ over [−F, F]²: i.i.d. uniform, the four vertices in turn, a ⌈√N⌉×⌈√N⌉ grid filled row
        by row, or a Latin hypercube of size N.
    delta_scale : float
        F ≥ 0; F = 1 is the design set |δ_i| ≤ 1, the paper's +60 % is F = 3.  F·W_i < 1 is required,
        otherwise a stiffness k̄_i(1 + W_i δ_i) could be ≤ 0.
    disturbance_scale : float
        A ≥ 0; the amplitude of ω is (π/6)·a (scenario amplitude × a) with a ~ U[0, A].
    random_phase : bool
        Phase of the disturbance sinusoid ~ U[0, 2π) [rad] instead of the scenario's.
    x0_scale : float
        X ≥ 0; link angles ~ U[−0.01X, 0.01X] rad, link rates ~ U[−0.1X, 0.1X] rad/s added to the scenario's
        x0, motor angles and rates equal to the link ones (springs relaxed).
    W : (float, float)
        Normalised uncertainty weights W_k1, W_k2 of eq. (13), each in (0, 1).
    evaluator : str
        Name of the evaluator (what a case computes); part of the identity of a campaign.
    backend : str
        SDP backend of the RCMHHC per-step problem (a key of ``fjms.lmi.BACKENDS``, e.g. "cvxpy",
        "clarabel_direct" once ``fjms.fastsdp`` is imported); recorded, unused by RCHC.
    """

    n: int
    seed: int
    controller: str = "rchc"
    constraint_mode: str = "paper"
    scenario: Mapping[str, Any] | None = None
    steps: int | None = None
    delta: str = "uniform"
    delta_scale: float = 1.0
    disturbance_scale: float = 1.0
    random_phase: bool = False
    x0_scale: float = 0.0
    W: tuple[float, float] = (0.2, 0.2)
    evaluator: str = ""
    backend: str = "cvxpy"

    def __post_init__(self) -> None:
        n = _integer("n", self.n)
        if n <= 0 or n >= 2**31:
            raise ParameterError(f"n (number of cases) must satisfy 1 <= n < 2**31, got {n}")
        seed = _integer("seed", self.seed)
        if seed < 0:
            raise ParameterError(f"seed must be >= 0, got {seed}")
        if self.controller not in CONTROLLERS:
            raise ParameterError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.constraint_mode not in CONSTRAINT_MODES:
            raise ParameterError(
                f"constraint_mode must be one of {CONSTRAINT_MODES}, got {self.constraint_mode!r}"
            )
        if self.delta not in DELTA_DESIGNS:
            raise ParameterError(f"delta must be one of {DELTA_DESIGNS}, got {self.delta!r}")
        if self.steps is not None:
            steps = _integer("steps", self.steps)
            if steps < 1:
                raise ParameterError(f"steps must be >= 1, got {steps}")
            object.__setattr__(self, "steps", steps)
        F = _finite("delta_scale", self.delta_scale)
        if F < 0:
            raise ParameterError(f"delta_scale F must be >= 0, got {F}")
        A = _finite("disturbance_scale", self.disturbance_scale)
        if A < 0:
            raise ParameterError(f"disturbance_scale A must be >= 0, got {A}")
        X = _finite("x0_scale", self.x0_scale)
        if X < 0:
            raise ParameterError(f"x0_scale X must be >= 0, got {X}")
        try:
            W = tuple(_finite(f"W[{i}]", w) for i, w in enumerate(self.W))
        except TypeError:
            raise ParameterError(f"W must be a pair of floats, got {self.W!r}") from None
        if len(W) != 2 or not all(0.0 < w < 1.0 for w in W):
            raise ParameterError(f"W must be two weights in (0, 1), got {self.W!r}")
        for i, w in enumerate(W):
            if F * w >= 1.0:
                raise ParameterError(
                    f"delta_scale F={F} with W[{i}]={w} gives F*W = {F * w:.3g} >= 1: the stiffness "
                    f"k̄(1 + W δ) would reach <= 0; need F < {1.0 / w:.6g}"
                )
        if not isinstance(self.backend, str) or not self.backend:
            raise ParameterError(f"backend must be a non-empty string, got {self.backend!r}")
        if not isinstance(self.random_phase, (bool, np.bool_)):
            raise ParameterError(f"random_phase must be a bool, got {self.random_phase!r}")
        if self.scenario is not None and not isinstance(self.scenario, Mapping):
            raise ParameterError(f"scenario must be a dict (Scenario.to_dict()) or None, got {self.scenario!r}")
        object.__setattr__(self, "n", n)
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "delta_scale", F)
        object.__setattr__(self, "disturbance_scale", A)
        object.__setattr__(self, "x0_scale", X)
        object.__setattr__(self, "W", W)
        object.__setattr__(self, "random_phase", bool(self.random_phase))

    def to_dict(self) -> dict[str, Any]:
        """JSON-normalised arguments (tuples become lists), as written to ``campaign.json``."""
        d = dataclasses.asdict(self)
        d["scenario"] = None if self.scenario is None else dict(self.scenario)
        return json.loads(json.dumps(d))


@dataclass(frozen=True)
class Case:
    """One case of a plan.

    Attributes
    ----------
    case_id : int
        Index i in the plan (spawn key of its random stream).
    delta : (float, float)
        δ1, δ2; real stiffness k_j = k̄_j (1 + W_j δ_j), constant over the run (eq. 13).
    amplitude_scale : float
        a: the disturbance amplitude is (scenario amplitude) × a [rad/s for the link-rate channel].
    phase : float or None
        Disturbance phase [rad]; None = the scenario's own.
    x0_offset : tuple of 8 floats
        Added to the scenario's x0 (state order of eq. 10: q1, q̇1, q2, q̇2, θ1, θ̇1, θ2, θ̇2).
    """

    case_id: int
    delta: tuple[float, float]
    amplitude_scale: float
    phase: float | None
    x0_offset: tuple[float, ...]

    def columns(self, config: CampaignConfig) -> dict[str, Any]:
        """The identifying columns of this case's row."""
        x = self.x0_offset
        return {
            "case_id": self.case_id,
            "seed": config.seed,
            "delta1": float(self.delta[0]),
            "delta2": float(self.delta[1]),
            "delta_scale": config.delta_scale,
            "disturbance_scale": config.disturbance_scale,
            "amplitude_scale": float(self.amplitude_scale),
            "phase": float("nan") if self.phase is None else float(self.phase),
            "x0_scale": config.x0_scale,
            "x0_q1": float(x[0]),
            "x0_dq1": float(x[1]),
            "x0_q2": float(x[2]),
            "x0_dq2": float(x[3]),
            "controller": config.controller,
            "constraint_mode": config.constraint_mode,
        }


def _case_rng(seed: int, case_id: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(case_id,)))


def plan(config: CampaignConfig, ids: Iterable[int] | None = None) -> list[Case]:
    """The cases of a campaign (all of them, or those with the given ids).

    Every case draws nine uniforms from its own stream ``SeedSequence(seed, spawn_key=(i,))`` in a fixed
    order (δ1, δ2, a, phase, q1, q̇1, q2, q̇2, spare) whatever the options, so that changing one option never
    shifts another draw.

    Parameters
    ----------
    config : CampaignConfig
    ids : iterable of int, optional
        Case ids in ``range(config.n)``; default all.

    Returns
    -------
    list of Case
    """
    if not isinstance(config, CampaignConfig):
        raise ParameterError(f"config must be a CampaignConfig, got {type(config).__name__}")
    n, F, X = config.n, config.delta_scale, config.x0_scale
    if ids is not None and (isinstance(ids, (str, bytes)) or not isinstance(ids, Iterable)):
        raise ParameterError(f"ids must be an iterable of integer case ids, got {ids!r}")
    id_list = list(range(n)) if ids is None else [_integer("case id", i) for i in ids]
    for i in id_list:
        if not 0 <= i < n:
            raise ParameterError(f"case id must be in [0, {n}), got {i}")
    if config.delta == "lhs":
        lhs_rng = np.random.default_rng(np.random.SeedSequence([config.seed, _LHS_WORD]))
        strata = np.stack([lhs_rng.permutation(n), lhs_rng.permutation(n)], axis=1)
    m = max(1, math.ceil(math.sqrt(n)))
    grid = np.linspace(-F, F, m) if m > 1 else np.zeros(1)
    vertices = ((-F, -F), (F, -F), (-F, F), (F, F))
    base_phase = None
    cases = []
    for i in id_list:
        u = _case_rng(config.seed, i).random(9)
        if config.delta == "uniform":
            d = (F * (2 * u[0] - 1), F * (2 * u[1] - 1))
        elif config.delta == "vertices":
            d = vertices[i % 4]
        elif config.delta == "grid":
            d = (float(grid[i % m]), float(grid[i // m]))
        else:  # lhs
            v = (strata[i] + u[:2]) / n
            d = (F * (2 * v[0] - 1), F * (2 * v[1] - 1))
        a = config.disturbance_scale * u[2]
        phase = 2 * math.pi * u[3] if config.random_phase else base_phase
        q1, dq1, q2, dq2 = 0.01 * X * (2 * u[4] - 1), 0.1 * X * (2 * u[5] - 1), 0.01 * X * (
            2 * u[6] - 1
        ), 0.1 * X * (2 * u[7] - 1)
        x0 = (q1, dq1, q2, dq2, q1, dq1, q2, dq2)
        cases.append(Case(i, (float(d[0]), float(d[1])), float(a), phase, tuple(float(v) for v in x0)))
    return cases


# --------------------------------------------------------------------------------------------------
# metrics
# --------------------------------------------------------------------------------------------------


def metrics_from_trajectory(
    x: np.ndarray,
    u: np.ndarray,
    diverged_at: int,
    *,
    u_max: Sequence[float],
    q_max: Sequence[float],
) -> dict[str, Any]:
    """Constraint metrics of one closed-loop run.

    Parameters
    ----------
    x : ndarray, shape (S+1, 8)
        States x(0..S) (NaN after a divergence).
    u : ndarray, shape (S, 2)
        Inputs u(0..S−1) [N·m].
    diverged_at : int
        First non-finite step, −1 = never.
    u_max, q_max : (float, float)
        Limits of eq. (16) / section 6 [N·m], [rad].

    Returns
    -------
    dict
        ``peak_u_norm_1/2`` = max_k |u_i(k)|/u_max,i, ``peak_q_norm_1/2`` = max_k |q_i(k)|/q_max (finite
        samples only), ``viol_steps_<c>`` = number of samples with |z∞,c| > 1, ``violation_steps`` = samples
        with any violation, ``worst_peak_norm`` = max of the four peaks, ``max_violation`` =
        max(0, worst_peak_norm − 1), ``diverged``, ``diverged_at``.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    if x.ndim != 2 or x.shape[1] != 8:
        raise ShapeError(f"x must have shape (S+1, 8), got {x.shape}")
    if u.ndim != 2 or u.shape[1] != 2 or u.shape[0] > x.shape[0]:
        raise ShapeError(f"u must have shape (S, 2) with S <= {x.shape[0]} (rows of x), got {u.shape}")
    diverged_at = _integer("diverged_at", diverged_at)
    u_max, q_max = _limit_pair("u_max", u_max), _limit_pair("q_max", q_max)
    zu = np.abs(u) / np.asarray(u_max, dtype=float)
    zq = np.abs(x[:, [0, 2]]) / np.asarray(q_max, dtype=float)
    diverged = bool(diverged_at >= 0) or not (np.isfinite(x).all() and np.isfinite(u).all())

    def peak(col: np.ndarray) -> float:
        col = col[np.isfinite(col)]
        return float(col.max()) if col.size else float("inf")

    out: dict[str, Any] = {
        "peak_u_norm_1": peak(zu[:, 0]),
        "peak_u_norm_2": peak(zu[:, 1]),
        "peak_q_norm_1": peak(zq[:, 0]),
        "peak_q_norm_2": peak(zq[:, 1]),
    }
    with np.errstate(invalid="ignore"):
        viol = {"u1": zu[:, 0] > 1, "u2": zu[:, 1] > 1, "q1": zq[:, 0] > 1, "q2": zq[:, 1] > 1}
    for c in CONSTRAINTS:
        out[f"viol_steps_{c}"] = int(np.count_nonzero(viol[c]))
    any_viol = np.zeros(max(len(zu), len(zq)), dtype=bool)
    for c in CONSTRAINTS:
        any_viol[: len(viol[c])] |= viol[c]
    out["violation_steps"] = int(np.count_nonzero(any_viol))
    worst = max(out["peak_u_norm_1"], out["peak_u_norm_2"], out["peak_q_norm_1"], out["peak_q_norm_2"])
    out["worst_peak_norm"] = worst
    out["max_violation"] = max(0.0, worst - 1.0)
    out["diverged"] = diverged
    out["diverged_at"] = int(diverged_at)
    return out


def metrics_batch(
    states: np.ndarray,
    inputs: np.ndarray,
    diverged_at: np.ndarray,
    *,
    u_max: Sequence[float],
    q_max: Sequence[float],
) -> list[dict[str, Any]]:
    """:func:`metrics_from_trajectory` for B runs at once (vectorised over the batch).

    Parameters
    ----------
    states : ndarray, shape (B, S+1, 8)
    inputs : ndarray, shape (B, S, 2)
    diverged_at : ndarray, shape (B,)
    u_max, q_max : (float, float)

    Returns
    -------
    list of B dicts, equal to ``metrics_from_trajectory`` of each run.
    """
    x = np.asarray(states, dtype=float)
    u = np.asarray(inputs, dtype=float)
    d = np.asarray(diverged_at)
    if x.ndim != 3 or x.shape[2] != 8:
        raise ShapeError(f"states must have shape (B, S+1, 8), got {x.shape}")
    B = x.shape[0]
    if u.ndim != 3 or u.shape[0] != B or u.shape[2] != 2 or u.shape[1] > x.shape[1]:
        raise ShapeError(f"inputs must have shape ({B}, S, 2) with S <= {x.shape[1]}, got {u.shape}")
    if d.shape != (B,) or (d.size and not np.issubdtype(d.dtype, np.integer)):
        raise ShapeError(f"diverged_at must be an integer array of shape ({B},), got {d.dtype} {d.shape}")
    d = d.astype(np.int64)
    u_max, q_max = _limit_pair("u_max", u_max), _limit_pair("q_max", q_max)
    zu = np.abs(u) / np.asarray(u_max, dtype=float)  # (B, S, 2)
    zq = np.abs(x[:, :, [0, 2]]) / np.asarray(q_max, dtype=float)  # (B, S+1, 2)
    with np.errstate(invalid="ignore"):
        pu = np.where(np.isfinite(zu), zu, -np.inf).max(axis=1)
        pq = np.where(np.isfinite(zq), zq, -np.inf).max(axis=1)
        vu, vq = zu > 1, zq > 1
    pu[pu == -np.inf] = np.inf  # no finite sample at all
    pq[pq == -np.inf] = np.inf
    cu, cq = vu.sum(axis=1), vq.sum(axis=1)
    any_v = vq.any(axis=2)
    any_v[:, : vu.shape[1]] |= vu.any(axis=2)
    n_any = any_v.sum(axis=1)
    finite = np.isfinite(x).all(axis=(1, 2)) & np.isfinite(u).all(axis=(1, 2))
    worst = np.maximum(pu.max(axis=1), pq.max(axis=1))
    out = []
    for b in range(x.shape[0]):
        out.append(
            {
                "peak_u_norm_1": float(pu[b, 0]),
                "peak_u_norm_2": float(pu[b, 1]),
                "peak_q_norm_1": float(pq[b, 0]),
                "peak_q_norm_2": float(pq[b, 1]),
                "viol_steps_u1": int(cu[b, 0]),
                "viol_steps_u2": int(cu[b, 1]),
                "viol_steps_q1": int(cq[b, 0]),
                "viol_steps_q2": int(cq[b, 1]),
                "violation_steps": int(n_any[b]),
                "worst_peak_norm": float(worst[b]),
                "max_violation": max(0.0, float(worst[b]) - 1.0),
                "diverged": bool(d[b] >= 0 or not finite[b]),
                "diverged_at": int(d[b]),
            }
        )
    return out


# --------------------------------------------------------------------------------------------------
# evaluators (what a case computes)
# --------------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _package_version() -> str:
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("fjms")
    except Exception:  # PackageNotFoundError or a broken metadata install
        return "unknown"


def _case_scenario(base: Any, case: Case, W: Sequence[float]) -> Any:
    """The closed_loop.Scenario of one case (constant stiffness k̄(1 + Wδ), scaled ω, phase, x0)."""
    f1 = 1.0 + W[0] * case.delta[0]
    f2 = 1.0 + W[1] * case.delta[1]
    x0 = tuple(float(a + b) for a, b in zip(base.x0, case.x0_offset))
    changes: dict[str, Any] = {
        "stiffness": ((0, f1, f2),),
        "w_amplitude": float(base.w_amplitude) * case.amplitude_scale,
        "x0": x0,
    }
    if case.phase is not None:
        changes["w_phase"] = float(case.phase)
    return base.replace(**changes)


def _load_gain(path: Path) -> dict[str, Any]:
    """The RCHC gain record of an earlier run of this campaign, re-checked (never applied unchecked)."""
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise StateError(f"{path} exists but cannot be read ({exc}); delete it to re-solve the gain") from None
    try:
        K = np.asarray(rec["K"], dtype=float)
        lam = float(rec["lam"])
        float(rec["solve_time"])
    except (KeyError, TypeError, ValueError):
        raise StateError(f"{path} is not an RCHC gain record (needs K, lam, solve_time); delete it") from None
    if K.shape != (2, 8) or not np.isfinite(K).all() or not math.isfinite(lam):
        raise StateError(f"{path} holds a non-finite or mis-shaped gain (K shape {K.shape}); delete it")
    return rec


def _base_scenario(config: CampaignConfig) -> Any:
    from . import closed_loop

    sc = closed_loop.Scenario() if config.scenario is None else closed_loop.Scenario.from_dict(dict(config.scenario))
    # the stiffness schedule is replaced by each case's constant k̄(1 + Wδ); nominal until then
    changes: dict[str, Any] = {"constraint_mode": config.constraint_mode, "stiffness": ((0, 1.0, 1.0),)}
    if config.steps is not None:
        S = config.steps
        changes["steps"] = S
        # a shorter run keeps the parts of the disturbance windows that fall inside it
        changes["w_windows"] = tuple((a, min(b, S - 1), s) for a, b, s in sc.w_windows if a < S)
    return sc.replace(**changes)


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
    params : fjms.Params or None
        Plant parameters (None = Table 2).
    batch_size : int
        Cases per task.
    threads : int or None
        Rayon threads per batch call (None = all cores).
    """

    config: CampaignConfig
    params: Any = None
    batch_size: int = 64
    threads: int | None = None
    name: str = "fixed_gain"

    def __post_init__(self) -> None:
        if self.params is not None and not isinstance(self.params, Mapping):
            self.params = self.params.as_dict()  # picklable

    def prepare(self, out_dir: str | os.PathLike[str] | None) -> dict[str, Any]:
        from . import closed_loop
        from .params import Params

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
            verification = getattr(res, "verification", None)
            rec = {
                "K": K.tolist(),
                "lam": float(res.lam),
                "N": np.asarray(res.N, dtype=float).tolist(),
                "status": str(res.status),
                "solver": str(res.solver),
                "iterations": int(res.iterations) if res.iterations is not None else None,
                "solve_time": float(res.solve_time),
                "verification": _jsonable(verification),
                "rho_f": float(base.rho_f),
            }
            if gain_path is not None:
                atomic_write_text(gain_path, json.dumps(rec, indent=2))
        return {"gain": rec, "params": params.as_dict(), "scenario": base}

    def evaluate(self, cases: Sequence[Case], prepared: Mapping[str, Any]) -> list[dict[str, Any]]:
        from . import plant

        params, base, rec = _params(prepared["params"]), prepared["scenario"], prepared["gain"]
        K = np.asarray(rec["K"], dtype=float)
        t0 = time.perf_counter()
        scenarios = [_case_scenario(base, c, self.config.W) for c in cases]
        x0 = np.array([s.x0 for s in scenarios], dtype=float)
        w_seq = np.stack([s.disturbance_sequence() for s in scenarios])
        k_seq = np.stack([s.stiffness_sequence(params) for s in scenarios])
        Bw = base.Bw(params)
        traj = plant.simulate_fixed_gain(
            K, x0, w_seq, k_seq, params=params, Bw=Bw, Ts=base.Ts, substeps=base.substeps, threads=self.threads
        )
        wall = (time.perf_counter() - t0) / max(1, len(cases))
        u_max, q_max = _limits(params, self.config.W, base)
        metrics = metrics_batch(traj.states, traj.inputs, traj.diverged_at, u_max=u_max, q_max=q_max)
        rows = []
        for b, c in enumerate(cases):
            row = c.columns(self.config)
            row.update(metrics[b])
            row.update(
                {
                    "lambda_min": rec["lam"],
                    "lambda_max": rec["lam"],
                    "sigma_steps": 0,
                    "fallback_steps": 0,
                    "solver_failures": 0,
                    "solve_time_median": rec["solve_time"],
                    "solve_time_max": rec["solve_time"],
                    "wall_time": wall,
                    "error": "",
                    "fjms_version": _package_version(),
                }
            )
            rows.append(row)
        return rows


@dataclass
class MovingHorizonEvaluator:
    """RCMHHC cases, one per task: ``fjms.closed_loop.run(controller, scenario)`` on the nonlinear plant.

    Per case: the case's Scenario (see :class:`Case`), a fresh controller from
    ``closed_loop.build_controller("rcmhhc", ...)``, and the closed loop of eq. (58)-(60).  The row records
    the constraint metrics plus min/max λ_k, the number of steps with σ > 0, with a fallback gain, and with a
    solver status other than ``optimal`` or an unverified answer (``solver_failures``), and the median and
    maximum solve time [s].
    """

    config: CampaignConfig
    params: Any = None
    batch_size: int = 1
    name: str = "moving_horizon"

    def __post_init__(self) -> None:
        if self.params is not None and not isinstance(self.params, Mapping):
            self.params = self.params.as_dict()  # picklable

    def prepare(self, out_dir: str | os.PathLike[str] | None) -> dict[str, Any]:
        from .params import Params

        params = Params(**self.params) if self.params is not None else Params()
        return {"params": params.as_dict(), "scenario": _base_scenario(self.config)}

    def evaluate(self, cases: Sequence[Case], prepared: Mapping[str, Any]) -> list[dict[str, Any]]:
        from . import closed_loop

        params, base = _params(prepared["params"]), prepared["scenario"]
        _check_backend(self.config.backend)  # registers the fast backends in this worker process
        u_max, q_max = _limits(params, self.config.W, base)
        rows = []
        for c in cases:
            t0 = time.perf_counter()
            sc = _case_scenario(base, c, self.config.W)
            ctrl = closed_loop.build_controller(
                "rcmhhc", sc, params=params, W=self.config.W, backend=self.config.backend
            )
            res = closed_loop.run(ctrl, sc, params=params, W=self.config.W)
            row = c.columns(self.config)
            row.update(metrics_from_trajectory(res.x, res.u, int(res.diverged_at), u_max=u_max, q_max=q_max))
            row.update(_moving_horizon_columns(res))
            row["wall_time"] = time.perf_counter() - t0
            row["error"] = ""
            row["fjms_version"] = _package_version()
            rows.append(row)
        return rows


def _moving_horizon_columns(res: Any) -> dict[str, Any]:
    # only the samples that were run: after a divergence the rest hold status "not_run" and NaN, which is
    # neither a solver failure nor a solve time (as in ClosedLoopResult.summary)
    n = int(getattr(res, "steps_run", len(res.status)))
    lam = np.asarray(res.lam, dtype=float)[:n]
    sigma = np.asarray(res.sigma, dtype=float)[:n]
    st = np.asarray(res.solve_time, dtype=float)[:n]
    st = st[np.isfinite(st)]
    verified = np.asarray(res.verified, dtype=bool)[:n]
    status_bad = np.array([str(s) != "optimal" for s in list(res.status)[:n]], dtype=bool)
    fin = lam[np.isfinite(lam)]
    return {
        "lambda_min": float(fin.min()) if fin.size else float("nan"),
        "lambda_max": float(fin.max()) if fin.size else float("nan"),
        "sigma_steps": int(np.count_nonzero(sigma > 0)),
        "fallback_steps": int(np.count_nonzero(np.asarray(res.fallback, dtype=bool)[:n])),
        "solver_failures": int(np.count_nonzero(status_bad | ~verified)),
        "solve_time_median": float(np.median(st)) if st.size else float("nan"),
        "solve_time_max": float(st.max()) if st.size else float("nan"),
    }


def _params(d: Mapping[str, float]) -> Any:
    """fjms.Params from its as_dict() (the Rust-backed object does not pickle, so tasks carry the dict)."""
    from .params import Params

    return Params(**d)


def _limits(params: Any, W: Sequence[float], scenario: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """(u_max, q_max) from the LFT model (section 6: (100, 50) N·m, (0.15, 0.15) rad)."""
    from . import model

    m = model.lft_model(params, W=tuple(W), disturbance=scenario.disturbance)
    return tuple(float(v) for v in m.u_max), tuple(float(v) for v in m.q_max)  # type: ignore[return-value]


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
    steps : int
    batch_size : int
    delay : float
        Seconds to sleep per case (to make tasks overlap in tests); 0 by default.
    """

    config: CampaignConfig
    steps: int = 50
    batch_size: int = 4
    delay: float = 0.0
    name: str = "linear_test"

    def prepare(self, out_dir: str | os.PathLike[str] | None) -> dict[str, Any]:
        return {"u_max": (100.0, 50.0), "q_max": (0.15, 0.15)}

    def evaluate(self, cases: Sequence[Case], prepared: Mapping[str, Any]) -> list[dict[str, Any]]:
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
            row.update(
                {
                    "lambda_min": float("nan"),
                    "lambda_max": float("nan"),
                    "sigma_steps": 0,
                    "fallback_steps": 0,
                    "solver_failures": 0,
                    "solve_time_median": 0.0,
                    "solve_time_max": 0.0,
                    "wall_time": time.perf_counter() - t0,
                    "error": "",
                    "fjms_version": _package_version(),
                }
            )
            rows.append(row)
        return rows


def default_evaluator(config: CampaignConfig, *, params: Any = None, threads: int | None = None) -> Any:
    """The evaluator of ``config.controller``: RCHC → :class:`FixedGainEvaluator`, RCMHHC → moving horizon."""
    if config.controller == "rchc":
        return FixedGainEvaluator(config, params=params, threads=threads)
    return MovingHorizonEvaluator(config, params=params)


# --------------------------------------------------------------------------------------------------
# faults
# --------------------------------------------------------------------------------------------------


def parse_faults(spec: str | None) -> dict[str, frozenset[int]]:
    """Parse a ``FJMS_FAULT_INJECT`` value ("kill:3,raise:5,driver-kill:7") into {action: {case ids}}."""
    out: dict[str, set[int]] = {a: set() for a in FAULT_ACTIONS}
    if spec:
        for item in spec.split(","):
            item = item.strip()
            if not item:
                continue
            action, sep, idx = item.rpartition(":")
            if not sep or action not in FAULT_ACTIONS:
                raise ParameterError(
                    f"{FAULT_ENV} item {item!r} must be ACTION:CASE_ID with ACTION in {FAULT_ACTIONS}"
                )
            try:
                out[action].add(int(idx))
            except ValueError:
                raise ParameterError(f"{FAULT_ENV} item {item!r}: case id must be an integer") from None
    return {a: frozenset(v) for a, v in out.items()}


# --------------------------------------------------------------------------------------------------
# task (runs on a worker)
# --------------------------------------------------------------------------------------------------


def _error_row(case: Case, config: CampaignConfig, message: str) -> dict[str, Any]:
    row = case.columns(config)
    row["error"] = message
    row["fjms_version"] = _package_version()
    return row


def _run_task(
    evaluator: Any,
    prepared: Any,
    cases: Sequence[Case],
    attempts: Mapping[int, int],
    faults: Mapping[str, frozenset[int]],
) -> list[dict[str, Any]]:
    """Evaluate a task on a worker; a case that raises becomes a row with its error text."""
    config = evaluator.config
    for c in cases:
        if c.case_id in faults.get("kill-always", ()) or (
            c.case_id in faults.get("kill", ()) and attempts.get(c.case_id, 1) == 1
        ):
            os.kill(os.getpid(), signal.SIGKILL)
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for c in cases:
        if c.case_id in faults.get("raise", ()) and attempts.get(c.case_id, 1) == 1:
            rows[c.case_id] = _error_row(c, config, f"InjectedFault: {FAULT_ENV} raise:{c.case_id}")
        else:
            todo.append(c)
    if todo:
        try:
            got = evaluator.evaluate(todo, prepared)
        except Exception as err:
            if len(todo) == 1:
                got = [_error_row(todo[0], config, f"{type(err).__name__}: {err}")]
            else:  # find the culprit(s): evaluate one by one
                got = []
                for c in todo:
                    got.extend(_run_task(evaluator, prepared, [c], {}, {}))
        for r in got:
            rows[int(r["case_id"])] = r
    missing = [c.case_id for c in cases if c.case_id not in rows]
    if missing:
        raise StateError(f"evaluator {type(evaluator).__name__} returned no row for case ids {missing}")
    for c in cases:
        rows[c.case_id]["attempts"] = int(attempts.get(c.case_id, 1))
    return [rows[c.case_id] for c in cases]


# --------------------------------------------------------------------------------------------------
# store
# --------------------------------------------------------------------------------------------------


def _nanmax_or_nan(a: Any) -> float:
    """max over the finite entries of ``a``; NaN (no RuntimeWarning) if there is none."""
    a = np.asarray(a, dtype=float)
    fin = a[np.isfinite(a)]
    return float(fin.max()) if fin.size else float("nan")


def _jsonable(obj: Any) -> Any:
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.generic,)):
        return obj.item()
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    return repr(obj)


class Store:
    """Durable per-case results of one campaign directory.

    ``DIR/store.sqlite`` (WAL journal, ``synchronous=FULL``: each commit is on disk when it returns) holds
    table ``cases(case_id PRIMARY KEY, row JSON)`` — a case id is stored at most once, so a rerun never
    duplicates a row — and ``attempts(case_id, n)``, the number of times a case was handed to a worker.
    Only the driver writes; workers return rows.
    """

    def __init__(self, out_dir: str | os.PathLike[str]):
        if not isinstance(out_dir, (str, os.PathLike)):
            raise ParameterError(f"out_dir must be a path, got {type(out_dir).__name__}")
        self.dir = Path(out_dir)
        if not self.dir.is_dir():
            raise ParameterError(f"out_dir {str(self.dir)!r} is not an existing directory")
        self.path = self.dir / _STORE_NAME
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        except sqlite3.Error as exc:
            raise ParameterError(f"cannot open the campaign store {str(self.path)!r}: {exc}") from None
        try:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute("CREATE TABLE IF NOT EXISTS cases (case_id INTEGER PRIMARY KEY, row TEXT NOT NULL)")
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS attempts (case_id INTEGER PRIMARY KEY, n INTEGER NOT NULL)"
            )
        except sqlite3.Error as exc:
            self._db.close()
            raise ParameterError(
                f"{str(self.path)!r} is not a usable campaign store ({exc}); use another --out directory"
            ) from None

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _select(self, sql: str) -> list[tuple[Any, ...]]:
        try:
            return self._db.execute(sql).fetchall()
        except sqlite3.Error as exc:
            raise StateError(f"campaign store {str(self.path)!r} cannot be read ({exc})") from None

    def finished_ids(self) -> set[int]:
        return {r[0] for r in self._select("SELECT case_id FROM cases")}

    def attempts(self, ids: Iterable[int]) -> dict[int, int]:
        ids = list(ids)
        out = {i: 0 for i in ids}
        for cid, n in self._select("SELECT case_id, n FROM attempts"):
            if cid in out:
                out[cid] = n
        return out

    def begin_attempt(self, ids: Sequence[int]) -> dict[int, int]:
        """Count one more attempt for each id (durably) and return the new counts."""
        with self._transaction():
            for i in ids:
                self._db.execute(
                    "INSERT INTO attempts(case_id, n) VALUES (?, 1) ON CONFLICT(case_id) DO UPDATE SET n = n + 1",
                    (int(i),),
                )
        return self.attempts(ids)

    def refund_attempt(self, ids: Sequence[int]) -> None:
        """Undo :meth:`begin_attempt` for ids that never reached a worker."""
        with self._transaction():
            for i in ids:
                self._db.execute("UPDATE attempts SET n = n - 1 WHERE case_id = ? AND n > 0", (int(i),))

    def put(self, rows: Sequence[Mapping[str, Any]]) -> int:
        """Store finished rows in one durable transaction; ids already stored are ignored. Returns #new."""
        items = []
        for j, r in enumerate(rows):  # validate all before writing any
            if not isinstance(r, Mapping) or "case_id" not in r:
                raise ParameterError(f"rows[{j}] must be a mapping with a 'case_id' key, got {r!r:.80}")
            cid = _integer(f"rows[{j}]['case_id']", r["case_id"])
            items.append((cid, json.dumps(_jsonable(dict(r)), allow_nan=True)))
        new = 0
        with self._transaction():
            for cid, text in items:
                cur = self._db.execute("INSERT OR IGNORE INTO cases(case_id, row) VALUES (?, ?)", (cid, text))
                new += cur.rowcount
        return new

    def rows(self) -> list[dict[str, Any]]:
        return [json.loads(t) for (t,) in self._select("SELECT row FROM cases ORDER BY case_id")]

    def _transaction(self) -> Any:
        db = self._db

        path = self.path

        class _Tx:
            def __enter__(self_inner) -> None:
                try:
                    db.execute("BEGIN IMMEDIATE")
                except sqlite3.Error as exc:
                    raise StateError(f"campaign store {str(path)!r} cannot start a write ({exc})") from None

            def __exit__(self_inner, et: Any, ev: Any, tb: Any) -> bool:
                if et is None:
                    try:
                        db.execute("COMMIT")
                        return False
                    except sqlite3.Error as exc:
                        et, ev = type(exc), exc
                try:
                    db.execute("ROLLBACK")
                except sqlite3.Error:
                    pass
                if issubclass(et, sqlite3.Error):  # disk full, I/O error, locked: nothing of it was committed
                    raise StateError(f"campaign store {str(path)!r} write failed, nothing committed ({ev})") from None
                return False

        return _Tx()

    def frame(self) -> Any:
        """All stored rows as a pandas DataFrame sorted by case_id (columns in first-seen order)."""
        import pandas as pd

        rows = self.rows()
        cols: list[str] = []
        for r in rows:
            for k in r:
                if k not in cols:
                    cols.append(k)
        df = pd.DataFrame(rows, columns=cols)
        if "error" in df:
            df["error"] = df["error"].fillna("").astype(str)
        return df

    def compact(self) -> Path:
        """Write ``DIR/runs.parquet`` atomically (temp file + fsync + os.replace) from the stored rows."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        df = self.frame()
        table = pa.Table.from_pandas(df, preserve_index=False)
        target = self.dir / _RUNS_NAME
        for stale in self.dir.glob(f".{_RUNS_NAME}.*.tmp"):  # left by a driver killed while compacting
            try:
                stale.unlink()
            except OSError:
                pass
        fd, tmp = tempfile.mkstemp(prefix=f".{_RUNS_NAME}.", suffix=".tmp", dir=self.dir)
        os.close(fd)
        try:
            pq.write_table(table, tmp)
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, target)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
        fsync_dir(self.dir)
        return target


# --------------------------------------------------------------------------------------------------
# runner
# --------------------------------------------------------------------------------------------------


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


def _prepare_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe.", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ParameterError(f"out directory {str(out)!r} is not writable: {exc}") from None


def _check_meta(out: Path, config: CampaignConfig) -> None:
    meta_path = out / _META_NAME
    args = config.to_dict()
    if meta_path.exists():
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, ValueError) as exc:
            raise ParameterError(f"{meta_path} exists but cannot be read ({exc}); refusing to resume") from None
        old = meta.get("arguments", {})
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
        "versions": _versions(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "fault_env": FAULT_ENV,
    }
    atomic_write_text(meta_path, json.dumps(meta, indent=2))


def _connect_dask(scheduler: str, timeout: float) -> Any:
    if not isinstance(scheduler, str) or not scheduler.startswith(("tcp://", "tls://", "inproc://", "ws://")):
        raise ParameterError(f"scheduler must be an address like tcp://HOST:PORT, got {scheduler!r}")
    try:
        import dask
        from distributed import Client
    except ImportError:
        raise ParameterError("scheduler given but dask.distributed is not installed (pip install fjms[dask])") from None
    try:
        with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout}s"}):
            return Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ParameterError(
            f"scheduler {scheduler} unreachable within {timeout:g} s ({type(exc).__name__}: {exc}); no case was run"
        ) from None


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
    backend: str = "cvxpy",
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
    n, seed, controller, constraint_mode, steps, delta, delta_scale, disturbance_scale, random_phase, x0_scale, W
        See :class:`CampaignConfig`.
    scenario : closed_loop.Scenario, dict, path to a TOML file, or None
        Base scenario (None = the paper's section 6).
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
        evaluator=name or ("fixed_gain" if controller == "rchc" else "moving_horizon"),
        backend=backend,
    )
    if config.controller == "rcmhhc" and evaluator is None:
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
    if evaluator is None:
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
            n_run = 0
            if todo:
                prepared = evaluator.prepare(out_path)
                cases = {c.case_id: c for c in plan(config, todo)}
                bs = batch_size or max(1, min(int(evaluator.batch_size), math.ceil(len(todo) / (4 * workers))))
                try:
                    n_run = _execute(
                        store, evaluator, prepared, cases, bs, workers, client, faults, max_attempts,
                        progress, len(done_before), config.n,
                    )
                except KeyboardInterrupt:
                    store.compact()  # every finished case is already durable in the store
                    raise
            store.compact()
            n_err = sum(1 for r in store.rows() if r.get("error"))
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


def _check_path(name: str, value: Any) -> None:
    if not isinstance(value, (str, os.PathLike)) or str(value) == "":
        raise ParameterError(f"{name} must be a non-empty directory path, got {value!r}")


def _check_progress(progress: Any) -> None:
    if progress is not None and not callable(progress):
        raise ParameterError(f"progress must be a callable(done, total) or None, got {type(progress).__name__}")


def _check_params(params: Any) -> None:
    if params is not None and not isinstance(params, Mapping) and not callable(getattr(params, "as_dict", None)):
        raise ParameterError(f"params must be a fjms.Params, its as_dict() or None, got {type(params).__name__}")


def _check_backend(backend: str) -> None:
    from . import lmi

    try:  # the fast backends register themselves on import
        from . import fastsdp  # noqa: F401
    except ImportError:
        pass
    if not isinstance(backend, str) or backend not in lmi.BACKENDS:
        raise ParameterError(f"backend must be one of {sorted(lmi.BACKENDS)}, got {backend!r}")


def _scenario_dict(scenario: Any) -> dict[str, Any] | None:
    if scenario is None:
        return None
    if isinstance(scenario, Mapping):
        d = dict(scenario)
    elif isinstance(scenario, (str, os.PathLike)):
        from . import closed_loop

        d = closed_loop.Scenario.from_toml(scenario).to_dict()
    elif hasattr(scenario, "to_dict"):
        d = scenario.to_dict()
    else:
        d = None
    if d is not None:
        try:
            return json.loads(json.dumps(_jsonable(d), allow_nan=False))
        except ValueError as exc:  # NaN/inf in a value
            raise ScenarioError(f"scenario values must be finite JSON values: {exc}") from None
    raise ScenarioError(f"scenario must be a Scenario, a dict, a TOML path or None, got {type(scenario).__name__}")


def _chunks(ids: Sequence[int], size: int) -> list[list[int]]:
    return [list(ids[k : k + size]) for k in range(0, len(ids), size)]


def _proc_identity(pid: int) -> tuple[str, str] | None:
    """(state, start time) of a process from /proc, None if it is gone; ("?", "") without /proc."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read().decode("ascii", "replace")
    except FileNotFoundError:
        if not os.path.isdir("/proc/self"):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return None
            except PermissionError:
                pass
            return ("?", "")
        return None
    except OSError:
        return ("?", "")
    fields = stat[stat.rindex(")") + 2 :].split()
    return (fields[0], fields[19])  # state, starttime (fields 3 and 22 of proc(5))


def _orphan_watchdog(driver: int, start: str) -> None:
    while True:
        time.sleep(0.5)
        ident = _proc_identity(driver)
        if ident is None or ident[0] in ("Z", "X") or (start and ident[1] != start):
            os._exit(1)


def _worker_init(driver: int, start: str) -> None:
    """Worker initializer: exit when the driver process is gone (dead, zombie, or its pid reused).

    A killed driver cannot shut its pool down, and a forkserver pool worker keeps the forkserver alive and
    holds both ends of its task queue, so without this it would wait for work forever.
    """
    import threading

    # Ctrl-C is the driver's business: it stores what is finished and stops the workers itself
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_orphan_watchdog, args=(driver, start), daemon=True, name="fjms-orphan-watchdog").start()


def _new_pool(workers: int) -> cf.ProcessPoolExecutor:
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn")
    ident = _proc_identity(os.getpid())
    return cf.ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_worker_init,
        initargs=(os.getpid(), ident[1] if ident else ""),
    )


def _execute(
    store: Store,
    evaluator: Any,
    prepared: Any,
    cases: dict[int, Case],
    bs: int,
    workers: int,
    client: Any,
    faults: Mapping[str, frozenset[int]],
    max_attempts: int,
    progress: Callable[[int, int], None] | None,
    done0: int,
    total: int,
) -> int:
    """Submit tasks, store results as they finish, replace dead workers; returns #cases stored."""
    config = evaluator.config
    pending = _chunks(sorted(cases), bs)
    done = done0
    n_new = 0

    def on_rows(rows: list[dict[str, Any]]) -> None:
        nonlocal done, n_new
        k = store.put(rows)
        n_new += k
        done += k
        if progress is not None:
            progress(done, total)
        for r in rows:
            cid = int(r["case_id"])
            if cid in faults["driver-kill"]:
                os.kill(os.getpid(), signal.SIGKILL)
            if cid in faults["driver-int"]:
                raise KeyboardInterrupt(f"{FAULT_ENV} driver-int:{cid}")

    def give_up(ids: list[int], why: str) -> list[int]:
        """Split ids into those still allowed another attempt and store the others as errors."""
        att = store.attempts(ids)
        retry = [i for i in ids if att[i] < max_attempts]
        dead = [i for i in ids if att[i] >= max_attempts]
        if dead:
            rows = []
            for i in dead:
                r = _error_row(cases[i], config, f"WorkerLost: {why} ({att[i]} attempts)")
                r["attempts"] = att[i]
                rows.append(r)
            on_rows(rows)
        return retry

    if client is not None:
        _execute_dask(client, store, evaluator, prepared, cases, pending, faults, on_rows, give_up)
        return n_new

    # A sliding window of 2·W tasks in flight.  A dead worker breaks the whole pool and every task in flight
    # fails with it, so the cases of those tasks become *suspects*: they are rerun one case at a time in a
    # single-worker pool, where a crash can only be the running case's own.  A case is given up (stored with
    # a WorkerLost error) once it has used max_attempts attempts and crashed alone; an innocent case is charged
    # at most one extra attempt per crash of another case.
    queue = collections.deque(pending)
    suspects: collections.deque[list[int]] = collections.deque()
    while queue or suspects:
        isolate = bool(suspects)
        source = suspects if isolate else queue
        window = 1 if isolate else 2 * workers
        pool = _new_pool(1 if isolate else workers)
        inflight: dict[cf.Future[Any], list[int]] = {}
        broken: list[list[int]] = []
        dead = False

        def submit_next() -> None:
            nonlocal dead
            ids = source.popleft()
            att = store.begin_attempt(ids)
            try:
                inflight[pool.submit(_run_task, evaluator, prepared, [cases[i] for i in ids], att, faults)] = ids
            except cf.process.BrokenProcessPool:  # broke before its failed futures were reported
                store.refund_attempt(ids)  # never handed to a worker
                source.appendleft(ids)
                dead = True

        try:
            while not dead and source and len(inflight) < window:
                submit_next()
            while inflight:
                finished, _ = cf.wait(list(inflight), return_when=cf.FIRST_COMPLETED)
                for fut in finished:
                    ids = inflight.pop(fut)
                    try:
                        rows = fut.result()
                    except cf.process.BrokenProcessPool:
                        broken.append(ids)
                        continue
                    except Exception as exc:  # pickling or other transport failure: store the error per case
                        rows = [_error_row(cases[i], config, f"{type(exc).__name__}: {exc}") for i in ids]
                    on_rows(rows)
                while not (broken or dead) and source and len(inflight) < window:
                    submit_next()
        except BaseException:
            # interrupted (Ctrl-C, driver-int): abandon the running cases — they are not stored and will be
            # rerun on resume — rather than wait for them
            procs = getattr(pool, "_processes", None) or {}
            for proc in list(procs.values()):
                proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        for ids in broken:
            if isolate:  # a lone case crashed its worker: it is the culprit
                suspects.extendleft([[i] for i in give_up(ids, "worker process died")])
            else:
                suspects.extend([[i] for i in ids])
    return n_new


#: Dask exceptions that mean "the worker running it went away", not "the case failed".
_DASK_LOST = ("KilledWorker", "CommClosedError", "CancelledError", "FutureCancelledError", "WorkerLostError")


def _execute_dask(
    client: Any,
    store: Store,
    evaluator: Any,
    prepared: Any,
    cases: dict[int, Case],
    pending: list[list[int]],
    faults: Mapping[str, frozenset[int]],
    on_rows: Callable[[list[dict[str, Any]]], None],
    give_up: Callable[[list[int], str], list[int]],
) -> int:
    from distributed import as_completed

    config = evaluator.config
    n0 = len(store.finished_ids())
    # evaluator and prepared context travel inside each task (they are small): scattered data would be lost
    # with the worker holding it, taking every dependent task with it
    futs = {}
    try:
        while pending:
            for ids in pending:
                att = store.begin_attempt(ids)
                f = client.submit(_run_task, evaluator, prepared, [cases[i] for i in ids], att, faults, pure=False)
                futs[f] = ids
            pending = []
            for fut in as_completed(list(futs), loop=client.loop):
                ids = futs.pop(fut)
                try:
                    rows = fut.result()
                except Exception as exc:
                    if type(exc).__name__ in _DASK_LOST:
                        pending.extend([[i] for i in give_up(ids, f"dask worker lost: {exc}")])
                        continue
                    rows = [_error_row(cases[i], config, f"{type(exc).__name__}: {exc}") for i in ids]
                on_rows(rows)
    except BaseException:
        for f in futs:
            f.cancel()
        raise
    return len(store.finished_ids()) - n0


# --------------------------------------------------------------------------------------------------
# worst-case search
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WorstCaseResult:
    """Outcome of :func:`worst_case`.

    Attributes
    ----------
    delta : (float, float)
        Worst δ found.
    amplitude_scale, phase : float
        Worst disturbance amplitude factor a and phase [rad].
    worst_peak_norm : float
        max over constraints and samples of |z∞,i(k)| (constraint bound is 1).
    row : dict
        Full metrics row of the worst case.
    evaluations : list of dict
        Every evaluated point (δ1, δ2, a, phase, objective, stage), in order.
    guarantee : dict
        The LMI's guaranteed bounds beside it: the constraint bound (1, valid for |δ_i| ≤ 1 while
        x ∈ Ω(H, ρ)), the H∞ bound λ on ‖z2‖/‖ω‖ of the design, and what was achieved on the worst case
        (max ellipsoid ratio, L2 gain from ω to z2).
    files : list of Path
        Trajectory files written (``worst_case.csv`` of the closed loop, ``worst_case.json``).
    """

    delta: tuple[float, float]
    amplitude_scale: float
    phase: float
    worst_peak_norm: float
    row: dict[str, Any]
    evaluations: list[dict[str, Any]]
    guarantee: dict[str, Any]
    files: list[Path] = field(default_factory=list)


def worst_case(
    controller: str = "rchc",
    *,
    budget: int = 40,
    delta_scale: float = 1.0,
    amplitude_bounds: tuple[float, float] = (0.0, 1.0),
    search_phase: bool = True,
    constraint_mode: str = "paper",
    scenario: Any = None,
    steps: int | None = None,
    W: tuple[float, float] = (0.2, 0.2),
    backend: str = "cvxpy",
    params: Any = None,
    out: str | os.PathLike[str] | None = None,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> WorstCaseResult:
    """Search δ ∈ [−F, F]² (and amplitude a, phase) for the largest constraint violation.

    Vertices first (δ at the four corners, a = max, phase = scenario's), then scipy's bounded Nelder–Mead
    started from the worst vertex with the remaining evaluations, maximising ``worst_peak_norm`` =
    max_{i,k} |z∞,i(k)| on the nonlinear closed loop.  The worst point is finally rerun through
    ``closed_loop.run`` and its trajectory written to ``out`` (if given).

    Parameters
    ----------
    controller : {"rchc", "rcmhhc"}
    budget : int
        Maximum number of closed-loop evaluations, ≥ 4 (the vertices).
    delta_scale : float
        F, bound of |δ_i|; F·W_i < 1.
    amplitude_bounds : (float, float)
        Bounds of a (amplitude = scenario amplitude × a), 0 ≤ lo ≤ hi.
    search_phase : bool
        Also search the disturbance phase in [0, 2π).
    out : path, optional
        Directory for ``worst_case.json`` and ``worst_case.csv``.

    Returns
    -------
    WorstCaseResult
    """
    from scipy.optimize import minimize

    budget = _integer("budget", budget)
    if budget < 4:
        raise ParameterError(f"budget must be >= 4 (the vertices come first), got {budget}")
    try:
        lo_in, hi_in = amplitude_bounds
    except (TypeError, ValueError):
        raise ParameterError(f"amplitude_bounds must be a pair (lo, hi), got {amplitude_bounds!r}") from None
    lo, hi = _finite("amplitude_bounds[0]", lo_in), _finite("amplitude_bounds[1]", hi_in)
    if not isinstance(search_phase, (bool, np.bool_)):
        raise ParameterError(f"search_phase must be a bool, got {search_phase!r}")
    if out is not None:
        _check_path("out", out)
    _check_progress(progress)
    _check_params(params)
    if not 0 <= lo <= hi:
        raise ParameterError(f"amplitude_bounds must satisfy 0 <= lo <= hi, got {amplitude_bounds!r}")
    scen_dict = _scenario_dict(scenario)
    config = CampaignConfig(
        n=1, seed=seed, controller=controller, constraint_mode=constraint_mode, scenario=scen_dict, steps=steps,
        delta="vertices", delta_scale=delta_scale, disturbance_scale=hi, random_phase=search_phase, W=W,
        backend=backend,
    )
    if controller == "rcmhhc":
        _check_backend(backend)
    _base_scenario(config)  # refuse an invalid scenario before any solve
    F = config.delta_scale
    evaluator = default_evaluator(config, params=params)
    if out is not None:
        _prepare_dir(Path(out))
    prepared = evaluator.prepare(None if out is None else Path(out))
    base = prepared["scenario"]
    evaluations: list[dict[str, Any]] = []
    best: dict[str, Any] = {"obj": -math.inf}

    def evaluate(theta: np.ndarray, stage: str) -> float:
        d1, d2, a = float(theta[0]), float(theta[1]), float(theta[2])
        ph = float(theta[3]) % (2 * math.pi) if search_phase else None
        case = Case(len(evaluations), (d1, d2), a, ph, (0.0,) * 8)
        row = evaluator.evaluate([case], prepared)[0]
        obj = float(row["worst_peak_norm"])
        if not math.isfinite(obj):
            obj = 1e6  # divergence: worse than any finite peak
        evaluations.append({"delta1": d1, "delta2": d2, "amplitude_scale": a,
                            "phase": float(base.w_phase) if ph is None else ph, "objective": obj, "stage": stage})
        if obj > best["obj"]:
            best.update(obj=obj, theta=np.array(theta, dtype=float), row=row)
        if progress is not None:
            progress(len(evaluations), budget)
        return obj

    phase0 = float(base.w_phase)
    for v in ((-F, -F), (F, -F), (-F, F), (F, F)):
        evaluate(np.array([v[0], v[1], hi, phase0]), "vertex")
    remaining = budget - 4
    if remaining > 0:
        dim = 4 if search_phase else 3
        bounds = [(-F, F), (-F, F), (lo, hi), (0.0, 2 * math.pi)][:dim]
        x_start = best["theta"][:dim].copy()
        # start strictly inside the box so the simplex can move in every direction
        span = np.array([b[1] - b[0] for b in bounds])
        centre = np.array([(b[0] + b[1]) / 2 for b in bounds])
        x_start = centre + 0.9 * (x_start - centre)
        simplex = [x_start]
        for j in range(dim):
            p = x_start.copy()
            p[j] += 0.25 * span[j] * (1 if p[j] <= centre[j] else -1)
            simplex.append(p)

        def fun(z: np.ndarray) -> float:
            if len(evaluations) >= budget:
                return 0.0
            theta = np.append(z, phase0) if not search_phase else z
            return -evaluate(theta, "nelder-mead")

        if span.max() > 0:
            minimize(
                fun, x_start, method="Nelder-Mead", bounds=bounds,
                options={"maxfev": remaining, "initial_simplex": np.array(simplex), "xatol": 1e-3, "fatol": 1e-4},
            )
    theta = best["theta"]
    ph = float(theta[3]) % (2 * math.pi) if search_phase else phase0
    guarantee = _guarantee(controller, prepared, base, theta, ph, config, params, out)
    files = guarantee.pop("_files", [])
    result = WorstCaseResult(
        delta=(float(theta[0]), float(theta[1])),
        amplitude_scale=float(theta[2]),
        phase=ph,
        worst_peak_norm=float(best["obj"]),
        row=_jsonable(best["row"]),
        evaluations=evaluations,
        guarantee=guarantee,
        files=files,
    )
    if out is not None:
        p = Path(out) / "worst_case.json"
        record = json_safe(_jsonable({k: getattr(result, k) for k in
                                         ("delta", "amplitude_scale", "phase", "worst_peak_norm", "row",
                                          "guarantee", "evaluations")}))
        atomic_write_text(p, json.dumps(record, indent=2, allow_nan=False))
        result.files.append(p)
    return result


def _guarantee(
    controller: str, prepared: Any, base: Any, theta: np.ndarray, phase: float, config: CampaignConfig,
    params: Any, out: Any,
) -> dict[str, Any]:
    """Rerun the worst point through closed_loop.run; LMI bounds beside what was achieved."""
    from . import closed_loop

    params = _params(prepared["params"])
    case = Case(0, (float(theta[0]), float(theta[1])), float(theta[2]), phase, (0.0,) * 8)
    sc = _case_scenario(base, case, config.W)
    ctrl = closed_loop.build_controller(controller, sc, params=params, W=config.W,
                                        **({"backend": config.backend} if controller == "rcmhhc" else {}))
    res = closed_loop.run(ctrl, sc, params=params, W=config.W)
    w = sc.disturbance_sequence()
    z2 = np.asarray(res.z2, dtype=float)
    wn = float(np.sum(w**2))
    fin = np.isfinite(z2).all(axis=1)
    g: dict[str, Any] = {
        "constraint_bound": 1.0,
        "constraint_bound_valid_for": "|delta_i| <= 1 and x(k) in the ellipsoid x^T H x <= rho (eq. 43-50)",
        "delta_inside_design_set": bool(abs(theta[0]) <= 1 and abs(theta[1]) <= 1),
        "lmi_lambda_max": _nanmax_or_nan(res.lam),
        "achieved_l2_gain_w_to_z2": float(math.sqrt(np.sum(z2[fin] ** 2) / wn)) if wn > 0 else float("nan"),
        "ellipsoid_max": _nanmax_or_nan(res.ellipsoid),
        # the constraint guarantee of (43)-(50) needs x(k)ᵀH x(k) ≤ ρ at every sample (ellipsoid ≤ 1)
        "ellipsoid_premise_holds": bool(_nanmax_or_nan(res.ellipsoid) <= 1.0),
        # samples whose ratio is not known (not run after a divergence, or not recorded): not checked above
        "ellipsoid_nonfinite_steps": int(np.count_nonzero(~np.isfinite(np.asarray(res.ellipsoid, dtype=float)))),
        "closed_loop_diverged_at": int(res.diverged_at),
    }
    if controller == "rchc":
        g["rchc_gain"] = {k: prepared["gain"][k] for k in ("lam", "status", "solver", "iterations", "solve_time")}
    files: list[Path] = []
    if out is not None:
        p = Path(out) / "worst_case.csv"
        df = res.to_frame(controller)
        data = df.to_csv(index=False).encode("utf-8")
        atomic_write_bytes(p, data)
        files.append(p)
    g["_files"] = files
    return g
