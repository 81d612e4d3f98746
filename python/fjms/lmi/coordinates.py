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

from ..errors import ParameterError, ShapeError, SolverError
from .._validate import finite_array
from .checks import _MATRIX_NAMES, PAPER_DIMS, Dims, _frozen, _still_frozen, check_matrices, dims_of, model_dims, model_matrices


@dataclass(frozen=True, eq=False)
class Coordinates:
    """Exact change of variables ``x = L x̃`` and uncertainty-channel scaling ``S = diag(s)``.

    Attributes
    ----------
    L : ndarray (n, n)
        Invertible (lower triangular from a Cholesky factor, or identity); n states.
    s : ndarray (nd,)
        Positive channel scales, one per uncertainty channel: ``E1 δ F1 = (E1 S) δ (S⁻¹ F1)``.
    source : str
        Where L came from (``"identity"``, ``"previous"``, ``"first_stage"``, ...), for records.
    """

    L: np.ndarray
    s: np.ndarray
    source: str = "identity"

    def __post_init__(self) -> None:
        shape = _shape("L", self.L)
        if len(shape) != 2 or shape[0] != shape[1] or shape[0] < 1:
            raise ShapeError(f"L must be a square 2-D array, shape (n, n), got {shape}")
        L = finite_array("L", self.L, shape)
        shape = _shape("s", self.s)
        if len(shape) != 1 or shape[0] < 1:
            raise ShapeError(f"s must be a 1-D array, shape (nd,), got {shape}")
        s = finite_array("s", self.s, shape)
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
        # own read-only copies: the coordinates cannot change behind the cache of transform_matrices
        L, s = np.array(L, dtype=float), np.array(s, dtype=float)
        L.setflags(write=False)
        s.setflags(write=False)
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "source", str(self.source))
        object.__setattr__(self, "_transformed", None)  # (M's arrays, their transform), transform_matrices

    @property
    def dims(self) -> tuple[int, int]:
        """(n, nd): the states and uncertainty channels these coordinates are for."""
        return self.L.shape[0], self.s.shape[0]

    @classmethod
    def identity(cls, dims: Any = None) -> "Coordinates":
        """L = I_n, s = 1 (nd entries): the identity coordinates for ``dims``.

        Parameters
        ----------
        dims : Dims, discrete LFT system, tuple of int or None, optional
            A :class:`fjms.lmi.checks.Dims`, a discrete LFT system (its sizes) or an ``(n, nd)``
            pair; None: the paper's manipulator (n = 8, nd = 2).

        Returns
        -------
        Coordinates
            Identity coordinates with source ``"identity"``.
        """
        if dims is None:
            n, nd = PAPER_DIMS.n, PAPER_DIMS.nd
        elif isinstance(dims, Dims):
            n, nd = dims.n, dims.nd
        elif isinstance(dims, tuple) and len(dims) == 2:
            n, nd = (int(v) for v in dims)
        else:
            d = model_dims(dims)
            n, nd = d.n, d.nd
        return cls(np.eye(n), np.ones(nd), "identity")

    def check_fits(self, d: Dims, name: str = "coords") -> None:
        """Refuse coordinates of other sizes than the system's (ParameterError naming ``name``).

        Parameters
        ----------
        d : Dims
            The system's sizes; L must be (n, n) and s (nd,).
        name : str, optional
            The name used in the error message.
        """
        if self.L.shape != (d.n, d.n) or self.s.shape != (d.nd,):
            raise ParameterError(f"{name} must be for this system's sizes: L of shape (n, n) = {(d.n, d.n)} and "
                                 f"s of shape (nd,) = ({d.nd},), got L {self.L.shape}, s {self.s.shape}")

    @classmethod
    def from_N(cls, N: np.ndarray, M: Mapping[str, np.ndarray], source: str = "N") -> "Coordinates":
        """L = chol(N) (after symmetrising and a tiny relative floor), s balancing ‖L⁻¹E1‖ and ‖F1 L‖.

        Parameters
        ----------
        N : ndarray (n, n)
            The ellipsoid matrix N (in original coordinates).
        M : Mapping[str, ndarray]
            Model matrices; only E1d (n, nd) and F1d (nd, n) are read.
        source : str, optional
            Recorded as :attr:`source`.

        Returns
        -------
        Coordinates
            The coordinates built from N.

        Raises
        ------
        ParameterError, ShapeError
            N not a finite (n, n) array; M without finite E1d (n, nd), F1d (nd, n) (n from N, nd
            from E1d).
        SolverError
            N has no positive eigenvalue (not a usable solver answer).
        """
        shape = _shape("N", N)
        if len(shape) != 2 or shape[0] != shape[1] or shape[0] < 1:
            raise ShapeError(f"N must be a square 2-D array, shape (n, n), got {shape}")
        n = int(shape[0])
        N = finite_array("N", N, (n, n))
        if not isinstance(M, Mapping):
            raise ParameterError(f"M must be a mapping of model matrices, got {type(M).__name__}")
        for key in ("E1d", "F1d"):
            if key not in M:
                raise ParameterError(f"M is missing the matrix {key!r}")
        e1 = _shape("M['E1d']", M["E1d"])
        nd = int(e1[1]) if len(e1) == 2 else -1
        if nd < 1:
            raise ShapeError(f"M['E1d'] must have shape (n, nd) with n = {n}, got {np.shape(M['E1d'])}")
        E1d = finite_array("M['E1d']", M["E1d"], (n, nd))
        F1d = finite_array("M['F1d']", M["F1d"], (nd, n))
        L, _, s = _factor_N(N, E1d, F1d)
        return _from_factor(cls, L, s, source)


