"""The per-case inputs of a campaign on the manipulator: base scenario, each case's scenario and arrays.

Owns how a :class:`fjms.campaign.config.Case` becomes what the closed loop runs: the campaign's base
``fjms.closed_loop.Scenario`` (:func:`_base_scenario`), a case's Scenario (:func:`_case_scenario`: constant
stiffness k̄(1 + Wδ), scaled disturbance amplitude, phase, x0), the same for a batch of cases as arrays
without building a Scenario per case (:func:`_case_arrays`), the plant parameters a task carries as a dict
(:func:`_params`) and the constraint limits of eq. (16) (:func:`_limits`).  Imports config of this package
and, lazily, ``fjms.closed_loop``, ``fjms.params``, ``fjms.model``; must not import the evaluators, the
store, the runners or the worst-case search (they use it, not the other way round).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from .config import CampaignConfig, Case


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


def _case_arrays(
    base: Any, cases: Sequence[Case], W: Sequence[float], params: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x0 (B, 8), ω (B, S, 2) and stiffness (B, S, 2) of B cases without building B Scenario objects.

    Equal, bit for bit, to ``x0``, ``disturbance_sequence()`` and ``stiffness_sequence(params)`` of each
    :func:`_case_scenario` (the same floating-point operations in the same order, vectorised over the
    cases; ``tests/test_campaign.py::test_case_arrays_equal_the_case_scenarios`` checks it).  Building and
    validating a Scenario per case cost about as much as a third of the batched simulation itself
    (``benches/campaign_bench.py``).  ω is eq. (64): sign · a·w_amplitude · sin(kπ/10 + phase) inside each
    window of the base scenario; the stiffness is k̄_i(1 + W_i δ_i) from k = 0 on.
    """
    B, S = len(cases), int(base.steps)
    offsets = np.array([c.x0_offset for c in cases], dtype=float).reshape(B, 8)
    x0 = np.asarray(base.x0, dtype=float)[None, :] + offsets
    amp = np.array([float(base.w_amplitude) * c.amplitude_scale for c in cases], dtype=float)
    phase = np.array([float(base.w_phase) if c.phase is None else float(c.phase) for c in cases], dtype=float)
    w = np.zeros((B, S, 2))
    for a, b, sign in base.w_windows:
        k = np.arange(a, b + 1)
        w[:, a : b + 1, :] = (sign * amp[:, None] * np.sin(k[None, :] * math.pi / 10 + phase[:, None]))[:, :, None]
    f = np.array([(1.0 + W[0] * c.delta[0], 1.0 + W[1] * c.delta[1]) for c in cases], dtype=float).reshape(B, 2)
    stiff = np.empty((B, S, 2))
    stiff[:, :, 0] = (params.k1 * f[:, 0])[:, None]
    stiff[:, :, 1] = (params.k2 * f[:, 1])[:, None]
    return x0, w, stiff


def _base_scenario(config: CampaignConfig) -> Any:
    from .. import closed_loop

    sc = closed_loop.Scenario() if config.scenario is None else closed_loop.Scenario.from_dict(dict(config.scenario))
    # the stiffness schedule is replaced by each case's constant k̄(1 + Wδ); nominal until then
    changes: dict[str, Any] = {"constraint_mode": config.constraint_mode, "stiffness": ((0, 1.0, 1.0),)}
    if config.steps is not None:
        S = config.steps
        changes["steps"] = S
        # a shorter run keeps the parts of the disturbance windows that fall inside it
        changes["w_windows"] = tuple((a, min(b, S - 1), s) for a, b, s in sc.w_windows if a < S)
    return sc.replace(**changes)


def _params(d: Mapping[str, float]) -> Any:
    """fjms.Params from its as_dict() (the Rust-backed object does not pickle, so tasks carry the dict)."""
    from ..params import Params

    return Params(**d)


def _limits(params: Any, W: Sequence[float], scenario: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """(u_max, q_max) from the LFT model (section 6: (100, 50) N·m, (0.15, 0.15) rad)."""
    from .. import model

    m = model.lft_model(params, W=tuple(W), disturbance=scenario.disturbance)
    return tuple(float(v) for v in m.u_max), tuple(float(v) for v in m.q_max)  # type: ignore[return-value]
