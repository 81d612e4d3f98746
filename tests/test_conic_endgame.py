"""The robust end game of ``fjms.conic`` (issue 15, items 2 and 6), tested from outside.

Written independently of the solver: every expected value comes from the construction of the
problem (an optimum or a certificate planted first, the data built around it), from numpy, or from
CVXOPT (through cvxpy, the project's reference backend) — never from ``fjms.conic`` itself.

Statuses (Clarabel's meaning): ``optimal``; ``almost_optimal``, ``almost_primal_infeasible``,
``almost_dual_infeasible`` (reduced accuracy: ``reduced_tol_*``); ``primal_infeasible``,
``dual_infeasible``; ``max_iterations``, ``max_time``, ``numerical_error``. Problem form:
``min qᵀx s.t. A x + s = b, s ∈ K``, ``K`` = orthant × PSD cones, PSD blocks as Clarabel's triangle
(upper triangle column by column, off-diagonals × √2 = numpy's ``M[np.tril_indices(k)]``).

1. The scale family: an LP with ``Σx ≥ 10^k``, a planted SDP with ``b × 10^k``, ``min 10^k (x1 +
   x2)`` over ``x ≥ 0``, and copies of planted problems with ``q``, ``b`` or one column of
   ``(q, A)`` scaled by ``10^k``. ``|k| ≤ 10``: ``optimal`` and the *unscaled* objective equal to
   the planted one to ``REL_TOL·|f*| + ABS_TOL`` (and the unscaled point feasible); any ``k`` up to
   100: never an infeasibility claim (nor its ``almost_`` variant) on these feasible bounded problems.
2. Planted optima without strict complementarity (``rank S* + rank Z* < k`` in every PSD block and
   orthant entries with ``s*_i = z*_i = 0``), PSD orders 3…12, one or two blocks plus an orthant;
   nearly infeasible ones (a Farkas direction ``z0 ∈ int K`` with ``Aᵀz0 = 0``, ``bᵀz0 = ε > 0``)
   and nearly unbounded ones (``A x0 = −s0``, ``s0 ∈ int K``, ``qᵀx0 = ε > 0``): ``optimal`` or
   ``almost_optimal``, objective within 1e-6 of the planted one, never another status.
3. Infeasible and unbounded problems (also scaled by ``10^±k``, and with certificates on the cone's
   boundary): never a feasibility claim, and a returned certificate is one (checked here in numpy:
   ``Aᵀz ≈ 0``, ``bᵀz < 0``, eigenvalues of ``z``'s blocks ≥ 0; ``Ax + s ≈ 0``, ``s ∈ K``, ``qᵀx < 0``).
4. The controller's per-step SDPs (reduced form, eq. 59) in identity coordinates and under diagonal
   state scalings ``x = L x̃``, ``L`` diagonal with entries in 1e-3…1e3 (an exact congruence: the
   optimum is the same), on states of ``benches/data/sdp_states.csv``: no ``numerical_error``, the
   objective within 5e-6 (relative) of CVXOPT's (through cvxpy, in identity coordinates; where
   CVXOPT fails there, the project's staged CVXOPT reference path, verified); and every one of
   them ``optimal`` with no end-game exit.
5. The late-sample reproducer of issue 10 (``benches/campaign_bench.py``'s moving-horizon campaign,
   case 0, seed 1): no step needs the CVXOPT retry.

Several of these fail on the solver of Dec 2026 before the end game lands (that is issue 15); they
are meant to, and are not marked xfail.
"""

from __future__ import annotations

import csv
import functools
import math
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from cone_algebra import (blocks, cone_min, cone_rows, cone_violation, interior_point, ninf,  # noqa: F401
                          rand_orth, smat, svec)
from fjms import conic

SQRT2 = math.sqrt(2.0)
SEED = 20261217
ROOT = Path(__file__).resolve().parent.parent

FEASIBLE_OK = ("optimal", "almost_optimal")
INFEASIBILITY_CLAIMS = ("primal_infeasible", "dual_infeasible",
                        "almost_primal_infeasible", "almost_dual_infeasible")
PRIMAL_INF = ("primal_infeasible", "almost_primal_infeasible")
DUAL_INF = ("dual_infeasible", "almost_dual_infeasible")

#: Objective agreement of item 1, in the unscaled problem (which is O(1)): |f − f*| ≤ REL·|f*| + ABS.
#: ABS is 10× the default tol_gap_abs (1e-8): a scale-invariant solver meets it whatever 10^k was.
REL_TOL = 1e-6
ABS_TOL = 1e-7
#: Unscaled primal residual ‖A x + s − b‖∞ / max(1, ‖b‖∞ + ‖x‖∞ + ‖s‖∞) of an "optimal" answer (item 1).
FEAS_TOL = 1e-6
K_SMALL = list(range(-10, 11))
K_LARGE = [-100, -50, -30, -20, -15, 15, 20, 30, 50, 100]


# --------------------------------------------------------------------------------------------
# cone algebra (numpy only)


def test_svec_convention():
    """svec is Clarabel's layout (checked on a 3×3 by hand) and ⟨svec X, svec Y⟩ = tr(XY)."""
    M = np.array([[1.0, 2.0, 4.0], [2.0, 3.0, 5.0], [4.0, 5.0, 6.0]])
    np.testing.assert_allclose(svec(M), [1.0, 2.0 * SQRT2, 3.0, 4.0 * SQRT2, 5.0 * SQRT2, 6.0])
    rng = np.random.default_rng(0)
    X, Y = rng.standard_normal((2, 5, 5))
    X, Y = X + X.T, Y + Y.T
    assert abs(svec(X) @ svec(Y) - np.trace(X @ Y)) <= 1e-12 * 100
    np.testing.assert_allclose(smat(svec(X), 5), X, atol=1e-14)


