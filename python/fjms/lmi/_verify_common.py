"""What both engines of :func:`fjms.lmi.verify` share: the result type, the tolerances, the δ points.

Owns :class:`Verification`, the tolerances :data:`MIN_EIG_REL_TOL` and :data:`SCHUR_TOL` (checked
against those ``fjms._core`` was built with), the δ points of the Schur checks
(:func:`delta_vertices`, :func:`exact_points`) and the per-model cache of the exact-ZOH
discretisations at those points (:func:`_exact_stacks`). The public names are re-exported, and
documented, by :mod:`fjms.lmi.verification`; the numpy reference there and the Rust-engine wrapper
in :mod:`fjms.lmi._verify_rust` import them from here. Imports only :mod:`.checks` and
``fjms._core``; must not import :mod:`.backends`, :mod:`.conic_form`, cvxpy or a solver, nor the
staged solve.
"""

from __future__ import annotations

import functools
import itertools
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from .checks import has_exact, model_dims

#: Relative tolerance of the LMI check: min eig(M) >= -MIN_EIG_REL_TOL * ||M||_2.
MIN_EIG_REL_TOL = 1e-7
#: Spectral-radius bound for the Schur checks (strictly inside the unit circle).
SCHUR_TOL = 1.0 - 1e-9

if _core.verify_tolerances() != (MIN_EIG_REL_TOL, SCHUR_TOL):  # pragma: no cover - build mismatch
    raise ImportError("fjms._core was built with other verification tolerances than fjms.lmi.verification")


@dataclass(frozen=True, eq=False)
class Verification:
    """Result of checking one candidate solution in the physical coordinates.

    Attributes
    ----------
    passed : bool
        All checks passed (LMIs, positivity, Schur on the LFT and on the exact discretisation,
        and for RCHC the ellipsoid bound).
    min_eig : float
        min over all LMIs of λ_min(M)/‖M‖₂ in physical coordinates (>= -MIN_EIG_REL_TOL required).
    min_eig_scaled : float
        The same after the congruence x = L x̃ with L = chol(N) (Ñ = I); also required >= -1e-7.
    lmi_min_eig : dict
        Per LMI name the worst λ_min(M)/‖M‖₂ (physical coordinates).
    rho_lft : float
        Largest spectral radius of Ad + Bud K + E1d δ(F1d + F2d K) over the 2**nd δ vertices.
    rho_exact : float
        Largest spectral radius of the exact-ZOH closed loop over the δ points of
        :func:`exact_points` (for the paper's two channels: the vertices and a 5×5 grid); NaN where
        the exact check was skipped (``exact_checked`` False).
    zinf_bound : ndarray (ni,) or None
        RCHC: max over {xᵀN⁻¹x <= ρ_f} of |z∞,i| (must be <= 1).
    reasons : tuple of str
        Why it failed (empty if passed).
    exact_checked : bool
        The closed loop was checked on the exact discretisation: False where the system carries no
        continuous model (``dmodel.continuous is None``); then only the LFT vertices were checked.
    exact_points : int
        Number of distinct δ points of the exact-ZOH check (0 where it was skipped).
    """

    passed: bool
    min_eig: float
    min_eig_scaled: float
    lmi_min_eig: dict[str, float]
    rho_lft: float
    rho_exact: float
    zinf_bound: np.ndarray | None
    reasons: tuple[str, ...]
    exact_checked: bool = True
    exact_points: int = 0


@functools.lru_cache(maxsize=32)
def delta_vertices(nd: int) -> np.ndarray:
    """The 2**nd vertices of the uncertainty box δ ∈ [−1, 1]^nd.

    Parameters
    ----------
    nd : int
        Number of uncertainty channels (columns of E1d).

    Returns
    -------
    ndarray (2**nd, nd)
        The vertices in the order of ``itertools.product((-1, 1), repeat=nd)`` (the first channel varies
        slowest); read-only.
    """
    out = np.array(list(itertools.product((-1.0, 1.0), repeat=nd)), dtype=float).reshape(-1, nd)
    out.flags.writeable = False
    return out


