"""fjms.discretize against independent references: scipy, a 50-digit mpmath exponential, the
paper's A of eq. (11)-(12) built here from the printed formulas (with the fixes of docs/paper_errata.md).
"""

from __future__ import annotations

import re

import mpmath
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import fjms
from fjms import discretize
from fjms.errors import ParameterError
from paper_reference import paper_A_Bu

TS = 0.01


# ----------------------------------------------------------------------------- references
def mp_expm(M: np.ndarray) -> np.ndarray:
    """exp(M) with mpmath at 50 significant digits, rounded to float64."""
    with mpmath.workdps(50):
        E = mpmath.expm(mpmath.matrix(M.tolist()))
        return np.array([[float(E[i, j]) for j in range(M.shape[1])] for i in range(M.shape[0])])


def frel(a: np.ndarray, b: np.ndarray) -> float:
    """Frobenius-relative distance of a from the reference b."""
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def random_cases() -> list[tuple[str, np.ndarray]]:
    rng = np.random.default_rng(3593)
    cases = []
    for n in (1, 2, 3, 5, 8, 12):
        for norm1 in (1e-3, 0.5, 3.0, 12.0, 50.0):
            M = rng.standard_normal((n, n))
            M *= norm1 / np.linalg.norm(M, 1)
            cases.append((f"random n={n} |M|1={norm1}", M))
    # nilpotent: strictly triangular (the series terminates), with large entries
    for n in (2, 4, 8):
        N = np.triu(rng.standard_normal((n, n)) * 20.0, 1)
        cases.append((f"nilpotent upper n={n}", N))
        cases.append((f"nilpotent lower n={n}", N.T.copy()))
    J = np.diag(np.full(7, 5.0), 1)  # Jordan block of eigenvalue 0, size 8
    cases.append(("nilpotent Jordan 8", J))
    # large norm but benign: symmetric with spectrum in [-50, 2]
    Q, _ = np.linalg.qr(rng.standard_normal((8, 8)))
    cases.append(("symmetric spectrum [-50,2]", Q @ np.diag(np.linspace(-50, 2, 8)) @ Q.T))
    # rotation generators (skew), |M|1 up to 50
    S = rng.standard_normal((6, 6))
    S = S - S.T
    cases.append(("skew |M|1=50", S * 50.0 / np.linalg.norm(S, 1)))
    # the FJMS A times Ts at several stiffnesses and sample times (|A Ts|1 up to about 50)
    for fac in (0.8, 1.0, 1.2, 1.6):
        A, _ = paper_A_Bu(1000.0 * fac, 1000.0 * fac)
        for ts in (0.001, 0.01, 50.0 / np.linalg.norm(A, 1)):
            cases.append((f"FJMS A*{ts:.4g} k={fac}kbar", A * ts))
    return cases


CASES = random_cases()
CASE_IDS = [c[0] for c in CASES]


def test_paper_A_is_the_documented_one() -> None:
    """Self-check of the reference: the eigenvalues of docs/paper_errata.md, +-2.50, +-2.36, +-15.9j, +-41.0j."""
    A, _ = paper_A_Bu()
    ev = np.linalg.eigvals(A)
    real = np.sort(ev[np.abs(ev.imag) < 1e-9].real)
    imag = np.sort(np.abs(ev[np.abs(ev.imag) >= 1e-9].imag))
    np.testing.assert_allclose(real, [-2.50, -2.36, 2.36, 2.50], atol=0.006)
    np.testing.assert_allclose(imag, [15.9, 15.9, 41.0, 41.0], atol=0.06)
    np.testing.assert_allclose(np.abs(ev[np.abs(ev.imag) >= 1e-9].real), 0, atol=1e-9)
    norms = [np.linalg.norm(M, 1) for _, M in CASES]
    assert max(norms) >= 50.0 * (1 - 1e-12)  # the large-norm cases do reach |A Ts|_1 = 50


# ----------------------------------------------------------------------------- expm
@pytest.mark.parametrize("name,M", CASES, ids=CASE_IDS)
def test_expm_vs_scipy(name: str, M: np.ndarray) -> None:
    E = discretize.expm(M)
    assert isinstance(E, np.ndarray) and E.dtype == np.float64 and E.shape == M.shape
    assert frel(E, scipy.linalg.expm(M)) <= 2e-12


@pytest.mark.parametrize("name,M", CASES, ids=CASE_IDS)
def test_expm_vs_mpmath(name: str, M: np.ndarray) -> None:
    ref = mp_expm(M)
    assert frel(discretize.expm(M), ref) <= 1e-12
    # the bound is attainable: scipy meets it on the same matrix
    assert frel(scipy.linalg.expm(M), ref) <= 1e-12


def test_expm_identities() -> None:
    assert np.array_equal(discretize.expm(np.zeros((8, 8))), np.eye(8))
    d = np.array([-3.0, -0.5, 0.0, 1.0, 2.5])
    np.testing.assert_allclose(discretize.expm(np.diag(d)), np.diag(np.exp(d)), rtol=1e-14, atol=0)
    # exp(M) exp(-M) = I for the FJMS generator
    A, _ = paper_A_Bu()
    P = discretize.expm(A * TS) @ discretize.expm(-A * TS)
    np.testing.assert_allclose(P, np.eye(8), atol=1e-11)