def solve(q, A, b, cones, **settings) -> conic.ConicSolution:
    return conic.solve(np.asarray(q, float), sp.csc_matrix(A), np.asarray(b, float), cones, **settings)


def describe(r: conic.ConicSolution) -> str:
    return (f"status={r.status} reason={r.reason!r} it={r.iterations} pobj={r.pobj:.9g} dobj={r.dobj:.9g} "
            f"gap_rel={r.gap_rel:.1e} res=({r.res_primal:.1e}, {r.res_dual:.1e}) tau={r.tau:.1e} kappa={r.kappa:.1e}")


# --------------------------------------------------------------------------------------------
# planted problems


def complementary_pair(rng, kind: str, k: int, deficit: int = 0):
    """``(s, z, w_s, w_z)`` of one cone block: ``sᵀz = 0`` with ``deficit`` directions (at most
    ``k − 1``) where both vanish (0: strictly complementary); ``w_z`` is positive exactly on the
    complement of ``s``'s range (``w_zᵀs = 0``), ``w_s`` on the complement of ``z``'s."""
    deficit = min(deficit, k - 1)
    if kind == "l":
        lab = rng.permutation(np.r_[np.zeros(deficit, int), rng.integers(1, 3, k - deficit)])
        s = np.where(lab == 1, rng.uniform(0.5, 2.0, k), 0.0)
        z = np.where(lab == 2, rng.uniform(0.5, 2.0, k), 0.0)
        w_s = np.where(lab != 2, rng.uniform(0.5, 2.0, k), 0.0)
        w_z = np.where(lab != 1, rng.uniform(0.5, 2.0, k), 0.0)
        return s, z, w_s, w_z
    U = rand_orth(rng, k)
    r_s = int(rng.integers(0, k - deficit + 1))
    r_z = k - deficit - r_s
    sig = np.r_[rng.uniform(0.5, 2.0, r_s), np.zeros(k - r_s)]
    zet = np.r_[np.zeros(r_s), rng.uniform(0.5, 2.0, r_z), np.zeros(deficit)]
    ws = np.r_[rng.uniform(0.5, 2.0, r_s), np.zeros(r_z), rng.uniform(0.5, 2.0, deficit)]
    wz = np.r_[np.zeros(r_s), rng.uniform(0.5, 2.0, k - r_s)]
    return tuple(svec(U @ np.diag(d) @ U.T) for d in (sig, zet, ws, wz))


def complementary(rng, cones, deficit: int, faces: bool = False):
    """``(s*, z*)`` over all blocks, both non-zero (and ``(w_s, w_z)`` when ``faces``)."""
    while True:
        parts = [complementary_pair(rng, kind, k, deficit) for kind, k in cones]
        s, z, ws, wz = (np.concatenate([p[i] for p in parts]) for i in range(4))
        if np.any(s) and np.any(z):
            return (s, z, ws, wz) if faces else (s, z)


def unit(cones) -> np.ndarray:
    """The identity of K (ones, identity matrices)."""
    return np.concatenate([np.ones(n) if kind == "l" else svec(np.eye(n)) for kind, n in cones])


