"""Congruence coordinates ``x = L x̃`` and channel scaling S of :mod:`fjms.lmi`.

Owns :class:`Coordinates`, :func:`transform_matrices` (model matrices in the solve coordinates),
the back-transform of an answer, and the first-stage seeds (:func:`seed_coordinates`,
:func:`initial_coordinates`). All are exact congruences (docs/paper_errata.md, section 3): only
the solver's conditioning depends on them. Imports only :mod:`.checks` of the package.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..errors import ParameterError, SolverError
from .._validate import finite_array
from .checks import check_matrices, model_matrices


@dataclass(frozen=True, eq=False)
class Coordinates:
    """Exact change of variables ``x = L x̃`` and uncertainty-channel scaling ``S = diag(s)``.

    Attributes
    ----------
    L : ndarray (8, 8)
        Invertible (lower triangular from a Cholesky factor, or identity).
    s : ndarray (2,)
        Positive channel scales: ``E1 δ F1 = (E1 S) δ (S⁻¹ F1)``.
    source : str
        Where L came from (``"identity"``, ``"previous"``, ``"first_stage"``, ...), for records.
    """

    L: np.ndarray
    s: np.ndarray
    source: str = "identity"

    def __post_init__(self) -> None:
        L = finite_array("L", self.L, (8, 8))
        s = finite_array("s", self.s, (2,))
        if np.any(s <= 0.0):
            raise ParameterError(f"s must be > 0, got {s.tolist()}")
        with np.errstate(all="ignore"):  # a near-singular or huge L: refused below, never a warning
            sign, _ = np.linalg.slogdet(L)
            try:
                Linv = np.linalg.inv(L) if sign != 0.0 else None
            except np.linalg.LinAlgError:
                Linv = None
            cond = np.inf if Linv is None else float(np.linalg.norm(L, 1) * np.linalg.norm(Linv, 1))
        if not cond <= 1e14:
            raise ParameterError(f"L must be invertible with 1-norm condition number <= 1e14 (x = L x̃), got {cond:.3g}")
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "source", str(self.source))

    @classmethod
    def identity(cls) -> "Coordinates":
        return cls(np.eye(8), np.ones(2), "identity")

    @classmethod
    def from_N(cls, N: np.ndarray, M: Mapping[str, np.ndarray], source: str = "N") -> "Coordinates":
        """L = chol(N) (after symmetrising and a tiny relative floor), s balancing ‖L⁻¹E1‖ and ‖F1 L‖.

        Raises
        ------
        ParameterError, ShapeError
            N not a finite (8, 8) array; M without finite E1d (8, 2), F1d (2, 8).
        SolverError
            N has no positive eigenvalue (not a usable solver answer).
        """
        N = finite_array("N", N, (8, 8))
        if not isinstance(M, Mapping):
            raise ParameterError(f"M must be a mapping of model matrices, got {type(M).__name__}")
        for key in ("E1d", "F1d"):
            if key not in M:
                raise ParameterError(f"M is missing the matrix {key!r}")
        E1d = finite_array("M['E1d']", M["E1d"], (8, 2))
        F1d = finite_array("M['F1d']", M["F1d"], (2, 8))
        L, _, s = _factor_N(N, E1d, F1d)
        return _from_factor(cls, L, s, source)


def _factor_N(N: np.ndarray, E1d: np.ndarray, F1d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The arithmetic of :meth:`Coordinates.from_N` on validated input: ``(L, inv(L), s)``.

    Raises SolverError where from_N does (no positive eigenvalue, failed factorisation, not finite).
    """
    with np.errstate(all="ignore"):  # an N of extreme scale fails the finiteness checks, never warns
        N = 0.5 * (N + N.T)
        try:
            w, V = np.linalg.eigh(N)
        except np.linalg.LinAlgError as exc:
            raise SolverError(f"cannot build coordinates from N: {exc}") from None
        if not np.all(np.isfinite(w)) or w[-1] <= 0.0:
            raise SolverError("cannot build coordinates from a non-positive N")
        w = np.maximum(w, w[-1] * 1e-12)
        try:
            L = np.linalg.cholesky((V * w) @ V.T)
            Linv = np.linalg.inv(L)
        except np.linalg.LinAlgError as exc:
            raise SolverError(f"cannot build coordinates from N: {exc}") from None
        e = np.linalg.norm(Linv @ E1d, axis=0)
        f = np.linalg.norm(F1d @ L, axis=1)
        s = np.sqrt(np.where((e > 0) & (f > 0), f / np.where(e > 0, e, 1.0), 1.0))
    if not (np.all(np.isfinite(L)) and np.all(np.isfinite(s)) and np.all(s > 0)):
        raise SolverError("cannot build coordinates from N: its Cholesky factor or channel scales are not finite")
    return L, Linv, s


