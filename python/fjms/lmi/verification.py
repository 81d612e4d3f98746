"""Verification of a candidate answer: :func:`verify` (Rust by default, numpy as the reference) and its parts.

Owns :class:`Verification`, :func:`verify`, :func:`schur_checks`, :func:`ellipsoid_bounds` and
the tolerances :data:`MIN_EIG_REL_TOL`, :data:`SCHUR_TOL`. The numpy engine evaluates the LMIs
through the numpy side of :func:`fjms.lmi.lmi_blocks`; the Rust engine (``rust/src/verify``,
``fjms._core.LmiVerifier``, the default) runs the same checks with the same tolerances on its
transcription of those LMIs (tests/test_verify_rust.py compares the blocks and every reported
number on the benches' steps). Neither shares code with any solver: this module must not import
:mod:`.backends`, :mod:`.conic_form`, cvxpy or a solver, nor the staged solve; the Rust module
does not use ``crate::conic``.
"""

from __future__ import annotations

import functools
import itertools
import weakref
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple

import numpy as np

from .. import _core
from ..errors import ParameterError
from .._validate import finite_array, shaped_array
from .checks import (X_ABS_MAX, Dims, _check_choice, _check_x_magnitude, _int_at_least, _nonneg, check_rho_f,
                     check_state, check_problem, dims_of, has_exact, model_dims, model_matrices)
from .coordinates import _factor_N, _transform
from ._stacked import _lmi_min_eigs

#: Relative tolerance of the LMI check: min eig(M) >= -MIN_EIG_REL_TOL * ||M||_2.
MIN_EIG_REL_TOL = 1e-7
#: Spectral-radius bound for the Schur checks (strictly inside the unit circle).
SCHUR_TOL = 1.0 - 1e-9
#: The engines of :func:`verify`: ``"rust"`` (``fjms._core.LmiVerifier``, the default) and
#: ``"numpy"`` (this module's reference implementation).
ENGINES: tuple[str, ...] = ("rust", "numpy")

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


def _spectral_radii(A: np.ndarray) -> np.ndarray:
    """max |eig| of each matrix of the stack ``A`` (P, n, n) in one LAPACK sweep; inf where a matrix
    is not finite (overflow) or the eigenvalue iteration fails (never stable)."""
    r = np.full(A.shape[0], np.inf)
    ok = np.all(np.isfinite(A), axis=(1, 2))
    if np.any(ok):
        try:
            r[ok] = np.max(np.abs(np.linalg.eigvals(A[ok])), axis=1)
        except np.linalg.LinAlgError:  # one failed: find it, matrix by matrix
            r[ok] = [_spectral_radius(a) for a in A[ok]]
    return r


def _schur_radii(dmodel: Any, M: Mapping[str, np.ndarray], K: np.ndarray, n_grid: int) -> tuple[float, float]:
    """:func:`schur_checks` on validated input (M = :func:`model_matrices` of dmodel)."""
    with np.errstate(over="ignore", invalid="ignore"):  # a huge finite K: radius inf, see _spectral_radii
        Acl = M["Ad"] + M["Bud"] @ K
        Fk = M["F1d"] + M["F2d"] @ K
        verts = delta_vertices(M["E1d"].shape[1])
        nv = verts.shape[0]
        lft = Acl[None, :, :] + (M["E1d"][None, :, :] * verts[:, None, :]) @ Fk  # E1d δ = E1d·diag(d), exact
        Ad_ex, Bud_ex = _exact_stacks(dmodel, n_grid)
        ex = Ad_ex + Bud_ex @ K
    radii = _spectral_radii(np.concatenate([lft, ex]))
    r_ex = max(0.0, float(np.max(radii[nv:]))) if radii.shape[0] > nv else float("nan")
    return max(0.0, float(np.max(radii[:nv]))), r_ex