# ----------------------------------------------------------------------------- zoh
def zoh_reference(A: np.ndarray, B: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = B.shape
    Ad, Bd, _, _, _ = scipy.signal.cont2discrete((A, B, np.eye(n), np.zeros((n, m))), ts, method="zoh")
    return Ad, Bd


def zoh_systems() -> list[tuple[str, np.ndarray, np.ndarray, float]]:
    rng = np.random.default_rng(27)
    out = []
    A, Bu = paper_A_Bu()
    Bw_rate = np.zeros((8, 2))
    Bw_rate[0, 0] = Bw_rate[2, 1] = 1.0
    # E1-like block (columns of the stiffness uncertainty) as a third input block
    E1 = np.zeros((8, 2))
    E1[:, 0] = A[:, 4] * 0.2
    E1[:, 1] = A[:, 6] * 0.2
    out.append(("FJMS [Bu]", A, Bu, TS))
    out.append(("FJMS [Bu Bw E1]", A, np.hstack([Bu, Bw_rate, E1]), TS))
    out.append(("FJMS k=1.6 [Bu Bw]", paper_A_Bu(1600.0, 1600.0)[0], np.hstack([Bu, Bw_rate]), 0.02))
    for n, m in ((1, 1), (3, 2), (5, 7), (8, 6), (10, 3)):
        A_r = rng.standard_normal((n, n)) * 3.0
        B_r = rng.standard_normal((n, m))
        out.append((f"random n={n} m={m}", A_r, B_r, 0.1))
    # singular A (double integrators): the augmented form must not care
    A_s = np.zeros((4, 4))
    A_s[0, 1] = A_s[2, 3] = 1.0
    out.append(("double integrator", A_s, rng.standard_normal((4, 2)), 0.05))
    return out


ZOH = zoh_systems()
ZOH_IDS = [z[0] for z in ZOH]


@pytest.mark.parametrize("name,A,B,ts", ZOH, ids=ZOH_IDS)
def test_zoh_vs_cont2discrete(name: str, A: np.ndarray, B: np.ndarray, ts: float) -> None:
    Ad, Bd = discretize.zoh(A, B, ts)
    Ad_ref, Bd_ref = zoh_reference(A, B, ts)
    assert Ad.shape == A.shape and Bd.shape == B.shape
    assert Ad.dtype == np.float64 and Bd.dtype == np.float64
    assert frel(Ad, Ad_ref) <= 2e-12
    assert frel(Bd, Bd_ref) <= 2e-12
    np.testing.assert_allclose(Ad, scipy.linalg.expm(A * ts), rtol=0, atol=2e-12 * np.abs(Ad_ref).max())


def test_zoh_blocks_side_by_side_are_independent() -> None:
    """Each column block of Bd depends only on its own block of B."""
    A, Bu = paper_A_Bu()
    rng = np.random.default_rng(4)
    blocks = [Bu, rng.standard_normal((8, 2)), rng.standard_normal((8, 3))]
    _, Bd_all = discretize.zoh(A, np.hstack(blocks), TS)
    col = 0
    for blk in blocks:
        _, Bd_one = discretize.zoh(A, blk, TS)
        w = blk.shape[1]
        np.testing.assert_allclose(Bd_all[:, col : col + w], Bd_one, rtol=0, atol=1e-13 * np.abs(Bd_one).max())
        col += w


def test_zoh_is_the_sample_integral() -> None:
    """Bd = int_0^Ts exp(A s) ds B, checked by Gauss-Legendre quadrature with scipy's expm."""
    A, Bu = paper_A_Bu()
    nodes, weights = np.polynomial.legendre.leggauss(40)
    s = 0.5 * TS * (nodes + 1.0)
    integral = sum(0.5 * TS * wt * scipy.linalg.expm(A * si) for si, wt in zip(s, weights))
    _, Bd = discretize.zoh(A, Bu, TS)
    assert frel(Bd, integral @ Bu) <= 1e-11


# ----------------------------------------------------------------------------- paper_zoh
@pytest.mark.parametrize("fac", [0.8, 1.0, 1.2, 1.6])
def test_paper_zoh_equals_zoh_for_fjms(fac: float) -> None:
    A, Bu = paper_A_Bu(1000.0 * fac, 1000.0 * fac)
    Bw = np.zeros((8, 2))
    Bw[0, 0] = Bw[2, 1] = 1.0
    B = np.hstack([Bu, Bw])
    Ad_p, Bd_p = discretize.paper_zoh(A, B, TS)
    Ad_z, Bd_z = discretize.zoh(A, B, TS)
    assert frel(Ad_p, Ad_z) <= 1e-12
    assert frel(Bd_p, Bd_z) <= 1e-12
    # and the paper formula evaluated independently with scipy
    ref = np.linalg.solve(A, (scipy.linalg.expm(A * TS) - np.eye(8)) @ B)
    assert frel(Bd_p, ref) <= 1e-11


@pytest.mark.parametrize(
    "name,A",
    [
        ("zero", np.zeros((3, 3))),
        ("double integrator", np.array([[0.0, 1.0], [0.0, 0.0]])),
        ("rank 1", np.outer([1.0, 2.0, 3.0], [0.5, -1.0, 2.0])),
        ("rcond 1e-12", np.diag([1.0, 1e-12])),
        ("rcond 1e-11 full", np.array([[1.0, 1.0], [1.0, 1.0 + 1e-11]])),
        ("rcond 1e-13 scaled", 1e6 * np.diag([1.0, 1.0, 1e-13])),
    ],
)
def test_paper_zoh_refuses_ill_conditioned(name: str, A: np.ndarray) -> None:
    B = np.ones((A.shape[0], 1))
    with pytest.raises(ParameterError) as info:
        discretize.paper_zoh(A, B, TS)
    msg = str(info.value)
    assert re.search(r"(?<![A-Za-z0-9_])A(?![A-Za-z0-9_])", msg), msg
    assert "cond" in msg.lower() or "singular" in msg.lower(), msg


def test_paper_zoh_accepts_moderately_conditioned() -> None:
    A = np.diag([-1.0, -1e-8])  # reciprocal condition 1e-8 > 1e-10
    B = np.array([[1.0], [1.0]])
    _, Bd = discretize.paper_zoh(A, B, TS)
    _, Bd_ref = zoh_reference(A, B, TS)
    np.testing.assert_allclose(Bd, Bd_ref, rtol=1e-6)


# ----------------------------------------------------------------------------- layouts
def layouts(M: np.ndarray) -> list[tuple[str, object]]:
    big = np.zeros((2 * M.shape[0], 3 * M.shape[1]))
    big[::2, ::3] = M
    rev = np.ascontiguousarray(M[::-1, ::-1])[::-1, ::-1]
    return [
        ("fortran", np.asfortranarray(M)),
        ("strided slice", big[::2, ::3]),
        ("negative strides", rev),
        ("transposed view", np.ascontiguousarray(M.T).T),
        ("list", M.tolist()),
    ]


def test_expm_any_layout() -> None:
    rng = np.random.default_rng(8)
    M = rng.standard_normal((6, 6))
    ref = discretize.expm(np.ascontiguousarray(M))
    for name, Mx in layouts(M):
        assert np.array_equal(discretize.expm(Mx), ref), name
    # integer lists / arrays and float32 are converted like np.asarray(..., float)
    Mi = np.array([[0, 1, 0], [-2, -3, 1], [0, 0, -1]])
    ref_i = discretize.expm(Mi.astype(float))
    assert np.array_equal(discretize.expm(Mi.tolist()), ref_i)
    assert np.array_equal(discretize.expm(Mi), ref_i)
    assert np.array_equal(discretize.expm(np.asfortranarray(Mi.astype(np.int32))), ref_i)
    M32 = M.astype(np.float32)
    assert np.array_equal(discretize.expm(M32), discretize.expm(M32.astype(np.float64)))


@pytest.mark.parametrize("fn", ["zoh", "paper_zoh"])
def test_zoh_any_layout(fn: str) -> None:
    f = getattr(discretize, fn)
    A, Bu = paper_A_Bu()
    rng = np.random.default_rng(9)
    B = np.hstack([Bu, rng.standard_normal((8, 3))])
    Ad_ref, Bd_ref = f(np.ascontiguousarray(A), np.ascontiguousarray(B), TS)
    for (na, Ax), (nb, Bx) in zip(layouts(A), layouts(B)):
        Ad, Bd = f(Ax, Bx, TS)
        assert np.array_equal(Ad, Ad_ref), (fn, na)
        assert np.array_equal(Bd, Bd_ref), (fn, nb)
    # integer data and an integer Ts
    Ai = np.array([[0, 1], [-2, -3]])
    Bi = np.array([[0], [1]])
    Ad_i, Bd_i = f(Ai.tolist(), Bi.tolist(), 1)
    Ad_f, Bd_f = f(Ai.astype(float), Bi.astype(float), 1.0)
    assert np.array_equal(Ad_i, Ad_f) and np.array_equal(Bd_i, Bd_f)
    Ad_r, Bd_r = zoh_reference(Ai.astype(float), Bi.astype(float), 1.0)
    assert frel(Ad_f, Ad_r) <= 1e-12 and frel(Bd_f, Bd_r) <= 1e-12


def test_inputs_not_modified() -> None:
    A, Bu = paper_A_Bu()
    A0, B0 = A.copy(), Bu.copy()
    discretize.expm(A)
    discretize.zoh(A, Bu, TS)
    discretize.paper_zoh(A, Bu, TS)
    assert np.array_equal(A, A0) and np.array_equal(Bu, B0)


def test_params_import_sanity() -> None:
    """The reference A uses Table 2 typed in here; it must agree with fjms.Params' values."""
    p = fjms.Params()
    assert (p.m1, p.m2, p.L1, p.Lc1, p.Lc2, p.I1, p.I2, p.J1, p.J2, p.g) == (
        20.0, 10.0, 0.5, 0.25, 0.25, 5.6, 2.8, 6.183, 0.858, 9.81,
    )