def _from_factor(cls: type, L: np.ndarray, s: np.ndarray, source: str) -> "Coordinates":
    try:
        return cls(L, s, source)
    except ParameterError as exc:  # ill-conditioned beyond the floor: not usable coordinates
        raise SolverError(f"cannot build coordinates from N: {exc}") from None


def transform_matrices(M: Mapping[str, np.ndarray], c: Coordinates) -> dict[str, np.ndarray]:
    """Model matrices in the coordinates ``x = L x̃`` with channel scaling S (exact congruence)."""
    if not isinstance(c, Coordinates):
        raise ParameterError(f"c must be a fjms.lmi.Coordinates, got {type(c).__name__}")
    M = check_matrices(M)
    L = c.L
    with np.errstate(all="ignore"):  # checked below
        out = _transform(M, L, np.linalg.inv(L), np.diag(c.s), np.diag(1.0 / c.s))
    if not all(np.all(np.isfinite(v)) for v in out.values()):
        raise ParameterError("c: the model matrices overflow in these coordinates (L or s too large)")
    return out


def _transform(M: Mapping[str, np.ndarray], L: np.ndarray, Linv: np.ndarray, S: np.ndarray,
               Sinv: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "Ad": Linv @ M["Ad"] @ L,
        "Bud": Linv @ M["Bud"],
        "Bwd": Linv @ M["Bwd"],
        "E1d": Linv @ M["E1d"] @ S,
        "F1d": Sinv @ M["F1d"] @ L,
        "F2d": Sinv @ M["F2d"],
        "C2d": M["C2d"] @ L,
        "D2d": M["D2d"].copy(),
        "D2wd": M["D2wd"].copy(),
        "E2d": M["E2d"] @ S,
        "Cinfd": M["Cinfd"] @ L,
        "Dinfd": M["Dinfd"].copy(),
    }


def _back_transform(vals: Mapping[str, np.ndarray], c: Coordinates) -> dict[str, Any]:
    L = c.L
    out = dict(vals)
    Nt = 0.5 * (vals["N"] + vals["N"].T)
    out["N"] = L @ Nt @ L.T
    out["R"] = vals["R"] @ L.T
    out["tc"] = vals["tc"] * c.s**2  # T_c = S T̃_c S
    if "vc" in vals:
        out["vc"] = vals["vc"] * (c.s**2)[None, :]
    return out


#: (state weight, input weight) pairs of the nominal DLQR seeds, tried in this order.
_SEED_WEIGHTS: tuple[tuple[float, float], ...] = ((1.0, 1.0), (1.0, 1e-6), (1.0, 1e-3), (1e-3, 1.0))


def seed_coordinates(dmodel: Any) -> list[Coordinates]:
    """First-stage coordinates when no previous N exists, best first.

    ``L = chol(N0)``, ``N0 = P⁻¹`` with P the nominal discrete LQR Riccati solution for state
    weight q·I and input weight r·I (a stabilising ellipsoid of roughly the right shape), then
    channel balancing; identity last. These are exact congruences: only the solver's
    conditioning depends on them (measured: (q, r) = (1, 1) lets Clarabel solve RCHC for all
    four channels in one stage; (1, 1e-6) fails for the link-rate channel).
    """
    import scipy.linalg as sla

    M = model_matrices(dmodel)
    out: list[Coordinates] = []
    for q, r in _SEED_WEIGHTS:
        try:
            P = sla.solve_discrete_are(M["Ad"], M["Bud"], q * np.eye(8), r * np.eye(2))
            out.append(Coordinates.from_N(np.linalg.inv(0.5 * (P + P.T)), M, source=f"lqr(q={q:g},r={r:g})"))
        except (np.linalg.LinAlgError, ValueError, SolverError):
            continue
    out.append(Coordinates.identity())
    return out


def initial_coordinates(dmodel: Any) -> Coordinates:
    """The first of :func:`seed_coordinates`."""
    return seed_coordinates(dmodel)[0]