def schur_checks(dmodel: Any, K: np.ndarray, n_grid: int = 5) -> tuple[float, float]:
    """Spectral radii of the closed loop u = K x (item 2 of the verification).

    All closed loops are decomposed in one stacked ``np.linalg.eigvals``; the exact
    discretisations are cached per dmodel.

    Parameters
    ----------
    dmodel : discrete LFT system
        The twelve matrices of eq. (27) and, where ``continuous`` is not None, ``exact_discrete``.
    K : ndarray (m, n)
        The state feedback gain, finite.
    n_grid : int
        Grid values per axis of :func:`exact_points` (0 <= n_grid <= 100).

    Returns
    -------
    rho_lft : float
        Maximum over the 2**nd δ vertices of ρ(Ad + Bud K + E1d δ (F1d + F2d K)) (eq. 28).
    rho_exact : float
        Maximum over the δ points of :func:`exact_points` (the vertices and, for two channels, an
        n_grid × n_grid grid) of ρ(e^{A(δ)Ts} + Bud(δ) K), exact ZOH; NaN for a system without a
        continuous model (``dmodel.continuous is None``: not checked).
    """
    M = model_matrices(dmodel)
    d = dims_of(M)
    K = finite_array("K", K, (d.m, d.n))
    n_grid = _int_at_least("n_grid", n_grid, 0, 100)
    return _schur_radii(dmodel, M, K, n_grid)


def _spectral_radius(A: np.ndarray) -> float:
    """max |eig(A)|; inf if A is not finite (overflow) or the eigenvalue iteration fails (never stable)."""
    if not np.all(np.isfinite(A)):
        return float("inf")
    try:
        return float(np.max(np.abs(np.linalg.eigvals(A))))
    except np.linalg.LinAlgError:
        return float("inf")


def ellipsoid_bounds(dmodel: Any, N: np.ndarray, K: np.ndarray, rho: float) -> np.ndarray:
    """Maximum of each |z∞,i| over the ellipsoid {xᵀN⁻¹x <= ρ}.

    The bound is sqrt(ρ · c_i N c_iᵀ) with c_i = e_iᵀ(C∞d + D∞d K). Overflow gives inf (an
    unbounded output), never a warning.

    Parameters
    ----------
    dmodel : discrete LFT system
        The twelve matrices of eq. (27); C∞d, D∞d are read.
    N : ndarray (n, n)
        The ellipsoid matrix, finite.
    K : ndarray (m, n)
        The state feedback gain, finite.
    rho : float
        The ellipsoid level ρ, finite >= 0.

    Returns
    -------
    ndarray (ni,)
        The bound per constrained output.
    """
    M = model_matrices(dmodel)
    d = dims_of(M)
    N = finite_array("N", N, (d.n, d.n))
    K = finite_array("K", K, (d.m, d.n))
    rho = _nonneg("rho", rho)
    return _ellipsoid_bounds(M, N, K, rho)


def _ellipsoid_bounds(M: Mapping[str, np.ndarray], N: np.ndarray, K: np.ndarray, rho: float) -> np.ndarray:
    """:func:`ellipsoid_bounds` without the argument checks: a candidate's non-finite N gives inf."""
    with np.errstate(over="ignore", invalid="ignore"):
        Kc = M["Cinfd"] + M["Dinfd"] @ K
        q = np.einsum("ij,jk,ik->i", Kc, N, Kc)
        out = np.sqrt(np.maximum(q, 0.0) * rho)
    return np.where(np.isnan(out), np.inf, out)


class _Scaling(NamedTuple):
    L: np.ndarray
    s: np.ndarray


