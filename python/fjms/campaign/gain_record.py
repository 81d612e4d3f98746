"""The RCHC gain record of a campaign, ``DIR/gain.json``: built from a solved RCHC, loaded and re-checked.

Owns the record's fields and their order (:func:`_gain_record`: ``K``, ``lam``, ``N``, ``status``,
``solver``, ``iterations``, ``solve_time``, ``verification``, ``rho_f``), written by the fixed-gain
evaluator of :mod:`fjms.campaign.evaluators` and the LFT evaluator of :mod:`fjms.campaign.lft_cases`, and
the re-check of a manipulator campaign's record written by an earlier run (:func:`_load_gain`: K (2, 8) and
λ finite; a gain is never applied unchecked; the LFT evaluator instead compares the record with the gain it
solves again).
Imports only :mod:`fjms._io` and :mod:`fjms.errors`; must not import the evaluators, the store or the
runners.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._io import jsonable
from ..errors import StateError


def _gain_record(res: Any, rho_f: float) -> dict[str, Any]:
    """The ``gain.json`` record of a solved RCHC (eq. 51), as JSON-ready Python values.

    Parameters
    ----------
    res : fjms.controllers.RCHCResult
        The solved gain (or anything with ``K`` (m, n), ``lam``, ``N`` (n, n), ``status``, ``solver``,
        ``iterations`` (None if not reported), ``solve_time`` [s] and, optionally, ``verification``).
    rho_f : float
        The ellipsoid level ρ_f the gain was solved for.

    Returns
    -------
    dict
        ``K`` and ``N`` as nested lists of float, ``lam`` float, ``status`` and ``solver`` str,
        ``iterations`` int or None, ``solve_time`` float [s], ``verification`` (the
        :class:`fjms.lmi.Verification` as a dict, None if absent) and ``rho_f`` float, in this order.
    """
    return {
        "K": np.asarray(res.K, dtype=float).tolist(),
        "lam": float(res.lam),
        "N": np.asarray(res.N, dtype=float).tolist(),
        "status": str(res.status),
        "solver": str(res.solver),
        "iterations": int(res.iterations) if res.iterations is not None else None,
        "solve_time": float(res.solve_time),
        "verification": jsonable(getattr(res, "verification", None)),
        "rho_f": float(rho_f),
    }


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
