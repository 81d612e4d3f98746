"""Verification of a candidate answer: :func:`verify` (Rust by default, numpy as the reference) and its parts.

The public face of the verification: owns :func:`verify`, :data:`ENGINES` and the numpy reference
engine (:func:`schur_checks`, :func:`ellipsoid_bounds`, the LMI and positivity checks of
``engine="numpy"``), and re-exports, unchanged, :class:`Verification`, the tolerances
:data:`MIN_EIG_REL_TOL`, :data:`SCHUR_TOL` and the δ points :func:`delta_vertices`,
:func:`exact_points` of :mod:`fjms.lmi._verify_common` (shared by both engines) and the Rust-engine
wrapper of :mod:`fjms.lmi._verify_rust` (``_verify_rust``, ``_rust_verifier``, ...), so every name
is importable from here as before. The numpy engine evaluates the LMIs through the numpy side of
:func:`fjms.lmi.lmi_blocks`; the Rust engine (``rust/src/verify``, ``fjms._core.LmiVerifier``, the
default) runs the same checks with the same tolerances on its transcription of those LMIs
(tests/test_verify_rust.py compares the blocks and every reported number on the benches' steps).
Neither shares code with any solver: this module and the two above must not import
:mod:`.backends`, :mod:`.conic_form`, cvxpy or a solver, nor the staged solve; the Rust module
does not use ``crate::conic``.
"""

from __future__ import annotations

from typing import Any, Mapping, NamedTuple

import numpy as np

from .. import _core  # noqa: F401  (re-exported: a name of this module before the split)
from ..errors import ParameterError
from .._validate import finite_array, shaped_array
from .checks import (X_ABS_MAX, Dims, _check_choice, _check_x_magnitude, _int_at_least, _nonneg,  # noqa: F401
                     check_rho_f, check_state, check_problem, dims_of, has_exact, model_dims, model_matrices)
from .coordinates import _factor_N, _transform
from ._stacked import _lmi_min_eigs
# What both engines share, and the Rust engine's wrapper: defined there, importable from here.
from ._verify_common import (MIN_EIG_REL_TOL, SCHUR_TOL, _EXACT_STACKS, Verification, _delta_points,  # noqa: F401
                             _distinct, _exact_stacks, delta_vertices, exact_points)
from ._verify_rust import (_FLOATS, _NAMES, _RUST, _RustEntry, _arr, _is_mapping, _rust_verifier,  # noqa: F401
                           _scalar, _state, _verify_rust)

#: The engines of :func:`verify`: ``"rust"`` (``fjms._core.LmiVerifier``, the default) and
#: ``"numpy"`` (this module's reference implementation).
ENGINES: tuple[str, ...] = ("rust", "numpy")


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
