"""The worst-case search :func:`worst_case`: vertices of δ, then bounded Nelder–Mead, rerun of the worst point.

Imports config, evaluators and the directory check of the store module of this package; must not import the
runners (it evaluates in the calling process and stores nothing in ``store.sqlite``).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._io import atomic_write_bytes, atomic_write_text, json_safe, jsonable
from ..errors import ParameterError
from .config import (
    CampaignConfig,
    Case,
    _check_params,
    _check_path,
    _check_progress,
    _finite,
    _integer,
    _scenario_dict,
)
from .evaluators import _base_scenario, _case_scenario, _check_backend, _params, default_evaluator
from .store import _prepare_dir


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
    backend: str = "ipm",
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
        RCHC = fixed gain of (51); RCMHHC = moving-horizon controller of (59).
    budget : int
        Maximum number of closed-loop evaluations, ≥ 4 (the vertices).
    delta_scale : float
        F, bound of |δ_i|; F·W_i < 1.
    amplitude_bounds : (float, float)
        Bounds of a (amplitude = scenario amplitude × a), 0 ≤ lo ≤ hi.
    search_phase : bool
        Also search the disturbance phase in [0, 2π).
    constraint_mode : {"paper", "consistent"}
        Form of the constraint LMI (54) (see :class:`CampaignConfig`).
    scenario : closed_loop.Scenario, dict, path to a TOML file, or None
        Base scenario (None = the paper's section 6).
    steps : int or None
        Number of samples, ≥ 1 (None: the scenario's).
    W : (float, float)
        Normalised uncertainty weights W_k1, W_k2 of eq. (13), each in (0, 1).
    backend : str
        SDP backend of the RCMHHC per-step problem (a key of ``fjms.lmi.BACKENDS``); unused by RCHC.
    params : fjms.Params, optional
        Plant parameters (Table 2 by default).
    out : path, optional
        Directory for ``worst_case.json`` and ``worst_case.csv``.
    seed : int
        Seed ≥ 0 recorded in the rows' ``seed`` column; the search itself draws nothing.
    progress : callable(done, total), optional
        Called after every closed-loop evaluation with the count so far and ``budget``.

    Returns
    -------
    WorstCaseResult
        Worst δ, amplitude factor and phase found, its peak norm and metrics row, every evaluation, the
        LMI guarantee beside it and the files written.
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
        row=jsonable(best["row"]),
        evaluations=evaluations,
        guarantee=guarantee,
        files=files,
    )
    if out is not None:
        p = Path(out) / "worst_case.json"
        record = json_safe(jsonable({k: getattr(result, k) for k in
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
    from .. import closed_loop

    params = _params(prepared["params"])
    case = Case(0, (float(theta[0]), float(theta[1])), float(theta[2]), phase, (0.0,) * 8)
    sc = _case_scenario(base, case, config.W)
    ctrl = closed_loop.build_controller(controller, sc, params=params, W=config.W,
                                        **({"backend": config.backend, "warm_start": config.warm_start,
                                            "deadline": config.deadline, "deadline_margin": config.deadline_margin,
                                            "feasible_start": config.feasible_start}
                                           if controller == "rcmhhc" else {}))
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


def _nanmax_or_nan(a: Any) -> float:
    """max over the finite entries of ``a``; NaN (no RuntimeWarning) if there is none."""
    a = np.asarray(a, dtype=float)
    fin = a[np.isfinite(a)]
    return float(fin.max()) if fin.size else float("nan")