def _delta_points(n_grid: int = 5, nd: int = 2) -> np.ndarray:
    """The vertices followed by the grid of :func:`exact_points` (with repeats)."""
    verts = delta_vertices(nd)
    if n_grid < 2:
        return verts
    g = np.linspace(-1.0, 1.0, n_grid)
    if nd <= 2:  # the full n_grid**nd grid (the paper's 5×5 for two channels)
        grid = np.array(list(itertools.product(g, repeat=nd)), dtype=float).reshape(-1, nd)
    else:  # the axis points t·e_i, t in the grid (the centre among them)
        grid = np.zeros((nd * n_grid, nd))
        for i in range(nd):
            grid[i * n_grid:(i + 1) * n_grid, i] = g
    return np.vstack([verts, grid])


def _distinct(points: np.ndarray) -> np.ndarray:
    """The rows of ``points`` without repeats, first occurrence first (the grid contains the vertices)."""
    seen: set[tuple[float, ...]] = set()
    keep = []
    for i, d in enumerate(points):
        key = tuple(float(v) for v in d)
        if key not in seen:
            seen.add(key)
            keep.append(i)
    return points[keep]


def exact_points(nd: int, n_grid: int = 5) -> np.ndarray:
    """The δ points at which the exact-ZOH closed loop is checked, shape (P, nd), distinct.

    The 2**nd vertices, then, for ``n_grid >= 2`` with g = linspace(−1, 1, n_grid):

    * nd <= 2: the full grid g^nd (for the paper's two channels and the default n_grid = 5 the 5×5
      grid, so the manipulator's checks are those of before issue 16; 29 points, 25 distinct);
    * nd >= 3: the axis points t·e_i for t in g (the centre, ±1 and ±0.5 on each axis), so the
      number of points stays at most 2**nd + nd·n_grid instead of growing as n_grid**nd (for
      n_grid = 5: 2**nd + 4·nd + 1).

    Parameters
    ----------
    nd : int
        Number of uncertainty channels.
    n_grid : int, optional
        Grid values per axis; below 2 only the vertices.

    Returns
    -------
    ndarray (P, nd)
        The distinct δ points, the vertices first.
    """
    return _distinct(_delta_points(n_grid, nd))


#: Per discrete model (held weakly) and grid size: the exact-ZOH (Ad(δ), Bud(δ)) at the distinct
#: δ points of the Schur check (:func:`exact_points`), stacked; empty stacks (0, n, n), (0, n, m)
#: for a system without a continuous model. They do not depend on the answer, and the model caches
#: ``exact_discrete`` per δ itself, so this only saves the look-ups and the stacking per call.
_EXACT_STACKS: "weakref.WeakKeyDictionary[Any, dict[int, tuple[np.ndarray, np.ndarray]]]" = (
    weakref.WeakKeyDictionary()
)


def _exact_stacks(dmodel: Any, n_grid: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        per = _EXACT_STACKS.get(dmodel)
    except TypeError:  # not weakly referenceable / not hashable: no cache, same numbers
        per = None
    hit = None if per is None else per.get(n_grid)
    if hit is not None:
        return hit
    d = model_dims(dmodel)
    if has_exact(dmodel):
        ex = [dmodel.exact_discrete(p) for p in exact_points(d.nd, n_grid)]
        hit = (np.array([np.asarray(e.Ad, dtype=float) for e in ex]),
               np.array([np.asarray(e.Bud, dtype=float) for e in ex]))
    else:
        hit = (np.zeros((0, d.n, d.n)), np.zeros((0, d.n, d.m)))
    try:
        _EXACT_STACKS.setdefault(dmodel, {})[n_grid] = hit
    except TypeError:
        pass
    return hit
