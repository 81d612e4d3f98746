"""Facade over the Rust interior-point solver for small dense conic programs (``fjms._core``).

Owns the Python face of the solver: argument checks, cone lists, settings, and the
:class:`ConicSolution` record. Layer: above ``params/plant/discretize``, below ``lmi``; it must
not import :mod:`fjms.lmi`, the controllers or anything above them.

The problem is Clarabel's conic form without a quadratic term::

    minimise  qᵀx   subject to   A x + s = b,   s ∈ K = ℝ₊ˡ × S₊^{k₁} × …

PSD blocks in Clarabel's triangle convention (upper triangle column by column, off-diagonal
entries × √2), so the data cvxpy compiles for Clarabel (:func:`fjms.lmi.conic_data`) feed it
unchanged. The method (``rust/src/conic``): homogeneous self-dual embedding, Nesterov–Todd
scaling, Mehrotra predictor–corrector, normal equations built column-wise from the sparse
columns of ``A`` (SDPA's formula), Cholesky with static and dynamic regularisation and iterative
refinement, exact step lengths; termination and settings as documented in
``rust/src/conic/settings.rs`` and :data:`DEFAULT_SETTINGS`.

The data are equilibrated before the solve (Ruiz, one scalar per PSD block, then ``q`` and ``b``
normalised; Clarabel's ``equilibrate_*`` settings), so a problem and its copy with ``q``, ``b``
or a column of ``A`` scaled give the same status; answers are returned in the given units.

Statuses: ``optimal``, ``primal_infeasible`` (``z`` holds a Farkas certificate with ``bᵀz = −1``),
``dual_infeasible`` (``x``, ``s`` certify unboundedness with ``qᵀx = −1``), ``max_iterations``,
``max_time``, ``numerical_error``, and the reduced-accuracy ones (Clarabel's ``AlmostSolved``
family): when the method cannot go on (the factorisation fails after its regularisation has been
escalated, the step collapses, progress stalls, or ``max_iter``), ``almost_optimal`` returns the
best iterate seen if it meets the ``reduced_tol_*`` settings, ``almost_primal_infeasible`` /
``almost_dual_infeasible`` a certificate checked at the reduced tolerances; ``numerical_error`` (or
``max_iterations``) only where none is met. An infeasibility is claimed only with ``τ < κ`` and
once the certificate passes the Rust core's own check (``rust/src/conic/ipm.rs``). Only
``optimal`` and ``almost_optimal`` carry a solution, and even that is a solver's word: callers
verify (:func:`fjms.lmi.verify`).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from . import _core
from .errors import ParameterError, ShapeError

__all__ = [
    "DEFAULT_SETTINGS",
    "STATUSES",
    "ConicSolution",
    "ConicSolver",
    "WarmPoint",
    "check_settings",
    "normalize_cones",
    "solve",
]

_BOOL_SETTINGS = ("verbose", "equilibrate_enable")
_INT_SETTINGS = ("max_iter", "iterative_refinement_max_iter", "equilibrate_max_iter")

#: Settings and their defaults, read from the Rust core.
#:
#: Each is documented in ``rust/src/conic/settings.rs``; ``verbose`` is a bool, the iteration limits
#: are integers.
DEFAULT_SETTINGS: dict[str, Any] = {
    k: (bool(v) if k in _BOOL_SETTINGS else int(v) if k in _INT_SETTINGS else v)
    for k, v in _core.conic_default_settings()
}

#: Every status a solve can end with.
STATUSES = ("optimal", "primal_infeasible", "dual_infeasible", "max_iterations", "max_time", "numerical_error",
            "almost_optimal", "almost_primal_infeasible", "almost_dual_infeasible")


@dataclass(frozen=True, eq=False)
class WarmPoint:
    """A point of the homogeneous embedding to start a solve from (a warm start).

    Attributes
    ----------
    x : ndarray (n,)
    s, z : ndarray (m,)
        ``s`` and ``z`` in the (closed) cones.
    tau, kappa : float
        Homogeneous variables, > 0.

    Notes
    -----
    :attr:`ConicSolution.snapshot` of an optimal solve is one (its final iterate divided by τ,
    so ``tau = 1``). The solve
    starts from ``λ·point + (1 − λ)·(0, e_s, e_z, 1, 1)``, ``λ`` = the ``warm_blend`` setting (0.8),
    which is interior whenever ``s`` and ``z`` are in the closed cones; otherwise the cold start
    is used (``ConicSolution.warm = False``). ``(e_s, e_z)`` is the identity on a PSD block and
    ``(max(1, |b_i|), 1/max(1, |b_i|))`` on a non-negative row ``i``: a loose bound (``b_i`` = 7.5e6
    near rest) with ``(1, 1)`` there started with a dual objective of −1.7e6.
    """

    x: np.ndarray
    s: np.ndarray
    z: np.ndarray
    tau: float
    kappa: float


@dataclass(frozen=True, eq=False)
class ConicSolution:
    """Outcome of one solve.

    Attributes
    ----------
    status : str
        One of :data:`STATUSES`.
    x : ndarray (n,)
    s, z : ndarray (m,)
        Primal slack and dual variable: the last iterate divided by τ, or the normalised
        certificate for the infeasible statuses (see the module docstring).
    iterations : int
    pobj, dobj : float
        ``qᵀx`` and ``−bᵀz`` of the last iterate.
    gap_abs, gap_rel : float
        ``|pobj − dobj|`` and ``|pobj − dobj| / max(1, min(|pobj|, |dobj|))``.
    res_primal, res_dual : float
        Normalised residuals ``‖Ax + s − b‖∞ / max(1, ‖b‖∞ + ‖x‖∞ + ‖s‖∞)`` and
        ``‖Aᵀz + q‖∞ / max(1, ‖q‖∞ + ‖x‖∞ + ‖z‖∞)``.
    res_primal_inf, res_dual_inf : float
        ``‖Aᵀz‖∞ / (−bᵀz)`` and ``‖Ax + s‖∞ / (−qᵀx)`` of the last (unscaled) iterate.
    tau, kappa : float
        Homogeneous variables at the end.
    solve_time : float
        Seconds inside the Rust solver (the GIL is released meanwhile).
    phase_time : tuple of 5 floats
        Seconds in the Schur build, Cholesky, NT scaling, direction solves, step lengths.
    reason : str
        Why a ``numerical_error`` was declared (empty otherwise).
    warm : bool
        The solve started from the given :class:`WarmPoint` (False: cold start, also when the
        given point was not interior).
    snapshot : WarmPoint or None
        For ``optimal``, ``almost_optimal`` and ``max_time``: the warm start for the next, nearby problem (see
        :class:`WarmPoint`).
    """

    status: str
    x: np.ndarray
    s: np.ndarray
    z: np.ndarray
    iterations: int
    pobj: float
    dobj: float
    gap_abs: float
    gap_rel: float
    res_primal: float
    res_dual: float
    res_primal_inf: float
    res_dual_inf: float
    tau: float
    kappa: float
    solve_time: float
    phase_time: tuple[float, ...] = field(default=(0.0,) * 5)
    reason: str = ""
    warm: bool = False
    snapshot: WarmPoint | None = None

    @property
    def solved(self) -> bool:
        """True for ``optimal`` only."""
        return self.status == "optimal"

    @property
    def gap(self) -> float:
        """Relative duality gap ``(pobj − dobj) / max(1, |pobj|)`` (NaN unless ``optimal`` or
        ``almost_optimal``)."""
        if self.status not in ("optimal", "almost_optimal"):
            return math.nan
        return (self.pobj - self.dobj) / max(1.0, abs(self.pobj))


def _cone_entry(i: int, c: Any) -> tuple[str, int]:
    name = type(c).__name__
    if name in ("NonnegativeConeT", "PyNonnegativeConeT"):
        kind, size = "l", getattr(c, "dim", None)
    elif name in ("PSDTriangleConeT", "PyPSDTriangleConeT"):
        kind, size = "s", getattr(c, "dim", None)
    elif isinstance(c, tuple) and len(c) == 2 and isinstance(c[0], str):
        kind, size = c
    else:
        raise ParameterError(
            f"cones[{i}] must be ('l', n), ('s', n), clarabel.NonnegativeConeT or clarabel.PSDTriangleConeT, got {c!r}"
        )
    if kind not in ("l", "s"):
        raise ParameterError(f"cones[{i}] must be of kind 'l' or 's', got {kind!r}")
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or int(size) < 1:
        raise ParameterError(f"cones[{i}] must have an integer size >= 1, got {size!r}")
    return kind, int(size)


def normalize_cones(cones: Iterable[Any]) -> list[tuple[str, int]]:
    """The cone list as ``[("l", n) | ("s", k), …]`` tuples.

    Parameters
    ----------
    cones : iterable
        ``("l", n)`` (orthant of dimension n) / ``("s", k)`` (PSD cone of k×k matrices: k is the
        matrix order) tuples or Clarabel's ``NonnegativeConeT`` / ``PSDTriangleConeT`` objects.

    Returns
    -------
    list of (str, int)
        The cones in row order.

    Raises
    ------
    fjms.errors.ParameterError
        An unknown cone kind, a size that is not an integer ≥ 1, or an empty list.
    """
    if isinstance(cones, (str, bytes)) or not isinstance(cones, Iterable):
        raise ParameterError(f"cones must be a list of cones, got {type(cones).__name__}")
    out = [_cone_entry(i, c) for i, c in enumerate(cones)]
    if not out:
        raise ParameterError("cones must be non-empty")
    return out


def _cone_rows(cones: list[tuple[str, int]]) -> int:
    return sum(n if k == "l" else n * (n + 1) // 2 for k, n in cones)


def check_settings(settings: Mapping[str, Any], name: str = "settings") -> list[tuple[str, float]]:
    """Check solver settings and convert them to the Rust solver's ``[(name, value)]`` list.

    Unknown names, wrong types and values out of range (checked by the Rust core's own rules,
    without a solve) raise :class:`ParameterError` naming the setting and its bound.

    Parameters
    ----------
    settings : mapping of str to value
        Settings of :data:`DEFAULT_SETTINGS` (Clarabel's names) and their values.
    name : str
        The caller's argument in the messages (the ``"ipm"`` backend passes ``"solver_opts"``).

    Returns
    -------
    list of (str, float)
        The settings in the given order, bools as 0.0 / 1.0.

    Raises
    ------
    fjms.errors.ParameterError
        An unknown setting, a wrong type or a value out of range.
    """
    out = []
    for key, val in settings.items():
        if key not in DEFAULT_SETTINGS:
            raise ParameterError(f"{name}: unknown setting {key!r} (known: {', '.join(DEFAULT_SETTINGS)})")
        if key in _BOOL_SETTINGS:
            if not isinstance(val, (bool, np.bool_)):
                raise ParameterError(f"{name}: {key} must be a bool, got {val!r}")
            out.append((key, 1.0 if val else 0.0))
            continue
        if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
            raise ParameterError(f"{name}: {key} must be a number, got {val!r}")
        try:
            v = float(val)
        except OverflowError:
            raise ParameterError(
                f"{name}: {key} must be a finite number, got an integer too large for a float"
            ) from None
        if isinstance(DEFAULT_SETTINGS[key], int) and not (math.isfinite(v) and v == int(v)):
            raise ParameterError(f"{name}: {key} must be an integer, got {val!r}")
        out.append((key, v))
    _core.conic_check_settings(out)
    return out


def _vector(name: str, v: Any, length: int) -> np.ndarray:
    """``v`` as a contiguous float64 array of shape (length,) for the Rust solver, else a ShapeError or
    ParameterError naming ``name``. An array that already is one passes untouched: its finiteness is
    checked in Rust (``check_vectors`` in rust/src/conic/mod.rs, a ParameterError naming ``name[i]``),
    as every array handed to ``_core.ConicSolver`` is, so it is not scanned twice (5 µs a vector, six
    vectors a warm solve)."""
    if type(v) is np.ndarray and v.dtype == np.float64 and v.shape == (length,) and v.flags.c_contiguous:
        return v  # the common case (the backends' own arrays), without the conversions below
    try:
        a = np.asarray(v)
    except Exception as exc:  # noqa: BLE001 - any conversion failure is the caller's bad input
        raise ShapeError(f"{name} must be a 1-d float array of length {length}: {exc}") from None
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise ShapeError(f"{name} must be a real float array, got dtype {a.dtype}")
    if a.shape != (length,):
        raise ShapeError(f"{name} must have shape ({length},), got {a.shape}")
    a = np.ascontiguousarray(a, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ParameterError(f"{name}[{i}] must be finite, got {a[i]}")
    return a


def _finite_float(name: str, v: Any) -> float:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be a finite number, got {v!r}")
    f = float(v)
    if not math.isfinite(f):
        raise ParameterError(f"{name} must be finite, got {v!r}")
    return f


def _csc(A: Any) -> Any:
    import scipy.sparse as sp

    if sp.issparse(A):
        if A.dtype.kind not in "fiu" or A.dtype in (np.bool_, np.float16):
            raise ShapeError(f"A must hold real numbers, got dtype {A.dtype}")
        M = sp.csc_matrix(A)
    else:
        try:
            a = np.asarray(A)
        except (ValueError, TypeError) as exc:  # ragged nesting and the like
            raise ShapeError(f"A must be a 2-d sparse matrix or array of real numbers: {exc}") from None
        if a.ndim != 2:
            raise ShapeError(f"A must be a 2-d sparse matrix or array, got shape {a.shape}")
        if a.dtype.kind not in "fiu" or a.dtype in (np.bool_, np.float16):  # scipy.sparse has no float16
            raise ShapeError(f"A must hold real numbers (float32/64 or integers), got dtype {a.dtype}")
        M = sp.csc_matrix(a)
    M = M.astype(np.float64, copy=True)
    M.sum_duplicates()  # canonical: sorted indices, no duplicates (explicit zeros kept)
    return M


class ConicSolver:
    """The solver's work space for one sparsity pattern of ``A`` and one cone list.

    Parameters
    ----------
    A : scipy.sparse matrix or 2-d array, shape (m, n)
        Its pattern (including explicit zeros) is fixed here; :meth:`solve_data` then takes the
        values in that pattern's order, :meth:`solve` any matrix with the same pattern.
    cones : list
        ``("l", n)`` / ``("s", k)`` tuples or Clarabel cone objects, in row order.

    Notes
    -----
    Solves on one instance are serialised (a lock): threads that want to solve in parallel use
    one instance each (the Rust solve releases the GIL).
    """

    def __init__(self, A: Any, cones: Iterable[Any]) -> None:
        M = _csc(A)
        self.cones = normalize_cones(cones)
        m, n = M.shape
        if n < 1:
            raise ShapeError(f"A must have at least one column (variable), got shape {M.shape}")
        if m < 1:
            raise ShapeError(f"A must have at least one row, got shape {M.shape}")
        rows = _cone_rows(self.cones)
        if rows != m:
            raise ParameterError(f"cones must cover the m = {m} rows of A, they cover {rows}")
        self.shape = (m, n)
        self.indptr = M.indptr.astype(np.int64)
        self.indices = M.indices.astype(np.int64)
        self._inner = _core.ConicSolver(m, n, self.indptr, self.indices, self.cones)
        # the work space is mutated by a solve (run without the GIL): one solve at a time, so a
        # second thread waits instead of meeting PyO3's "Already borrowed"
        self._lock = threading.Lock()

    @property
    def nnz(self) -> int:
        return int(self.indices.size)

    def _data_of(self, A: Any) -> np.ndarray:
        M = _csc(A)
        if M.shape != self.shape:
            raise ShapeError(f"A must have shape {self.shape}, got {M.shape}")
        if not (np.array_equal(M.indptr, self.indptr) and np.array_equal(M.indices, self.indices)):
            raise ShapeError("A must have the sparsity pattern this ConicSolver was built for")
        return M.data

    def supports_feasible_blend(self, data: Any, j: int) -> bool:
        """Whether :meth:`feasible_blend` can place variable ``j`` for the values ``data`` of ``A``.

        Parameters
        ----------
        data : array (nnz,)
            Values of ``A`` in the pattern's order.
        j : int
            A column of ``A``.

        Returns
        -------
        bool
            True where column ``j`` enters every PSD block it enters at one diagonal entry with a
            negative coefficient (the slack grows with ``x[j]``); False otherwise, and for ``j``
            out of range.
        """
        if isinstance(j, (bool, np.bool_)) or not isinstance(j, (int, np.integer)):
            raise ParameterError(f"j must be an integer, got {type(j).__name__}")
        if not 0 <= int(j) < self.shape[1]:
            return False
        data = _vector("A.data", data, self.nnz)
        with self._lock:
            return bool(self._inner.supports_feasible_blend(data, int(j)))

    def feasible_blend(self, data: Any, b: Any, x_prev: Any, x_c: Any, j: int, thetas: Iterable[float],
                       fraction: float, margin: float) -> tuple[np.ndarray, np.ndarray, float] | None:
        """A strictly feasible point ``(x, s = b − A x)`` near ``x_prev``, or None.

        The first weight θ of ``thetas`` for which ``(1 − θ)·x_prev + θ·x_c``, with ``x[j]`` placed
        inside the interval that keeps the blocks column ``j`` enters in their cones, has every block
        strictly inside its cone. The interval of ``x[j]`` (all else fixed) is in closed form: a
        non-negative row bounds it on one side; a PSD block entered at its diagonal entry (p, p)
        with coefficient −d is inside exactly when the rest of the block is and ``x[j]`` exceeds
        the value that makes the Schur complement of the rest zero. ``x[j]`` goes to
        ``lo + fraction·min(hi − lo, max(|lo|, |x_b − lo|, 1e-6))`` where both ends are finite
        (``x_b`` the blend's ``x[j]``: a loose upper bound does not pull ``x[j]`` far from its scale),
        else 10 % of the finite end's magnitude (at least 1e-6) inside it. "Strictly inside": every
        non-negative row positive, every PSD block ``S`` with ``S − margin·‖svec S‖₂·I``
        Cholesky-factorable (rust/src/conic/start.rs).

        Parameters
        ----------
        data : array (nnz,)
            Values of ``A`` in the pattern's order.
        b : array (m,)
            Right-hand side of ``A x + s = b``.
        x_prev, x_c : array (n,)
            The point to stay near and a point whose slack is inside the blocks ``j`` does not enter.
        j : int
            The variable placed in its interval, in ``[0, n)``.
        thetas : sequence of float
            Weights of ``x_c`` tried in this order, each in [0, 1].
        fraction : float
            Where ``x[j]`` goes in its interval, in (0, 1).
        margin : float
            Relative margin of the PSD blocks' check, finite and >= 0.

        Returns
        -------
        tuple (x, s, theta) or None
            The point, its slack and the weight it took; None where no weight gives one or where
            :meth:`supports_feasible_blend` is False.
        """
        m, n = self.shape
        if isinstance(j, (bool, np.bool_)) or not isinstance(j, (int, np.integer)):
            raise ParameterError(f"j must be an integer, got {type(j).__name__}")
        th = [_finite_float(f"thetas[{i}]", t) for i, t in enumerate(thetas)]
        args = (_vector("A.data", data, self.nnz), _vector("b", b, m), _vector("x_prev", x_prev, n),
                _vector("x_c", x_c, n), int(j), th, _finite_float("fraction", fraction),
                _finite_float("margin", margin))
        with self._lock:  # a solve of another thread holds the work space mutably
            out = self._inner.feasible_blend(*args)
        return None if out is None else (out[0], out[1], float(out[2]))

    def solve(self, q: Any, A: Any, b: Any, **settings: Any) -> ConicSolution:
        """Solve with the matrix ``A`` (same pattern as at construction).

        Parameters
        ----------
        q : array (n,)
            Objective vector.
        A : scipy.sparse matrix or 2-d array, shape (m, n)
            Constraint matrix with the pattern given at construction.
        b : array (m,)
            Right-hand side of ``A x + s = b``.
        **settings
            Any of :data:`DEFAULT_SETTINGS`; unknown keys raise :class:`ParameterError`.

        Returns
        -------
        ConicSolution
            Status, iterates or certificate, residuals and timing.
        """
        return self.solve_data(q, self._data_of(A), b, **settings)

    def solve_data(self, q: Any, data: Any, b: Any, warm_start: WarmPoint | None = None,
                   **settings: Any) -> ConicSolution:
        """Solve with ``A``'s values ``data`` in the pattern's (CSC) order.

        Parameters
        ----------
        q : array (n,)
            Objective vector.
        data : array (nnz,)
            Values of ``A`` in the compressed-column order of the pattern fixed at construction.
        b : array (m,)
            Right-hand side of ``A x + s = b``.
        warm_start : WarmPoint, optional
            Start from this point (typically the previous problem's :attr:`ConicSolution.snapshot`)
            instead of the cold start; wrong lengths or non-finite entries raise, a point that is
            not interior gives the cold start (``warm=False`` in the result).
        **settings
            Any of :data:`DEFAULT_SETTINGS`; unknown keys raise :class:`ParameterError`.

        Returns
        -------
        ConicSolution
            Status, iterates or certificate, residuals and timing.
        """
        m, n = self.shape
        st = check_settings(settings)
        qv, dv, bv = _vector("q", q, n), _vector("A.data", data, self.nnz), _vector("b", b, m)
        start = None
        if warm_start is not None:
            if not isinstance(warm_start, WarmPoint):
                raise ParameterError(f"warm_start must be None or a fjms.conic.WarmPoint, got {type(warm_start).__name__}")
            start = (_vector("warm_start.x", warm_start.x, n), _vector("warm_start.s", warm_start.s, m),
                     _vector("warm_start.z", warm_start.z, m), _finite_float("warm_start.tau", warm_start.tau),
                     _finite_float("warm_start.kappa", warm_start.kappa))
        with self._lock:
            r = self._inner.solve(qv, dv, bv, st, start)
        snap = r["snapshot"]
        return ConicSolution(
            status=r["status"],
            x=r["x"],
            s=r["s"],
            z=r["z"],
            iterations=int(r["iterations"]),
            pobj=r["pobj"],
            dobj=r["dobj"],
            gap_abs=r["gap_abs"],
            gap_rel=r["gap_rel"],
            res_primal=r["res_primal"],
            res_dual=r["res_dual"],
            res_primal_inf=r["res_primal_inf"],
            res_dual_inf=r["res_dual_inf"],
            tau=r["tau"],
            kappa=r["kappa"],
            solve_time=r["solve_time"],
            phase_time=tuple(r["phase_time"]),
            reason=str(r["reason"]),
            warm=bool(r["warm"]),
            snapshot=None if snap is None else WarmPoint(*snap),
        )


def solve(q: Any, A: Any, b: Any, cones: Iterable[Any], **settings: Any) -> ConicSolution:
    """Solve ``min qᵀx`` subject to ``A x + s = b``, ``s ∈ K`` once (with a fresh :class:`ConicSolver`).

    Parameters
    ----------
    q : array (n,)
        Objective vector.
    A : scipy.sparse matrix or 2-d array (m, n)
        Constraint matrix; the rows follow the order of ``cones``.
    b : array (m,)
        Right-hand side.
    cones : list
        ``("l", n)`` / ``("s", k)`` (``k`` = matrix order) or Clarabel cone objects.
    **settings
        Any of :data:`DEFAULT_SETTINGS` (Clarabel's names and meaning).

    Returns
    -------
    ConicSolution
        Status, iterates or certificate (``z`` for ``primal_infeasible``), residuals and timing.
    """
    solver = ConicSolver(A, cones)
    return solver.solve(q, A, b, **settings)
