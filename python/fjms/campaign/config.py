"""Campaign configuration and plan: :class:`CampaignConfig`, :class:`Case`, :func:`plan` (SeedSequence draws).

Owns the arguments that define a campaign (and must match on resume), the per-case random streams
``numpy.random.SeedSequence(seed, spawn_key=(i,))`` and the argument checks shared by the runner and the
worst-case search.  Must not import the other ``fjms.campaign`` modules (it is their base) but
:mod:`fjms.campaign.lft_plan` (the cases of a campaign over an LFT system, which imports none of them), nor the
plant, the LMI layer or the controllers at module level (``closed_loop`` only lazily, to read a TOML scenario).

A campaign is over the manipulator (``system`` None, the default: every argument as before, ``campaign.json``
unchanged) or over a discrete LFT system (``system`` = its :func:`fjms.campaign.lft_plan.system_spec`): then
the cases are :class:`fjms.campaign.lft_plan.LFTCase` and the arguments ``delta_switch``, ``rho_f``, ``chi1``,
``chi2`` apply (and are recorded); ``scenario`` does not.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .._io import jsonable
from .._validate import flag, nonneg_scalar, optional_seconds
from ..errors import ParameterError, ScenarioError, ShapeError
from .lft_plan import DEFAULT_LFT_STEPS, LFT_DELTA_DESIGNS, LFTCase, draw_lft_case, system_from_spec

#: Bound (exclusive) of ``CampaignConfig.deadline_margin`` = fjms.controllers.deadline.DEADLINE_MARGIN_MAX.
DEADLINE_MARGIN_MAX = 1e-3


CONTROLLERS = ("rchc", "rcmhhc")

CONSTRAINT_MODES = ("paper", "consistent")

DELTA_DESIGNS = ("uniform", "vertices", "grid", "lhs")

#: Columns that legitimately differ between runs of the same case (timing and execution bookkeeping);
#: every other column of a row is a function of (arguments, seed, case id) only.
EXECUTION_COLUMNS = ("wall_time", "solve_time_median", "solve_time_max", "solve_time_total", "attempts")

# Case ids are spawn keys; the LHS permutation uses a separate entropy word so it never collides with them.
_LHS_WORD = 0x4C485331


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
        Form of the constraint LMI (54) used by RCMHHC (see docs/paper_errata.md, "The paper's (54) versus the consistent mode"); recorded for RCHC.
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
        SDP backend of the RCMHHC per-step problem (a key of ``fjms.lmi.BACKENDS``: "ipm", the
        default and ``fjms.lmi.DEFAULT_BACKEND``, "cvxpy" or "clarabel_direct"); recorded, unused by
        RCHC.
    warm_start : bool
        RCMHHC starts each step's solve from the previous step's point (``RCMHHC(warm_start=...)``;
        a backend without warm start runs cold and the rows say so in ``warm_steps``).  Default True;
        False = every step solved cold.  Recorded, unused by RCHC.
    deadline : float or None
        RCMHHC per-step wall-time budget [s] (``RCMHHC(deadline=...)``), finite and > 0; None (the
        default) runs every step to the solver's tolerances.  **With a deadline the rows depend on the
        machine's speed and load** (which steps are truncated, and so the trajectory), so they are no
        longer a function of (arguments, seed, case id) only; with None they are.  Recorded, unused by
        RCHC.
    deadline_margin : float
        With a deadline: how far (relative) RCMHHC's warm solves hold the cones inside their boundary
        (``RCMHHC(deadline_margin=...)``, default 3e-7 = :data:`fjms.controllers.deadline.DEADLINE_MARGIN`),
        in [0, 1e-3).  Recorded only with a deadline (without one it is not used).
    feasible_start : bool
        With a deadline: RCMHHC's warm solves start primal feasible (``RCMHHC(feasible_start=...)``,
        default True), so that a solve cut short is a feasible point.  Recorded only with a deadline; a
        stored campaign with a deadline from before it existed resumes with False, as it was run.
    system : dict or None
        None (default): a campaign over the manipulator.  Else the record
        :func:`fjms.campaign.lft_plan.system_spec` of a discrete LFT system: the cases are
        :class:`fjms.campaign.lft_plan.LFTCase`, ``delta`` must be one of ``LFT_DELTA_DESIGNS``, F ≤ 1,
        ``scenario`` must be None and ``steps`` defaults to ``DEFAULT_LFT_STEPS``.
    delta_switch : int
        LFT campaigns only: 0 (default) = δ constant over the run; j ≥ 1 = δ redrawn every j samples.
    rho_f : float or None
        LFT campaigns only: ellipsoid level ρ_f > 0 of Ω(H, ρ_f); None = 10.
    chi1 : float or None
        LFT campaigns only: weight χ1 ≥ 0 of ρ_k in the RCMHHC objective (59); None = 0.1.
    chi2 : float or None
        LFT campaigns only: weight χ2 ≥ 0 of λ_k² in the RCMHHC objective (59); None = 1.  χ1 and χ2
        must not both be 0.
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
    # = fjms.lmi.DEFAULT_BACKEND, spelled out so that this module does not import the LMI layer
    # (tests/test_ipm_backend.py checks the two agree)
    backend: str = "ipm"
    warm_start: bool = True
    deadline: float | None = None
    # = fjms.controllers.deadline.DEADLINE_MARGIN (its bound: DEADLINE_MARGIN_MAX of this module), spelled
    # out so that this module does not import the controllers (tests/test_campaign_mh.py checks they agree)
    deadline_margin: float = 3e-7
    feasible_start: bool = True
    system: Mapping[str, Any] | None = None
    delta_switch: int = 0
    rho_f: float | None = None
    chi1: float | None = None
    chi2: float | None = None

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
        self._check_lft()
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
        if not isinstance(self.warm_start, (bool, np.bool_)):
            raise ParameterError(f"warm_start must be a bool, got {self.warm_start!r}")
        deadline = optional_seconds("deadline", self.deadline)
        deadline_margin = nonneg_scalar("deadline_margin", self.deadline_margin)
        if not deadline_margin < DEADLINE_MARGIN_MAX:
            raise ParameterError(f"deadline_margin must be < {DEADLINE_MARGIN_MAX:g}, got {self.deadline_margin!r}")
        feasible_start = flag("feasible_start", self.feasible_start)
        if self.scenario is not None and not isinstance(self.scenario, Mapping):
            raise ParameterError(f"scenario must be a dict (Scenario.to_dict()) or None, got {self.scenario!r}")
        object.__setattr__(self, "n", n)
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "delta_scale", F)
        object.__setattr__(self, "disturbance_scale", A)
        object.__setattr__(self, "x0_scale", X)
        object.__setattr__(self, "W", W)
        object.__setattr__(self, "random_phase", bool(self.random_phase))
        object.__setattr__(self, "warm_start", bool(self.warm_start))
        object.__setattr__(self, "deadline", deadline)
        object.__setattr__(self, "deadline_margin", deadline_margin)
        object.__setattr__(self, "feasible_start", feasible_start)

    def _check_lft(self) -> None:
        """The arguments of a campaign over an LFT system (or their absence for the manipulator's)."""
        lft_args = {"delta_switch": self.delta_switch, "rho_f": self.rho_f, "chi1": self.chi1, "chi2": self.chi2}
        if self.system is None:
            given = [k for k, v in lft_args.items() if (v is not None if k != "delta_switch" else
                                                        (isinstance(v, bool) or v != 0))]
            if given:
                raise ParameterError(f"{', '.join(given)} apply to a campaign over an LFT system (system=...); the "
                                     "manipulator's rho_f, chi1, chi2 are its scenario's and its delta is constant")
            return
        if not isinstance(self.system, Mapping):
            raise ParameterError(f"system must be None or the record fjms.campaign.lft_plan.system_spec(system), "
                                 f"got {type(self.system).__name__}")
        system_from_spec(self.system)  # checks every matrix (errors name it)
        if self.scenario is not None:
            raise ParameterError("scenario applies to the manipulator's campaigns only; with system=... give "
                                 "steps, delta_scale, x0_scale, disturbance_scale (and rho_f, chi1, chi2)")
        if self.delta not in LFT_DELTA_DESIGNS:
            raise ParameterError(f"delta must be one of {LFT_DELTA_DESIGNS} for a campaign over an LFT system, "
                                 f"got {self.delta!r}")
        F = _finite("delta_scale", self.delta_scale)
        if not 0 <= F <= 1:
            raise ParameterError(f"delta_scale F must be in [0, 1] for a campaign over an LFT system (|delta_i| <= 1 "
                                 f"is the uncertainty set the controllers are designed for), got {F}")
        j = _integer("delta_switch", self.delta_switch)
        if j < 0:
            raise ParameterError(f"delta_switch must be 0 (constant delta) or >= 1 samples, got {j}")
        defaults = {"rho_f": 10.0, "chi1": 0.1, "chi2": 1.0}
        for k, default in defaults.items():
            v = default if lft_args[k] is None else _finite(k, lft_args[k])
            if (k == "rho_f" and v <= 0) or v < 0:
                raise ParameterError(f"{k} must be {'> 0' if k == 'rho_f' else '>= 0'}, got {v}")
            object.__setattr__(self, k, v)
        if self.chi1 == 0 and self.chi2 == 0:
            raise ParameterError("chi1 and chi2 must not both be 0")
        object.__setattr__(self, "delta_switch", j)
        object.__setattr__(self, "system", json.loads(json.dumps(dict(self.system))))
        if self.steps is None:
            object.__setattr__(self, "steps", DEFAULT_LFT_STEPS)

    @property
    def is_lft(self) -> bool:
        """True for a campaign over an LFT system (``system`` given), False for the manipulator's."""
        return self.system is not None

    def to_dict(self) -> dict[str, Any]:
        """JSON-normalised arguments (tuples become lists), as written to ``campaign.json``.

        A manipulator campaign's dict has exactly the keys it had before LFT campaigns existed (``system``,
        ``delta_switch``, ``rho_f``, ``chi1``, ``chi2`` are left out), so older campaign directories resume.

        Returns
        -------
        dict
            Field name → JSON value (lists for tuples, plain dicts for ``scenario`` and ``system``).
        """
        d = dataclasses.asdict(self)
        d["scenario"] = None if self.scenario is None else dict(self.scenario)
        if self.deadline is None:
            del d["deadline_margin"]  # not used without a deadline: campaigns from before it resume
            del d["feasible_start"]
        if self.system is None:
            for k in ("system", "delta_switch", "rho_f", "chi1", "chi2"):
                del d[k]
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
        """The identifying columns of this case's row.

        Parameters
        ----------
        config : CampaignConfig
            The campaign this case belongs to (supplies seed, scales, controller, constraint mode).

        Returns
        -------
        dict
            Column name → value: ``case_id``, ``seed``, ``delta1``, ``delta2``, the scales, ``amplitude_scale``,
            ``phase`` (NaN for the scenario's own), ``x0_q1`` … ``x0_dq2``, ``controller``, ``constraint_mode``.
        """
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
        The campaign's arguments.
    ids : iterable of int, optional
        Case ids in ``range(config.n)``; default all.

    Returns
    -------
    list of Case
        One case per id, in the order of ``ids`` (:class:`fjms.campaign.lft_plan.LFTCase` for a campaign
        over an LFT system).
    """
    if not isinstance(config, CampaignConfig):
        raise ParameterError(f"config must be a CampaignConfig, got {type(config).__name__}")
    n = config.n
    if ids is not None and (isinstance(ids, (str, bytes)) or not isinstance(ids, Iterable)):
        raise ParameterError(f"ids must be an iterable of integer case ids, got {ids!r}")
    id_list = list(range(n)) if ids is None else [_integer("case id", i) for i in ids]
    for i in id_list:
        if not 0 <= i < n:
            raise ParameterError(f"case id must be in [0, {n}), got {i}")
    return _Planner(config).take(id_list)


class _Planner(Mapping[int, Case]):
    """The cases of a plan, drawn on demand and kept: ``take(ids)`` plans the ids not drawn yet.

    What all cases share (the LHS strata, the grid) is computed once, so planning a campaign chunk by
    chunk — as the runner does, submitting the first task before the last case is drawn — costs the same
    as planning it at once.  As a mapping it holds the ids ``ids`` (default ``range(config.n)``); ids are
    not checked here (:func:`plan` checks them).
    """

    def __init__(self, config: CampaignConfig, ids: Iterable[int] | None = None):
        n, F = config.n, config.delta_scale
        self.config = config
        self._ids = list(range(n)) if ids is None else list(ids)
        self._cases: dict[int, Case] = {}
        self._strata = None
        if config.delta == "lhs":
            lhs_rng = np.random.default_rng(np.random.SeedSequence([config.seed, _LHS_WORD]))
            self._strata = np.stack([lhs_rng.permutation(n), lhs_rng.permutation(n)], axis=1)
        self._m = max(1, math.ceil(math.sqrt(n)))
        self._grid = np.linspace(-F, F, self._m) if self._m > 1 else np.zeros(1)

    def __getitem__(self, case_id: int) -> Case:
        return self.take([case_id])[0]

    def __iter__(self) -> Any:
        return iter(self._ids)

    def __len__(self) -> int:
        return len(self._ids)

    def chunk(self, ids: Sequence[int]) -> "_Chunk":
        """The cases ``ids`` as a task carries them: drawn where they are first used (on the worker)."""
        return _Chunk(self.config, tuple(int(i) for i in ids))

    def take(self, ids: Iterable[int]) -> list[Case]:
        """The cases with these ids, in this order."""
        ids = list(ids)
        for i in ids:
            if i not in self._cases:
                self._cases[i] = self._draw(i)
        return [self._cases[i] for i in ids]

    def _draw(self, i: int) -> Case | LFTCase:
        config = self.config
        if config.system is not None:
            return draw_lft_case(config, i, _case_rng(config.seed, i))
        n, F, X = config.n, config.delta_scale, config.x0_scale
        m, grid = self._m, self._grid
        vertices = ((-F, -F), (F, -F), (-F, F), (F, F))
        base_phase = None
        u = _case_rng(config.seed, i).random(9)
        if config.delta == "uniform":
            d = (F * (2 * u[0] - 1), F * (2 * u[1] - 1))
        elif config.delta == "vertices":
            d = vertices[i % 4]
        elif config.delta == "grid":
            d = (float(grid[i % m]), float(grid[i // m]))
        else:  # lhs
            v = (self._strata[i] + u[:2]) / n
            d = (F * (2 * v[0] - 1), F * (2 * v[1] - 1))
        a = config.disturbance_scale * u[2]
        phase = 2 * math.pi * u[3] if config.random_phase else base_phase
        q1, dq1, q2, dq2 = 0.01 * X * (2 * u[4] - 1), 0.1 * X * (2 * u[5] - 1), 0.01 * X * (
            2 * u[6] - 1
        ), 0.1 * X * (2 * u[7] - 1)
        x0 = (q1, dq1, q2, dq2, q1, dq1, q2, dq2)
        return Case(i, (float(d[0]), float(d[1])), float(a), phase, tuple(float(v) for v in x0))


class _Chunk(Sequence[Case]):
    """A task's cases, pickled as (config, ids) and drawn on first access — so the workers, not the driver,
    pay for the SeedSequence draws.  Equal, case by case, to :func:`plan` of the same ids."""

    def __init__(self, config: CampaignConfig, ids: tuple[int, ...]):
        self.config, self.ids = config, ids
        self._cases: list[Case] | None = None

    def _all(self) -> list[Case]:
        if self._cases is None:
            self._cases = _Planner(self.config).take(self.ids)
        return self._cases

    def __getitem__(self, k: Any) -> Any:
        return self._all()[k]

    def __len__(self) -> int:
        return len(self.ids)

    def __iter__(self) -> Any:
        return iter(self._all())

    def __getstate__(self) -> dict[str, Any]:
        return {"config": self.config, "ids": self.ids, "_cases": None}


def _check_path(name: str, value: Any) -> None:
    if not isinstance(value, (str, os.PathLike)) or str(value) == "":
        raise ParameterError(f"{name} must be a non-empty directory path, got {value!r}")


def _check_progress(progress: Any) -> None:
    if progress is not None and not callable(progress):
        raise ParameterError(f"progress must be a callable(done, total) or None, got {type(progress).__name__}")


def _check_params(params: Any) -> None:
    if params is not None and not isinstance(params, Mapping) and not callable(getattr(params, "as_dict", None)):
        raise ParameterError(f"params must be a fjms.Params, its as_dict() or None, got {type(params).__name__}")


def _scenario_dict(scenario: Any) -> dict[str, Any] | None:
    if scenario is None:
        return None
    if isinstance(scenario, Mapping):
        d = dict(scenario)
    elif isinstance(scenario, (str, os.PathLike)):
        from .. import closed_loop

        d = closed_loop.Scenario.from_toml(scenario).to_dict()
    elif hasattr(scenario, "to_dict"):
        d = scenario.to_dict()
    else:
        d = None
    if d is not None:
        try:
            return json.loads(json.dumps(jsonable(d), allow_nan=False))
        except ValueError as exc:  # NaN/inf in a value
            raise ScenarioError(f"scenario values must be finite JSON values: {exc}") from None
    raise ScenarioError(f"scenario must be a Scenario, a dict, a TOML path or None, got {type(scenario).__name__}")