def _transform_checked(M: Mapping[str, np.ndarray], c: _Scaling, Linv: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`fjms.lmi.transform_matrices` on already validated M, ``Linv = inv(c.L)`` (same overflow refusal)."""
    out = _transform(M, c.L, Linv, np.diag(c.s), np.diag(1.0 / c.s))
    if not all(np.isfinite(x).all() for x in out.values()):
        raise ParameterError("c: the model matrices overflow in these coordinates (L or s too large)")
    return out


def _check_values(values: Any, data: Any, *, kind: str, form: str, with_56: Any, dims: Dims) -> None:
    """Presence and shapes of the candidate ``values`` and the problem ``data`` of :func:`verify`
    (shapes for the system's sizes ``dims``)."""
    check_problem(kind, form, with_56)
    for name, mp in (("values", values), ("data", data)):
        if not isinstance(mp, Mapping):
            raise ParameterError(f"{name} must be a mapping, got {type(mp).__name__}")
    n, m = dims.n, dims.m
    shapes: dict[str, tuple[int, ...]] = {"N": (n, n), "R": (m, n), "lam2": (), "tc": (dims.nd,)}
    if form == "paper":
        shapes["vc"] = (dims.ni, dims.nd)
    if kind == "rcmhhc":
        shapes["rho"] = ()
    for key, shape in shapes.items():
        if key not in values:
            raise ParameterError(f"values is missing {key!r} (needed: {sorted(shapes)})")
        shaped_array(f"values[{key!r}]", values[key], shape)
    if "K" in values and values["K"] is not None:
        shaped_array("values['K']", values["K"], (m, n))
    need = ["inv_rho54"] + (["x", "rho_bound"] if kind == "rcmhhc" else []) + (["ck"] if with_56 else [])
    for key in need:
        if key not in data:
            raise ParameterError(f"data is missing {key!r} (needed: {need})")
    _nonneg("data['inv_rho54']", data["inv_rho54"])
    if kind == "rcmhhc":
        _check_x_magnitude(check_state(data["x"], "data['x']", n=n), "data['x']")
        _nonneg("data['rho_bound']", data["rho_bound"])
    if with_56:
        _nonneg("data['ck']", data["ck"])


def verify(
    dmodel: Any,
    values: Mapping[str, Any],
    *,
    kind: str,
    form: str,
    with_56: bool,
    data: Mapping[str, Any],
    rho_f: float | None = None,
    n_grid: int = 5,
    engine: str = "rust",
) -> Verification:
    """Check a candidate (physical coordinates) as required before it may be applied.

    1. Every LMI of :func:`lmi_blocks` evaluated at the numbers: λ_min >= -1e-7·‖M‖₂, in the
       physical coordinates and again after the congruence with chol(N); N ≻ 0, T_c > 0 (and V_c > 0
       in the paper form); for RCMHHC ρ <= ρ_f(1+σ) (60) and, directly, x'N⁻¹x <= ρ (55), <= c_k (56).
    2. Schur stability on the 2**nd LFT vertices (eq. 28) and, where the system carries a
       continuous model (``dmodel.continuous is not None``), on the exact discretisation at the δ
       points of :func:`exact_points` (the vertices and a grid); without one the exact check is
       skipped and recorded so (``Verification.exact_checked`` False, ``rho_exact`` NaN).
    3. RCHC only: the ellipsoid bound on |z∞,i| <= 1 (with 1e-6 relative slack).

    Parameters
    ----------
    dmodel : discrete LFT system
        The twelve matrices of eq. (27) (n states, m inputs, nw disturbances, nd uncertainty
        channels, nz outputs z2, ni constrained outputs), ``continuous`` and, where that is not
        None, ``exact_discrete``.
    values : mapping
        The candidate: N (n, n), R (m, n), lam2, tc (nd,), vc (ni, nd) [paper form], rho
        [RCMHHC], K (m, n) [optional: R N⁻¹ if absent].
    kind : {"rchc", "rcmhhc"}
        The problem: (51) or (59).
    form : {"reduced", "paper"}
        The form of (54)/(56).
    with_56 : bool
        Whether (56) is included.
    data : mapping
        The problem data: inv_rho54 and, for RCMHHC, x (n,), rho_bound (ρ_f(1+σ)), ck [with (56)].
    rho_f : float, optional
        RCHC: the ellipsoid level of the bound (required).
    n_grid : int
        Grid values per δ axis of the exact check (:func:`exact_points`: for nd <= 2 the full
        n_grid**nd grid, for nd >= 3 the axis points), 0 <= n_grid <= 100.
    engine : {"rust", "numpy"}
        ``"rust"`` (default): ``fjms._core.LmiVerifier`` (rust/src/verify), one call per candidate,
        the model and its exact discretisations kept per dmodel and n_grid. ``"numpy"``: the
        reference in this module (batched numpy, below). Both give the same :class:`Verification`:
        pass/fail and reasons alike, the numbers to rounding (tests/test_verify_rust.py, on every
        verified candidate of the benches' closed loops). Where the numpy engine raises on a
        candidate it cannot put in N-scaled coordinates (SolverError, or ParameterError on
        overflow), the Rust engine fails the check with a reason instead.

    Returns
    -------
    Verification
        Pass/fail, the reasons of a failure and the checked numbers.

    Raises
    ------
    ParameterError, ShapeError
        Unknown kind/form/engine, a missing or malformed entry of ``values`` or ``data``, RCHC
        without ``rho_f``. Numerical trouble in the candidate (NaN, overflow) is never raised: it
        fails the check.

    Notes
    -----
    Cost (``python3 benches/verify_bench.py``, the 40 per-step answers of the paper scenario, one
    process, CPU time): the Rust engine takes 0.24-0.25 of the numpy engine's time (median of the
    per-candidate ratios; 1.29-1.30 ms against 5.17-5.28 ms at machine load 4.6-5, where the numpy
    engine was measured at 1.0-1.1 ms on a quiet machine). Of a Rust call, about 0.15-0.25 ms
    (at that load) is this function's Python side (argument checks, conversion, the result).
    With the tighter eigenvalue kernels of rust/src/verify/eig/ (trisection with four Sturm
    counts per step, a flat Householder tridiagonalisation, hqr's sweep on row slices) and this
    function's fast paths: 0.176 of the numpy engine's time, 0.98 ms against 5.61 ms at load
    1.8-2.7 (before them 0.236, 1.32 ms against 5.52 ms at load 4-5.7); of a call about 0.1 ms
    is the Python side, most of the Rust time the 29 spectral radii of the Schur checks.
    The numpy engine batches the eigenvalue problems (one ``eigvals`` for the 29 closed loops, one
    ``eigvalsh`` per LMI size for both coordinate sets, evaluated by one stacked
    :func:`lmi_blocks`) and stacks the exact discretisations once per dmodel; its checks,
    tolerances and reasons are those of :mod:`fjms.lmi._verify_loop` (tests/test_lmi.py::
    test_fast_verify_equals_straightforward_loop); ‖M‖₂ is max |λ| of the symmetric M instead of
    its largest singular value (equal up to rounding).
    """
    engine = _check_choice("engine", engine, ENGINES)
    if engine == "rust":
        return _verify_rust(dmodel, values, kind=kind, form=form, with_56=with_56, data=data, rho_f=rho_f,
                            n_grid=n_grid)
    _check_values(values, data, kind=kind, form=form, with_56=with_56, dims=model_dims(dmodel))
    n_grid = _int_at_least("n_grid", n_grid, 0, 100)
    if kind == "rchc":
        rho_f = check_rho_f(rho_f)
    # A candidate of extreme scale (a broken solver answer) must fail the checks, not raise or warn:
    # every test below is written so that NaN/inf fails it.
    with np.errstate(all="ignore"):
        return _verify(dmodel, values, kind=kind, form=form, with_56=with_56, data=data, rho_f=rho_f,
                       n_grid=n_grid)


class _RustEntry(NamedTuple):
    """A :class:`fjms._core.LmiVerifier` and the model arrays it was built from."""

    verifier: Any
    arrays: tuple[np.ndarray, ...]


#: Per discrete model (held weakly) and grid size: its Rust verifier (the model matrices and the
#: stacked exact discretisations copied into Rust once).
_RUST: "weakref.WeakKeyDictionary[Any, dict[int, _RustEntry]]" = weakref.WeakKeyDictionary()

_NAMES = ("Ad", "Bud", "Bwd", "E1d", "F1d", "F2d", "C2d", "D2d", "D2wd", "E2d", "Cinfd", "Dinfd")


def _rust_verifier(dmodel: Any, n_grid: int) -> Any:
    """The cached verifier of ``dmodel`` (rebuilt if any of its twelve arrays was replaced)."""
    try:
        per = _RUST.get(dmodel)
    except TypeError:  # not weakly referenceable / not hashable: no cache, same numbers
        per = None
    hit = None if per is None else per.get(n_grid)
    if hit is not None and all(getattr(dmodel, k, None) is a for k, a in zip(_NAMES, hit.arrays)):
        return hit.verifier
    M = model_matrices(dmodel)  # validates dmodel (the error names the matrix)
    Ad_ex, Bud_ex = _exact_stacks(dmodel, n_grid)
    ver = _core.LmiVerifier(M, np.ascontiguousarray(Ad_ex, dtype=float), np.ascontiguousarray(Bud_ex, dtype=float),
                            X_ABS_MAX)
    try:
        _RUST.setdefault(dmodel, {})[n_grid] = _RustEntry(ver, tuple(getattr(dmodel, k) for k in _NAMES))
    except TypeError:
        pass
    return ver


def _arr(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float64 array for the Rust call: taken as it is when it already is one of
    ``shape``, else converted (and refused) as :func:`fjms._validate.shaped_array` does."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == shape:
        return value
    return shaped_array(name, value, shape)


#: The scalar types taken as they are by :func:`_scalar` (exact types, no subclasses: bool and other
#: subclasses go through the full checks).
_FLOATS = (float, np.float64)


def _scalar(name: str, value: Any) -> float:
    """A real number of the candidate (NaN/inf allowed: they fail the check)."""
    if type(value) in _FLOATS:
        return float(value)
    return float(_arr(name, value, ()))


def _is_mapping(value: Any) -> bool:
    return type(value) is dict or isinstance(value, Mapping)


def _state(name: str, x: Any, n: int) -> np.ndarray:
    """x (n,) (or (n, 1), (1, n)), real; finiteness and magnitude are checked in Rust."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):
        return x
    if isinstance(x, (str, bytes)) or np.iscomplexobj(x):
        raise ParameterError(f"{name} must be a real array of shape ({n},), got {type(x).__name__}")
    try:
        arr = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real array of shape ({n},)") from None
    if arr.shape in ((n, 1), (1, n)):
        arr = arr.reshape(n)
    return arr


def _verify_rust(dmodel: Any, values: Mapping[str, Any], *, kind: str, form: str, with_56: bool,
                 data: Mapping[str, Any], rho_f: float | None, n_grid: int) -> Verification:
    """:func:`verify` by ``fjms._core.LmiVerifier``: the presence of the entries is checked here (the
    messages of :func:`_check_values`), their shapes and ranges in Rust (errors naming
    ``values['N']``, ``data['x']``, ...)."""
    kind, form, with_56 = check_problem(kind, form, with_56)
    for name, mp in (("values", values), ("data", data)):
        if not _is_mapping(mp):
            raise ParameterError(f"{name} must be a mapping, got {type(mp).__name__}")
    need_v = ["N", "R", "lam2", "tc"] + (["vc"] if form == "paper" else []) + (["rho"] if kind == "rcmhhc" else [])
    for key in need_v:
        if key not in values:
            raise ParameterError(f"values is missing {key!r} (needed: {sorted(need_v)})")
    need = ["inv_rho54"] + (["x", "rho_bound"] if kind == "rcmhhc" else []) + (["ck"] if with_56 else [])
    for key in need:
        if key not in data:
            raise ParameterError(f"data is missing {key!r} (needed: {need})")
    n_grid = _int_at_least("n_grid", n_grid, 0, 100)
    if kind == "rchc":
        rho_f = check_rho_f(rho_f)
    ver = _rust_verifier(dmodel, n_grid)
    n, nu, _, nq, _, ni = ver.dims
    K = values.get("K")
    rcm = kind == "rcmhhc"
    out = ver.check(
        kind, form, with_56,
        _arr("values['N']", values["N"], (n, n)),
        _arr("values['R']", values["R"], (nu, n)),
        _scalar("values['lam2']", values["lam2"]),
        _arr("values['tc']", values["tc"], (nq,)),
        _nonneg("data['inv_rho54']", data["inv_rho54"]),
        vc=_arr("values['vc']", values["vc"], (ni, nq)) if form == "paper" else None,
        rho=_scalar("values['rho']", values["rho"]) if rcm else None,
        k=None if K is None else _arr("values['K']", K, (nu, n)),
        x=_state("data['x']", data["x"], n) if rcm else None,
        rho_bound=_nonneg("data['rho_bound']", data["rho_bound"]) if rcm else None,
        ck=_nonneg("data['ck']", data["ck"]) if with_56 else None,
        rho_f=rho_f,
    )
    passed, min_eig, min_eig_scaled, keys, rels, rho_lft, rho_exact, zinf, reasons = out
    n_exact = ver.n_exact
    if n_exact == 0:  # nothing checked (no continuous model): no radius, not a radius of 0
        rho_exact = float("nan")
    return Verification(passed=passed, min_eig=min_eig, min_eig_scaled=min_eig_scaled,
                        lmi_min_eig=dict(zip(keys, rels)), rho_lft=rho_lft, rho_exact=rho_exact, zinf_bound=zinf,
                        reasons=tuple(reasons), exact_checked=n_exact > 0, exact_points=n_exact)


def _verify(dmodel: Any, values: Mapping[str, Any], *, kind: str, form: str, with_56: bool,
            data: Mapping[str, Any], rho_f: float | None, n_grid: int) -> Verification:
    reasons: list[str] = []
    v = dict(values)
    v.update({k: data[k] for k in ("inv_rho54", "x", "ck") if k in data})
    N = 0.5 * (np.asarray(v["N"]) + np.asarray(v["N"]).T)
    v["N"] = N
    M = model_matrices(dmodel)
    n_pd = True
    try:
        np.linalg.cholesky(N)
    except np.linalg.LinAlgError:
        n_pd = False
        reasons.append("N not positive definite")
    if np.any(np.asarray(v["tc"]) <= 0.0):
        reasons.append("T_c not positive")
    if form == "paper" and np.any(np.asarray(v["vc"]) <= 0.0):
        reasons.append("V_c not positive")
    sets: list[tuple[Mapping[str, np.ndarray], Mapping[str, Any]]] = [(M, v)]
    if n_pd and np.all(np.isfinite(N)):
        # The same LMIs after the congruence x = L x̃, L = chol(N) (Ñ = I): congruence preserves
        # inertia, and in these coordinates the relative test is not blunted by N's spread.
        # L, s of Coordinates.from_N(N, M) and inv(L), without re-validating M and N. (from_N's last
        # check, cond₁(L) <= 1e14, cannot fail here: the eigenvalue floor 1e-12 bounds cond₂(N) by
        # 1e12, so cond₁(L) <= 8·1e6.)
        L, Li, s = _factor_N(N, M["E1d"], M["F1d"])
        c = _Scaling(L, s)
        vs = dict(v)
        vs["N"] = Li @ N @ Li.T
        vs["R"] = np.asarray(v["R"]) @ Li.T
        vs["tc"] = np.asarray(v["tc"]) / c.s**2
        if "vc" in v:
            vs["vc"] = np.asarray(v["vc"]) / (c.s**2)[None, :]
        if "x" in v:
            vs["x"] = Li @ np.asarray(v["x"], dtype=float)
        sets.append((_transform_checked(M, c, Li), vs))
    results = _lmi_min_eigs(sets, kind=kind, form=form, with_56=with_56)
    per, worst = results[0]
    for key, rel in per.items():
        if not rel >= -MIN_EIG_REL_TOL:
            reasons.append(f"LMI ({key}) min eig/norm = {rel:.3e} < -{MIN_EIG_REL_TOL:g}")
    worst_scaled = -np.inf
    if len(results) > 1:
        per_s, worst_scaled = results[1]
        for key, rel in per_s.items():
            if not rel >= -MIN_EIG_REL_TOL:
                reasons.append(f"LMI ({key}) in N-scaled coordinates: min eig/norm = {rel:.3e}")
    if kind == "rcmhhc":
        rb = float(data["rho_bound"])
        rho = float(v["rho"])
        if not rho <= rb * (1.0 + 1e-9):
            reasons.append(f"rho = {rho:.6g} > rho_f(1+sigma) = {rb:.6g} (60)")
        if n_pd:
            x = np.asarray(v["x"], dtype=float)
            xNx = float(x @ np.linalg.solve(N, x))
            slack = 1e-9 * rb  # absolute slack on the scale of the ρ bound (interior-point answers at x = 0)
            if not xNx <= rho + 1e-6 * max(abs(rho), xNx) + slack:
                reasons.append(f"(55): x'N^-1x = {xNx:.6g} > rho = {rho:.6g}")
            if with_56 and not xNx <= float(v["ck"]) * (1.0 + 1e-6) + slack:
                reasons.append(f"(56): x'N^-1x = {xNx:.6g} > c_k = {float(v['ck']):.6g}")
    K = v.get("K")
    d = dims_of(M)
    if K is None:
        K = np.linalg.solve(N, np.asarray(v["R"]).T).T if n_pd else np.full((d.m, d.n), np.nan)
    zb = None
    n_exact = _exact_stacks(dmodel, n_grid)[0].shape[0]
    if np.all(np.isfinite(K)):
        r_lft, r_ex = _schur_radii(dmodel, M, np.asarray(K, dtype=float), n_grid)
        if not r_lft < SCHUR_TOL:
            reasons.append(f"LFT closed loop not Schur stable at a δ vertex (spectral radius {r_lft:.9f})")
        if n_exact and not r_ex < SCHUR_TOL:
            reasons.append(f"exact-ZOH closed loop not Schur stable on the δ grid (spectral radius {r_ex:.9f})")
        if kind == "rchc":
            zb = _ellipsoid_bounds(M, N, np.asarray(K, dtype=float), float(rho_f))  # a NaN N fails, never raises
            if np.any(zb > 1.0 + 1e-6):
                reasons.append(f"ellipsoid bound max|z_inf| = {zb.max():.6g} > 1")
    else:
        r_lft, r_ex = np.inf, (np.inf if n_exact else np.nan)
        reasons.append("gain not finite")
    return Verification(
        passed=not reasons,
        min_eig=float(worst),
        min_eig_scaled=float(worst_scaled),
        lmi_min_eig=per,
        rho_lft=float(r_lft),
        rho_exact=float(r_ex),
        zinf_bound=zb,
        reasons=tuple(reasons),
        exact_checked=n_exact > 0,
        exact_points=int(n_exact),
    )