def planted(seed, orders=(3, 4), n_lin: int = 4, deficit: int = 0, n_var: int | None = None):
    """``(q, A, b, cones, x*, s*, z*)``: a primal–dual optimum planted first (``q = −Aᵀz*``,
    ``b = A x* + s*``), so the optimal value is ``qᵀx* = −bᵀz*``."""
    rng = np.random.default_rng(seed)
    cones = [("l", n_lin)] + [("s", int(k)) for k in orders]
    m = cone_rows(cones)
    n = n_var if n_var is not None else int(rng.integers(max(2, m // 4), max(3, m // 2) + 1))
    A = rng.standard_normal((m, n))
    s_star, z_star = complementary(rng, cones, deficit)
    x_star = rng.standard_normal(n)
    return -A.T @ z_star, A, A @ x_star + s_star, cones, x_star, s_star, z_star


def nearly_infeasible(seed, eps: float, orders=(4,), n_lin: int = 3, deficit: int = 0, thin: bool = False):
    """Feasible, optimum planted, but ``z0 ∈ int K`` with ``Aᵀz0 = 0`` and ``bᵀz0 = ε``: every feasible
    ``s`` has ``z0ᵀs = ε``, and ``b − 2ε z0/‖z0‖²`` is infeasible. ``thin=False``: ``z0`` random
    interior and ``s*`` of size ε; ``thin=True``: ``s*`` of size 1 and ``z0 = w + δ e`` with ``w`` on
    the face complementary to ``s*`` (the feasible set is a slab of width ~ε along ``w``)."""
    rng = np.random.default_rng(seed)
    cones = [("l", n_lin)] + [("s", int(k)) for k in orders]
    m = cone_rows(cones)
    n = max(2, m // 3)
    s_star, z_star, _, w_z = complementary(rng, cones, deficit, faces=True)
    if thin:
        z0 = w_z + (eps / float(unit(cones) @ s_star)) * unit(cones)
    else:
        z0 = interior_point(rng, cones)
        s_star = s_star * (eps / float(z0 @ s_star))
    A = rng.standard_normal((m, n))
    A = A - np.outer(z0, z0 @ A) / (z0 @ z0)
    x_star = rng.standard_normal(n)
    return -A.T @ z_star, A, A @ x_star + s_star, cones, x_star, s_star, z_star, z0


def nearly_unbounded(seed, eps: float, orders=(4,), n_lin: int = 3, deficit: int = 0, thin: bool = False):
    """Bounded, optimum planted, but ``A x0 = −s0`` with ``s0 ∈ int K`` and ``qᵀx0 = ε``: every dual
    feasible ``z`` has ``zᵀs0 = ε``, and ``q − 2ε x0/‖x0‖²`` is unbounded. ``thin``: as in
    :func:`nearly_infeasible` with the roles of ``s`` and ``z`` exchanged."""
    rng = np.random.default_rng(seed)
    cones = [("l", n_lin)] + [("s", int(k)) for k in orders]
    m = cone_rows(cones)
    n = max(2, m // 3)
    s_star, z_star, w_s, _ = complementary(rng, cones, deficit, faces=True)
    if thin:
        s0 = w_s + (eps / float(unit(cones) @ z_star)) * unit(cones)
    else:
        s0 = interior_point(rng, cones)
        z_star = z_star * (eps / float(z_star @ s0))
    x0 = rng.standard_normal(n)
    A = rng.standard_normal((m, n))
    A = A - np.outer(A @ x0 + s0, x0) / (x0 @ x0)
    x_star = rng.standard_normal(n)
    return -A.T @ z_star, A, A @ x_star + s_star, cones, x_star, s_star, z_star, x0


def check_planted(q, A, b, cones, x, s, z, tol: float = 1e-11) -> None:
    """The construction itself: KKT of (x, s, z) exactly (to rounding)."""
    scale = 1.0 + ninf(A) * ninf(x) + ninf(s) + ninf(z) * ninf(A)
    assert ninf(A @ x + s - b) <= tol * scale
    assert ninf(A.T @ z + q) <= tol * scale
    assert abs(float(s @ z)) <= tol * scale * max(1.0, ninf(s) * ninf(z))
    assert cone_min(s, cones) >= -tol * scale and cone_min(z, cones) >= -tol * scale


# --------------------------------------------------------------------------------------------
# 1. the scale family


def lp_sum(k: int):
    """min 3x1 + x2 + 2x3 s.t. x ≥ 0, x1 + x2 + x3 ≥ 10^k: optimum 10^k at x = (0, 10^k, 0)."""
    c = np.array([3.0, 1.0, 2.0])
    A = np.vstack([-np.eye(3), -np.ones((1, 3))])
    b = np.r_[np.zeros(3), -(10.0 ** k)]
    return c, A, b, [("l", 4)]


def cost_scaled(k: int):
    """min 10^k (x1 + x2) s.t. x ≥ 0: optimum 0 at x = 0."""
    return np.full(2, 10.0 ** k), -np.eye(2), np.zeros(2), [("l", 2)]


COPY_SEEDS = [(SEED, 1, i) for i in range(3)]
COPY_ORDERS = [(3,), (3, 4), (5,)]


def base_copy(i: int):
    return planted(COPY_SEEDS[i], orders=COPY_ORDERS[i], n_lin=3)


def scaled_copy(i: int, what: str, k: int):
    """A copy of :func:`base_copy` and the map back: ``(q, A, b, cones, f*, unscale)`` where
    ``unscale(x, s) -> (x_u, s_u, f_u)`` is the point and objective of the original problem."""
    q, A, b, cones, x_star, s_star, z_star = base_copy(i)
    f_star = float(q @ x_star)
    t = 10.0 ** k
    if what == "q":  # x* unchanged, z* × t, objective × t
        return q * t, A, b, cones, f_star, lambda x, s: (x, s, float(q @ x))
    if what == "b":  # x*, s* × t, z* unchanged, objective × t
        return q, A, b * t, cones, f_star, lambda x, s: (x / t, s / t, float(q @ x) / t)
    j = 0 if what == "col0" else A.shape[1] - 1  # column j of (q, A) × t: x_j = t x̃_j
    D = np.ones(A.shape[1])
    D[j] = t
    return q * D, A * D, b, cones, f_star, lambda x, s: (x * D, s, float(q @ (x * D)))


def unscaled_residual(A, b, x, s) -> float:
    return ninf(A @ x + s - b) / max(1.0, ninf(b) + ninf(x) + ninf(s))


FAMILIES = ["lp_sum", "cost", "sdp_b0", "sdp_b1"] + \
    [f"copy{i}_{w}" for i in range(3) for w in ("q", "b", "col0", "colN")]


def family(name: str, k: int):
    """``(q, A, b, cones, f*, unscale, A0, b0)``: the scaled problem, the known optimum of the unscaled
    one, the map back, and the unscaled data (for the residual)."""
    t = 10.0 ** k
    if name == "lp_sum":
        q, A, b, cones = lp_sum(k)
        return q, A, b, cones, 1.0, lambda x, s: (x / t, s / t, float(q @ x) / t), A, b / t
    if name == "cost":
        q, A, b, cones = cost_scaled(k)
        return q, A, b, cones, 0.0, lambda x, s: (x, s, float(np.sum(x))), A, b
    if name.startswith("sdp_b"):
        q, A, b, cones, x_star, *_ = planted((SEED, 2, int(name[-1])), orders=(4, 3), n_lin=2)
        return q, A, b * t, cones, float(q @ x_star), lambda x, s: (x / t, s / t, float(q @ x) / t), A, b
    i, what = int(name[4]), name.split("_")[1]
    q0, A0, b0, *_ = base_copy(i)
    q, A, b, cones, f_star, unscale = scaled_copy(i, what, k)
    return q, A, b, cones, f_star, unscale, A0, b0


def test_scale_family_construction():
    """The planted copies are KKT points (the construction, not the solver)."""
    for i in range(3):
        check_planted(*base_copy(i))
    for s in range(2):
        check_planted(*planted((SEED, 2, s), orders=(4, 3), n_lin=2))


@functools.lru_cache(maxsize=None)
def family_solution(name: str, k: int) -> conic.ConicSolution:
    """One solve per (family, k), shared by the tests of item 1."""
    q, A, b, cones, *_ = family(name, k)
    return solve(q, A, b, cones)


@np.errstate(all="ignore")
def family_failure(name: str, k: int) -> str | None:
    """Why the answer to ``family(name, k)`` is not the known optimum (None: it is)."""
    q, A, b, cones, f_star, unscale, A0, b0 = family(name, k)
    r = family_solution(name, k)
    if r.status != "optimal":
        return f"k={k}: {describe(r)}"
    if not (np.all(np.isfinite(r.x)) and np.all(np.isfinite(r.s))):
        return f"k={k}: non-finite point; {describe(r)}"
    x_u, s_u, f_u = unscale(r.x, r.s)
    if not abs(f_u - f_star) <= REL_TOL * abs(f_star) + ABS_TOL:
        return f"k={k}: unscaled objective {f_u:.9g}, known optimum {f_star:.9g}; {describe(r)}"
    res = unscaled_residual(A0, b0, x_u, s_u)
    if not res <= FEAS_TOL:
        return f"k={k}: unscaled primal residual {res:.1e}; {describe(r)}"
    if not cone_min(s_u, cones) >= -FEAS_TOL * max(1.0, ninf(s_u)):
        return f"k={k}: s not in K"
    return None


@pytest.mark.parametrize("name", FAMILIES)
def test_scale_family_optimal(name):
    """|k| ≤ 10: ``optimal``, the unscaled objective at the known optimum, the unscaled point feasible."""
    bad = [msg for k in K_SMALL if (msg := family_failure(name, k)) is not None]
    assert not bad, f"{name}: {len(bad)} of {len(K_SMALL)} scalings wrong:\n" + "\n".join(bad)


@pytest.mark.parametrize("name", FAMILIES)
def test_scale_family_no_infeasibility_claim(name):
    """Any k up to 100: a feasible bounded problem is never called (almost) primal or dual infeasible."""
    bad = []
    for k in K_SMALL + K_LARGE:
        r = family_solution(name, k)
        assert r.status in conic.STATUSES or r.status.startswith("almost_"), r.status
        if r.status in INFEASIBILITY_CLAIMS:
            bad.append(f"k={k}: {describe(r)}")
    assert not bad, f"{name}: infeasibility claimed on a feasible bounded problem:\n" + "\n".join(bad)


@pytest.mark.parametrize("name", FAMILIES)
def test_scale_family_same_status_and_answer(name):
    """A problem and its copies scaled by 10^k, |k| ≤ 10, give the same status and the same
    unscaled objective as the unscaled problem (issue 15 item 2: equilibration, normalisation)."""
    r0 = family_solution(name, 0)
    f0 = family(name, 0)[5](r0.x, r0.s)[2]
    bad = []
    for k in K_SMALL:
        r = family_solution(name, k)
        f = family(name, k)[5](r.x, r.s)[2]
        if r.status != r0.status or not abs(f - f0) <= REL_TOL * abs(f0) + ABS_TOL:
            bad.append(f"k={k}: {r.status}, unscaled objective {f:.9g}")
    assert not bad, f"{name}: at k=0 {r0.status}, unscaled objective {f0:.9g}; differs at\n" + "\n".join(bad)


# --------------------------------------------------------------------------------------------
# 2. no strict complementarity; nearly infeasible, nearly unbounded

#: (PSD orders, orthant size, deficit = dimensions where both s* and z* vanish, per block)
DEGENERATE = [((n,), 4, d) for n in range(3, 13) for d in sorted({1, n // 2, n - 1})] + \
    [((n, max(2, n - 3)), 3, d) for n in range(4, 13, 2) for d in (1, n // 2)]
OBJ_TOL_2 = 1e-6


def check_feasible_answer(r, q, A, b, cones, f_star, label: str) -> None:
    assert r.status in FEASIBLE_OK, f"{label}: {describe(r)}"
    x, s, z = r.x, r.s, r.z
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(s)) and np.all(np.isfinite(z)), label
    f = float(q @ x)
    assert abs(f - f_star) <= OBJ_TOL_2 * max(1.0, abs(f_star)), \
        f"{label}: objective {f!r}, planted {f_star!r} (diff {f - f_star:.2e}); {describe(r)}"
    # the point itself (independent of the solver's own residuals); reduced accuracy allowed for almost_
    tol = 1e-6 if r.status == "optimal" else 1e-3
    assert unscaled_residual(A, b, x, s) <= tol, f"{label}: primal residual; {describe(r)}"
    assert cone_min(s, cones) >= -tol * max(1.0, ninf(s)), f"{label}: s not in K"


@pytest.mark.parametrize("idx", range(len(DEGENERATE)))
def test_no_strict_complementarity(idx):
    orders, n_lin, deficit = DEGENERATE[idx]
    q, A, b, cones, x_star, s_star, z_star = planted((SEED, 3, idx), orders=orders, n_lin=n_lin, deficit=deficit)
    check_planted(q, A, b, cones, x_star, s_star, z_star)
    r = solve(q, A, b, cones)
    check_feasible_answer(r, q, A, b, cones, float(q @ x_star), f"orders={orders} deficit={deficit}")


NEAR = [(eps, orders, d, thin) for thin in (False, True) for eps in (1e-3, 1e-5, 1e-7)
        for orders in ((4,), (6, 3)) for d in (0, 1)]


@pytest.mark.parametrize("idx", range(len(NEAR)))
def test_nearly_infeasible(idx):
    eps, orders, deficit, thin = NEAR[idx]
    q, A, b, cones, x_star, s_star, z_star, z0 = nearly_infeasible((SEED, 4, idx), eps, orders, deficit=deficit,
                                                                   thin=thin)
    check_planted(q, A, b, cones, x_star, s_star, z_star)
    assert cone_min(z0, cones) > 0 and ninf(A.T @ z0) <= 1e-12 * ninf(z0) * ninf(A) * A.shape[0]
    assert abs(float(b @ z0) - eps) <= 1e-9 * ninf(b) * ninf(z0) * A.shape[0]
    r = solve(q, A, b, cones)
    label = f"eps={eps} orders={orders} deficit={deficit} thin={thin}"
    check_feasible_answer(r, q, A, b, cones, float(q @ x_star), label)


@pytest.mark.parametrize("idx", range(len(NEAR)))
def test_nearly_unbounded(idx):
    eps, orders, deficit, thin = NEAR[idx]
    q, A, b, cones, x_star, s_star, z_star, x0 = nearly_unbounded((SEED, 5, idx), eps, orders, deficit=deficit,
                                                                  thin=thin)
    check_planted(q, A, b, cones, x_star, s_star, z_star)
    assert abs(float(q @ x0) - eps) <= 1e-9 * max(1.0, ninf(q) * ninf(x0)) * A.shape[1]
    r = solve(q, A, b, cones)
    label = f"eps={eps} orders={orders} deficit={deficit} thin={thin}"
    check_feasible_answer(r, q, A, b, cones, float(q @ x_star), label)


# --------------------------------------------------------------------------------------------
# 3. infeasible and unbounded problems: never a feasibility claim; certificates that certify

#: Certificate tolerances, homogeneous (a certificate times any t > 0 is one, and so is one of the
#: problem with b, q or A scaled): ‖Aᵀz‖∞ ≤ tol·‖A‖max·‖z‖∞ and λmin(z) ≥ −tol·‖z‖∞ with bᵀz < 0;
#: ‖Ax + s‖∞ ≤ tol·max(‖A‖max·‖x‖∞, ‖s‖∞) and λmin(s) ≥ −tol·‖s‖∞ with qᵀx < 0. "almost_" at the
#: reduced tolerances (reduced_tol_infeas_rel 5e-5) with a margin of 10.
CERT_TOL = {"primal_infeasible": 1e-7, "dual_infeasible": 1e-7,
            "almost_primal_infeasible": 5e-4, "almost_dual_infeasible": 5e-4}


@np.errstate(all="ignore")  # extreme scalings: an overflow is a failed check, never a warning
def check_primal_certificate(r, A, b, cones, label: str) -> None:
    z = np.asarray(r.z, float)
    assert np.all(np.isfinite(z)) and np.any(z), f"{label}: z = {z}"
    bz = float(b @ z)
    assert bz < 0, f"{label}: bᵀz = {bz!r} is not < 0; {describe(r)}"
    tol = CERT_TOL[r.status]
    lhs = ninf(A.T @ z) / (ninf(A) * ninf(z))
    assert lhs <= tol, f"{label}: ‖Aᵀz‖∞/(‖A‖max‖z‖∞) = {lhs:.2e} > {tol:g}; {describe(r)}"
    lo = cone_min(z, cones) / ninf(z)
    assert lo >= -tol, f"{label}: z ∉ K* (smallest eigenvalue / ‖z‖∞ = {lo:.2e}); {describe(r)}"


@np.errstate(all="ignore")
def check_dual_certificate(r, q, A, cones, label: str) -> None:
    x, s = np.asarray(r.x, float), np.asarray(r.s, float)
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(s)) and np.any(x), label
    qx = float(q @ x)
    assert qx < 0, f"{label}: qᵀx = {qx!r} is not < 0; {describe(r)}"
    tol = CERT_TOL[r.status]
    lhs = ninf(A @ x + s) / max(ninf(A) * ninf(x), ninf(s))
    assert lhs <= tol, f"{label}: ‖Ax + s‖∞/max(‖A‖max‖x‖∞, ‖s‖∞) = {lhs:.2e} > {tol:g}; {describe(r)}"
    lo = cone_min(s, cones) / max(ninf(s), 1e-300)
    assert lo >= -tol, f"{label}: s ∉ K (smallest eigenvalue / ‖s‖∞ = {lo:.2e}); {describe(r)}"


def infeasible(seed, boundary: bool, orders=(4, 3), n_lin: int = 3):
    """``(q, A, b, cones, z0)``: ``Aᵀz0 = 0``, ``bᵀz0 = −1``, ``z0 ∈ K`` (interior, or with a zero
    eigenvalue per PSD block and a zero orthant entry when ``boundary``)."""
    rng = np.random.default_rng(seed)
    cones = [("l", n_lin)] + [("s", int(k)) for k in orders]
    m = cone_rows(cones)
    n = int(rng.integers(3, max(4, m // 2)))
    if boundary:
        z0 = np.concatenate([complementary_pair(rng, kind, k, 0)[1] + complementary_pair(rng, kind, k, 0)[1]
                             for kind, k in cones])
    else:
        z0 = interior_point(rng, cones)
    A = rng.standard_normal((m, n))
    A = A - np.outer(z0, z0 @ A) / (z0 @ z0)
    b = rng.standard_normal(m)
    b = b - (b @ z0 + 1.0) / (z0 @ z0) * z0
    return rng.standard_normal(n), A, b, cones, z0


def unbounded(seed, orders=(4, 3), n_lin: int = 3):
    """``(q, A, b, cones, x0)``: ``A x0 = −s0``, ``s0 ∈ int K``, ``qᵀx0 = −1``, ``b`` strictly feasible."""
    rng = np.random.default_rng(seed)
    cones = [("l", n_lin)] + [("s", int(k)) for k in orders]
    m = cone_rows(cones)
    n = int(rng.integers(3, max(4, m // 2)))
    x0 = rng.standard_normal(n)
    s0 = interior_point(rng, cones)
    A = rng.standard_normal((m, n))
    A = A - np.outer(A @ x0 + s0, x0) / (x0 @ x0)
    b = A @ rng.standard_normal(n) + interior_point(rng, cones)
    q = rng.standard_normal(n)
    q = q - (q @ x0 + 1.0) / (x0 @ x0) * x0
    return q, A, b, cones, x0


INF_CASES = [(i, bd, k) for i in range(4) for bd in (False, True) for k in (0, -6, 6)]


@pytest.mark.parametrize("case", INF_CASES, ids=[f"{i}-{'bd' if bd else 'int'}-k{k}" for i, bd, k in INF_CASES])
def test_primal_infeasible(case):
    """Infeasible (b scaled by 10^k keeps the certificate): never a solution or an unboundedness
    claim, and ``primal_infeasible`` / ``almost_primal_infeasible`` with a certificate that holds."""
    i, boundary, k = case
    q, A, b, cones, z0 = infeasible((SEED, 6, i), boundary)
    assert ninf(A.T @ z0) <= 1e-12 * ninf(z0) * ninf(A) * A.shape[0] and cone_min(z0, cones) >= -1e-12
    assert abs(float(b @ z0) + 1.0) <= 1e-12 * A.shape[0] * ninf(b) * ninf(z0)
    b = b * 10.0 ** k
    r = solve(q, A, b, cones)
    label = f"seed {i}, boundary={boundary}, k={k}"
    assert r.status not in FEASIBLE_OK + DUAL_INF, f"{label}: {describe(r)}"
    assert r.status in PRIMAL_INF, f"{label}: {describe(r)}"
    check_primal_certificate(r, A, b, cones, label)


UNB_CASES = [(i, k) for i in range(4) for k in (0, -6, 6)]


@pytest.mark.parametrize("case", UNB_CASES, ids=[f"{i}-k{k}" for i, k in UNB_CASES])
def test_dual_infeasible(case):
    """Unbounded (q scaled by 10^k keeps the certificate): never a solution or an infeasibility
    claim, and ``dual_infeasible`` / ``almost_dual_infeasible`` with a certificate that holds."""
    i, k = case
    q, A, b, cones, x0 = unbounded((SEED, 7, i))
    q = q * 10.0 ** k
    r = solve(q, A, b, cones)
    label = f"seed {i}, k={k}"
    assert r.status not in FEASIBLE_OK + PRIMAL_INF, f"{label}: {describe(r)}"
    assert r.status in DUAL_INF, f"{label}: {describe(r)}"
    check_dual_certificate(r, q, A, cones, label)


def test_certificates_whenever_claimed():
    """Over all problems of items 1–3 (feasible, infeasible, unbounded, scaled): every
    infeasibility claim the solver makes is backed by its returned vectors."""
    claims = []
    for name in FAMILIES:
        for k in K_SMALL + K_LARGE:
            q, A, b, cones, *_ = family(name, k)
            r = family_solution(name, k)
            if r.status in PRIMAL_INF:
                claims.append(f"{name} k={k}")
                check_primal_certificate(r, A, b, cones, f"{name} k={k}")
            elif r.status in DUAL_INF:
                claims.append(f"{name} k={k}")
                check_dual_certificate(r, q, A, cones, f"{name} k={k}")
    problems = []
    for i, bd, k in INF_CASES:
        q, A, b, cones, _ = infeasible((SEED, 6, i), bd)
        problems.append((f"infeasible {i} boundary={bd} k={k}", (q, A, b * 10.0 ** k, cones)))
    for i, k in UNB_CASES:
        q, A, b, cones, _ = unbounded((SEED, 7, i))
        problems.append((f"unbounded {i} k={k}", (q * 10.0 ** k, A, b, cones)))
    for label, (q, A, b, cones) in problems:
        r = solve(q, A, b, cones)
        if r.status in PRIMAL_INF:
            claims.append(label)
            check_primal_certificate(r, A, b, cones, label)
        elif r.status in DUAL_INF:
            claims.append(label)
            check_dual_certificate(r, q, A, cones, label)
    assert claims  # the infeasible and unbounded ones at least


# --------------------------------------------------------------------------------------------
# 4. the controller's per-step SDPs in identity coordinates and under diagonal state scalings

#: (run, k, σ, c_k) of steps of benches/data/sdp_states.csv: σ and c_k = x(k)ᵀH_{k−1}x(k) + h0 − h_{k−1}
#: as the reference controller (RCMHHC(backend="clarabel_direct"), replayed on the committed states
#: the way benches/sdp_bench.py replays them) had them at that step; c_k None at k = 0 (no (56)).
#: The paper run's k = 81 and seed0's k = 10 and 45 have ρ at a bound (ρ_f(1 + σ) or c_k).
STEP_CASES = {
    "paper-0": ("paper", 0, 0.0, None),
    "paper-5": ("paper", 5, 3.995217228968296, 55.23304847074239),
    "paper-149": ("paper", 149, 0.0, 75.10521604554904),
}
STEP_CASES_SLOW = {
    "paper-30": ("paper", 30, 0.0, 40.403233711971616),
    "paper-81": ("paper", 81, 0.0, 101.4874151487395),
    "paper-100": ("paper", 100, 0.0, 76.75244421200723),
    "seed0-10": ("seed0", 10, 4.072650451565837, 50.72650690021296),
    "seed0-45": ("seed0", 45, 0.0, 30.594690463330853),
    "seed1-20": ("seed1", 20, 3.560151142491912, 57.91434008652313),
    "seed1-49": ("seed1", 49, 0.0, 31.94942451300794),
}
#: x = L x̃ with L diagonal: identity, uniform 1e-3 and 1e3, graded 1e-3…1e3 both ways, random log-uniform
STATE_SCALINGS = {
    "identity": np.ones(8),
    "1e-3": np.full(8, 1e-3),
    "1e3": np.full(8, 1e3),
    "graded": np.logspace(-3, 3, 8),
    "graded-rev": np.logspace(3, -3, 8),
    "random": 10.0 ** np.random.default_rng((SEED, 8)).uniform(-3, 3, 8),
}
STEP_REL_TOL = 5e-6


@functools.lru_cache(maxsize=1)
def step_model():
    from fjms import lmi, model
    from fjms.params import Params

    dm = model.lft_model(params=Params(), W=(0.2, 0.2), disturbance="link_rate").discretize(0.01)
    return dm, lmi.model_matrices(dm)


@functools.lru_cache(maxsize=1)
def committed_states() -> dict[tuple[str, int], np.ndarray]:
    out = {}
    with open(ROOT / "benches" / "data" / "sdp_states.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            out[(row["run"], int(row["k"]))] = np.array([float(row[f"x{i}"]) for i in range(8)])
    return out


def step_sdp(case, L_diag: np.ndarray):
    """The reduced-form per-step problem (59) of ``case`` (paper scenario's ρ_f = 10, χ = (0.1, 1),
    paper constraint mode) in the coordinates ``x = diag(L_diag) x̃``, parameters set exactly as
    the staged solve sets them (fjms.lmi.solve._one_stage): model matrices by congruence, x̃ = L⁻¹x."""
    from fjms import lmi

    run, k, sigma, ck = case
    dm, M = step_model()
    coords = lmi.Coordinates(np.diag(L_diag), np.ones(2), "test")
    sdp = lmi.get_sdp("rcmhhc", "reduced", ck is not None)
    x = committed_states()[(run, k)]
    sdp.set_data(lmi.transform_matrices(M, coords), inv_rho54=1.0 / 10.0, x=x / L_diag,
                 rho_bound=10.0 * (1.0 + sigma), ck=ck, chi1=0.1, chi2=1.0)
    return sdp


@functools.lru_cache(maxsize=None)
def cvxopt_reference(key: str) -> float:
    """CVXOPT's optimal value of the step (through cvxpy, ``kktsolver="robust"``, its defaults),
    in identity coordinates; where CVXOPT fails there, the project's reference path (the staged
    ``lmi.solve_rcmhhc(backend="cvxpy", solver="cvxopt")``, re-conditioned and verified). The
    change of coordinates is an exact congruence, so the optimal value is the same."""
    import cvxpy as cp
    from fjms import lmi

    case = {**STEP_CASES, **STEP_CASES_SLOW}[key]
    sdp = step_sdp(case, np.ones(8))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            sdp.problem.solve(solver=cp.CVXOPT, kktsolver="robust")
            if sdp.problem.status == cp.OPTIMAL:
                return float(sdp.problem.value)
        except (cp.error.SolverError, ArithmeticError):
            # CVXOPT's own failure: a SolverError, or a ZeroDivisionError from inside its scaling
            # update (cvxopt/misc.py update_scaling: seed0-10 with cvxpy 1.9.4 / cvxopt 1.3.3)
            pass
    run, k, sigma, ck = case
    dm, _ = step_model()
    sol = lmi.solve_rcmhhc(dm, committed_states()[(run, k)], rho_f=10.0, sigma=sigma, ck=ck, chi1=0.1, chi2=1.0,
                           backend="cvxpy", solver="cvxopt")
    assert sol.accepted, f"{key}: no CVXOPT reference ({sol.status}: {sol.message})"
    return float(sol.objective)


def check_step(key: str) -> None:
    from fjms import lmi

    ref = cvxopt_reference(key)
    case = {**STEP_CASES, **STEP_CASES_SLOW}[key]
    bad = []
    for name, L_diag in STATE_SCALINGS.items():
        cd = lmi.conic_data(step_sdp(case, L_diag))
        r = conic.solve(cd.q, cd.A, cd.b, cd.cones)
        f = float(cd.q @ r.x) + cd.d
        if r.status not in FEASIBLE_OK:
            bad.append(f"{name}: {describe(r)}")
        elif not abs(f - ref) <= STEP_REL_TOL * max(1.0, abs(ref)):
            bad.append(f"{name}: objective {f:.10g}, CVXOPT {ref:.10g} (rel {(f - ref) / abs(ref):.1e}); {describe(r)}")
    assert not bad, f"step {key}, CVXOPT objective {ref:.10g}:\n" + "\n".join(bad)


@pytest.mark.slow
def test_step_reference_is_an_optimum():
    """The reference itself: CVXOPT's value agrees with the project's verified reference path
    (staged, re-conditioned, then lmi.verify) on the first step."""
    from fjms import lmi

    run, k, sigma, ck = STEP_CASES["paper-0"]
    dm, _ = step_model()
    sol = lmi.solve_rcmhhc(dm, committed_states()[(run, k)], rho_f=10.0, sigma=sigma, ck=ck, chi1=0.1, chi2=1.0,
                           backend="cvxpy", solver="cvxopt")
    assert sol.accepted, sol.message
    ref = cvxopt_reference("paper-0")
    assert abs(sol.objective - ref) <= 2e-6 * abs(ref), (sol.objective, ref)


@pytest.mark.parametrize("key", list(STEP_CASES))
def test_step_sdp_scalings(key):
    """No ``numerical_error`` (only optimal / almost_optimal) and CVXOPT's objective to 5e-6, in
    identity coordinates and under each diagonal state scaling."""
    check_step(key)


@pytest.mark.slow
@pytest.mark.parametrize("key", list(STEP_CASES_SLOW))
def test_step_sdp_scalings_more(key):
    check_step(key)


def check_step_converges(key: str) -> None:
    """Every scaling of step ``key`` ends ``optimal`` with no end-game exit (empty ``reason``).
    Before the factor-growth check of ``kkt.rs`` (``FACTOR_GROWTH_LIMIT``), 8 of the 18 cases
    of ``STEP_CASES`` ended ``almost_optimal`` after "affine step length not finite" (a Cholesky
    factor with entries of 1e130 taken as a factorisation), with objectives up to 4.4e-6 from
    CVXOPT's — inside ``STEP_REL_TOL`` only by luck of the rounding."""
    from fjms import lmi

    case = {**STEP_CASES, **STEP_CASES_SLOW}[key]
    bad = []
    for name, L_diag in STATE_SCALINGS.items():
        cd = lmi.conic_data(step_sdp(case, L_diag))
        r = conic.solve(cd.q, cd.A, cd.b, cd.cones)
        if r.status != "optimal" or r.reason:
            bad.append(f"{name}: {describe(r)}")
    assert not bad, f"step {key}:\n" + "\n".join(bad)


@pytest.mark.parametrize("key", list(STEP_CASES))
def test_step_sdp_scalings_converge(key):
    """The per-step SDPs (whose dual is 1e8 in identity coordinates and 1e14 under the 1e3
    scaling: τ falls to 1e-13) converge to ``optimal`` under every state scaling, never through
    the reduced-accuracy exit."""
    check_step_converges(key)


@pytest.mark.slow
@pytest.mark.parametrize("key", list(STEP_CASES_SLOW))
def test_step_sdp_scalings_converge_more(key):
    check_step_converges(key)


# --------------------------------------------------------------------------------------------
# 5. issue 10's late-sample reproducer: no CVXOPT retry


@pytest.mark.slow
def test_campaign_case0_seed1_no_retry():
    """benches/campaign_bench.py's moving-horizon campaign (δ ~ U[−3, 3]², random phase, x0 scale 1,
    backend ipm, warm start, no deadline), case 0 of seed 1, run the way the campaign's evaluator
    runs a case: no step goes to the CVXOPT retry (issue 10's closing note: 18 of 150 did, k ≥ 132)."""
    from fjms import campaign, closed_loop
    from fjms.campaign import evaluators

    cfg = campaign.CampaignConfig(n=1, seed=1, controller="rcmhhc", delta_scale=3.0, random_phase=True,
                                  x0_scale=1.0, backend="ipm")
    case = campaign.plan(cfg)[0]
    assert case.case_id == 0
    prepared = evaluators.MovingHorizonEvaluator(cfg).prepare(None)
    params, base = evaluators._params(prepared["params"]), prepared["scenario"]
    ctrl = closed_loop.build_controller("rcmhhc", base, params=params, W=cfg.W, backend=cfg.backend,
                                        warm_start=cfg.warm_start, deadline=cfg.deadline)
    t0 = time.perf_counter()
    res = closed_loop.run(ctrl, evaluators._case_scenario(base, case, cfg.W), params=params, W=cfg.W)
    records = list(res.records)
    assert len(records) == base.steps
    retried = [(r.k, r.solver, r.status, r.message[:160]) for r in records if r.retries > 0 or r.solver == "cvxopt"]
    assert not retried, (f"{len(retried)} of {len(records)} steps went to the CVXOPT retry "
                         f"({time.perf_counter() - t0:.1f} s): {retried}")