def _shape(name: str, a: Any) -> tuple[int, ...]:
    """numpy's shape of ``a``; ParameterError naming ``name`` where ``a`` is no real array."""
    if type(a) is np.ndarray:
        return a.shape
    if isinstance(a, (str, bytes)) or np.iscomplexobj(a):
        raise ParameterError(f"{name} must be a real array, got {type(a).__name__}")
    try:
        return tuple(np.shape(a))
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real array") from None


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
    """Model matrices in the coordinates ``x = L x̃`` with channel scaling S (exact congruence).

    Parameters
    ----------
    M : Mapping[str, ndarray]
        The twelve model matrices of eq. (27).
    c : Coordinates
        The coordinates; must fit the sizes of M.

    Returns
    -------
    dict[str, ndarray]
        The twelve matrices transformed (e.g. Ad → L⁻¹ Ad L, E1d → L⁻¹ E1d S, F1d → S⁻¹ F1d L).
    """
    if not isinstance(c, Coordinates):
        raise ParameterError(f"c must be a fjms.lmi.Coordinates, got {type(c).__name__}")
    hit = c._transformed
    if hit is not None and isinstance(M, Mapping) and _still_frozen(map(M.get, _MATRIX_NAMES), hit[0]):
        return dict(hit[1])  # the very same frozen arrays: the same transform (a fresh dict, frozen arrays)
    Min = M
    M = check_matrices(M)
    c.check_fits(dims_of(M), "c")
    L = c.L
    with np.errstate(all="ignore"):  # checked below
        out = _transform(M, L, np.linalg.inv(L), np.diag(c.s), np.diag(1.0 / c.s))
    if not all(np.all(np.isfinite(v)) for v in out.values()):
        raise ParameterError("c: the model matrices overflow in these coordinates (L or s too large)")
    objs = tuple(Min[k] for k in _MATRIX_NAMES)
    if all(_frozen(a) for a in objs):
        # a per-step solve transforms the same model in the same coordinates while the warm starts
        # hold them fixed: kept for the next call (checks, copies and 20 products, 0.2-0.5 ms)
        for v in out.values():
            v.setflags(write=False)
        object.__setattr__(c, "_transformed", (objs, out))
        return dict(out)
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

    Parameters
    ----------
    dmodel : object
        A discrete LFT system.

    Returns
    -------
    list of Coordinates
        The LQR seeds that could be built, then the identity.
    """
    import scipy.linalg as sla

    M = model_matrices(dmodel)
    d = dims_of(M)
    out: list[Coordinates] = []
    for q, r in _SEED_WEIGHTS:
        try:
            P = sla.solve_discrete_are(M["Ad"], M["Bud"], q * np.eye(d.n), r * np.eye(d.m))
            out.append(Coordinates.from_N(np.linalg.inv(0.5 * (P + P.T)), M, source=f"lqr(q={q:g},r={r:g})"))
        except (np.linalg.LinAlgError, ValueError, SolverError):
            continue
    out.append(Coordinates.identity(d))
    return out


def initial_coordinates(dmodel: Any) -> Coordinates:
    """The first of :func:`seed_coordinates`.

    Parameters
    ----------
    dmodel : object
        A discrete LFT system.

    Returns
    -------
    Coordinates
        The best seed coordinates.
    """
    return seed_coordinates(dmodel)[0]
