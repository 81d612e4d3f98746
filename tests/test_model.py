"""Tests of fjms.model: the LFT model (eq. 10-21) and its discretisation (eq. 27).

References are independent of fjms.model: the printed formulas of eq. (12), a finite-difference
Jacobian of the Rust nonlinear plant, scipy's matrix exponential, python-control's c2d.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given
from hypothesis import strategies as st

from fjms import Params, discretize, plant
from fjms.errors import ParameterError, ShapeError
from paper_reference import paper_A_Bu
from fjms.model import (
    DISTURBANCE_CHANNELS,
    DiscreteLFTModel,
    LFTModel,
    disturbance_matrix,
    lft_model,
    linearization,
)

P = Params()


def fd_jacobian(params: Params, k, Bw=np.zeros((8, 2)), h=1e-6):
    """Central-difference Jacobian of the Rust plant f(x, u; k) at x = 0, u = 0."""
    A = np.zeros((8, 8))
    B = np.zeros((8, 2))
    z2, z8 = np.zeros(2), np.zeros(8)
    for j in range(8):
        e = np.zeros(8)
        e[j] = h
        fp = np.asarray(plant.dynamics(e, z2, z2, params=params, k=k, Bw=Bw))
        fm = np.asarray(plant.dynamics(-e, z2, z2, params=params, k=k, Bw=Bw))
        A[:, j] = (fp - fm) / (2 * h)
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        fp = np.asarray(plant.dynamics(z8, e, z2, params=params, k=k, Bw=Bw))
        fm = np.asarray(plant.dynamics(z8, -e, z2, params=params, k=k, Bw=Bw))
        B[:, j] = (fp - fm) / (2 * h)
    return A, B


@pytest.fixture(scope="module")
def m() -> LFTModel:
    return lft_model()


@pytest.fixture(scope="module")
def dm(m) -> DiscreteLFTModel:
    return m.discretize(0.01)


def test_shapes_and_limits(m):
    shapes = dict(A=(8, 8), Bu=(8, 2), Bw=(8, 2), E1=(8, 2), F1=(2, 8), F2=(2, 2), C2=(2, 8), D2=(2, 2),
                  D2w=(2, 2), E2=(2, 2), Cinf=(4, 8), Dinf=(4, 2))
    for name, shape in shapes.items():
        assert getattr(m, name).shape == shape, name
    assert m.u_max == (100.0, 50.0) and m.q_max == (0.15, 0.15)
    assert m.disturbance == "link_rate" and m.W == (0.2, 0.2)
    np.testing.assert_array_equal(m.F2, 0.0)
    np.testing.assert_array_equal(m.D2, 0.0)
    # z∞ = [u1/100, u2/50, q1/0.15, q2/0.15] (eq. 16)
    x = np.arange(1.0, 9.0)
    u = np.array([30.0, -20.0])
    np.testing.assert_allclose(m.Cinf @ x + m.Dinf @ u, [0.3, -0.4, 1 / 0.15, 3 / 0.15])


def test_A_matches_printed_eq12_and_rust_jacobian(m):
    np.testing.assert_allclose(m.A, paper_A_Bu(P.k1, P.k2, p=P)[0], rtol=1e-13, atol=1e-12)
    Afd, Bfd = fd_jacobian(P, (P.k1, P.k2))
    np.testing.assert_allclose(m.A, Afd, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(m.Bu, Bfd, rtol=1e-8, atol=1e-9)


def test_open_loop_eigenvalues_match_facts(m):
    ev = np.linalg.eigvals(m.A)
    real = np.sort(ev[np.abs(ev.imag) < 1e-9].real)
    np.testing.assert_allclose(real, [-2.499, -2.363, 2.363, 2.499], atol=2e-3)
    imag = np.sort(np.abs(ev[np.abs(ev.imag) > 1e-9].imag))
    np.testing.assert_allclose(imag[::2], [15.94, 40.99], atol=1e-2)


@given(st.floats(-1, 1), st.floats(-1, 1))
def test_lft_exact_in_delta(d1, d2):
    """A + E1 δ F1 = A(k̄(1+Wδ)), Bu + E1 δ F2 = Bu(k), C2 + E2 δ F1 = q̈ rows of A(k), to 1e-12."""
    m = lft_model()
    d = np.array([d1, d2])
    k = np.array([P.k1, P.k2]) * (1 + 0.2 * d)
    Aref = paper_A_Bu(*k, p=P)[0]
    D = np.diag(d)
    scale = np.linalg.norm(Aref)
    assert np.max(np.abs(m.A + m.E1 @ D @ m.F1 - Aref)) <= 1e-12 * scale
    _, Bref = linearization(P, k)
    assert np.max(np.abs(m.Bu + m.E1 @ D @ m.F2 - Bref)) <= 1e-15
    assert np.max(np.abs(m.C2 + m.E2 @ D @ m.F1 - Aref[[1, 3], :])) <= 1e-12 * scale


def test_lft_matches_rust_jacobian_off_nominal(m):
    d = np.array([0.7, -0.4])
    k = m.stiffness(d)
    Afd, _ = fd_jacobian(P, tuple(k))
    np.testing.assert_allclose(m.at(d)["A"], Afd, rtol=1e-6, atol=1e-5)


def test_m_delta_form_closes_to_eq19(m):
    """Upper LFT of eq. (17)-(18): closing η = δ v reproduces eq. (19)."""
    Mx = m.m_delta()
    assert Mx.shape == (16, 14)
    d = np.diag([0.3, -0.8])
    # partition: rows [ẋ(8); v(2); z2(2); z∞(4)], cols [x(8); η(2); u(2); ω(2)]
    rows_out = np.r_[0:8, 10:16]
    cols_in = np.r_[0:8, 10:14]
    M11 = Mx[8:10, 8:10]
    M12 = Mx[8:10][:, cols_in]
    M21 = Mx[rows_out][:, 8:10]
    M22 = Mx[rows_out][:, cols_in]
    closed = M22 + M21 @ d @ np.linalg.solve(np.eye(2) - M11 @ d, M12)
    at = m.at(np.diag(d))
    np.testing.assert_allclose(closed[:8, :8], at["A"], atol=1e-12)
    np.testing.assert_allclose(closed[:8, 8:10], at["Bu"], atol=1e-15)
    np.testing.assert_allclose(closed[:8, 10:12], m.Bw, atol=0)
    np.testing.assert_allclose(closed[8:10, :8], at["C2"], atol=1e-12)
    np.testing.assert_allclose(closed[8:10, 10:12], m.D2w, atol=0)
    np.testing.assert_allclose(closed[10:, :8], m.Cinf, atol=0)
    np.testing.assert_allclose(closed[10:, 8:10], m.Dinf, atol=0)


def test_disturbance_channels():
    M0 = np.array([[P.alphas[0] + P.alphas[1] + 2 * P.alphas[2], P.alphas[1] + P.alphas[2]],
                   [P.alphas[1] + P.alphas[2], P.alphas[1]]])
    lr = disturbance_matrix("link_rate", P)
    assert lr[0, 0] == 1 and lr[2, 1] == 1 and np.count_nonzero(lr) == 2
    la = disturbance_matrix("link_acc", P)
    assert la[1, 0] == 1 and la[3, 1] == 1 and np.count_nonzero(la) == 2
    lt = disturbance_matrix("link_torque", P)
    np.testing.assert_allclose(lt[[1, 3]] @ M0, np.eye(2), atol=1e-14)
    mt = disturbance_matrix("motor_torque", P)
    np.testing.assert_allclose(mt, lft_model().Bu)
    assert set(DISTURBANCE_CHANNELS) == {"link_rate", "link_acc", "link_torque", "motor_torque"}
    for ch in DISTURBANCE_CHANNELS:
        mm = lft_model(disturbance=ch)
        np.testing.assert_array_equal(mm.D2w, mm.Bw[[1, 3]])
    assert np.any(lft_model(disturbance="link_acc").D2w != 0)
    custom = np.arange(16.0).reshape(8, 2)
    mc = lft_model(disturbance=custom)
    assert mc.disturbance == "custom"
    np.testing.assert_array_equal(mc.Bw, custom)


def test_discrete_nominal_is_zoh_of_continuous(m, dm):
    """Eq. (27): Ad = e^{ATs}; [Bud Bωd E1d] = A⁻¹(e^{ATs} − I)[Bu Bω E1] (scipy reference and paper_zoh)."""
    Ts = 0.01
    Ad_ref = sla.expm(m.A * Ts)
    G = np.linalg.solve(m.A, Ad_ref - np.eye(8))
    np.testing.assert_allclose(dm.Ad, Ad_ref, rtol=1e-12, atol=1e-13)
    for name, Bc in (("Bud", m.Bu), ("Bwd", m.Bw), ("E1d", m.E1)):
        ref = G @ Bc
        assert np.max(np.abs(getattr(dm, name) - ref)) <= 1e-10 * max(1.0, np.abs(ref).max()), name
    # the printed form through the Rust core agrees with the augmented-exponential ZOH
    Adp, Bp = discretize.paper_zoh(m.A, np.hstack([m.Bu, m.Bw, m.E1]), Ts)
    np.testing.assert_allclose(np.asarray(Adp), dm.Ad, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(np.asarray(Bp), np.hstack([dm.Bud, dm.Bwd, dm.E1d]), rtol=1e-8, atol=1e-13)
    for name in ("F1", "F2", "C2", "D2", "D2w", "E2", "Cinf", "Dinf"):
        np.testing.assert_array_equal(getattr(dm, name + "d"), getattr(m, name))
    assert dm.Ts == Ts and dm.continuous is m


def test_exact_discrete_against_python_control(m, dm):
    import control

    for d in ((1.0, -1.0), (0.3, 0.9), (0.0, 0.0)):
        ex = dm.exact_discrete(d)
        sysd = control.c2d(m.to_statespace(d), 0.01, method="zoh")
        np.testing.assert_allclose(ex.Ad, sysd.A, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(np.hstack([ex.Bud, ex.Bwd]), sysd.B, rtol=1e-8, atol=1e-13)
        np.testing.assert_allclose(ex.C2d, sysd.C[:2], atol=1e-12)
    # nominal: exact equals eq. (27)
    ex0 = dm.exact_discrete((0.0, 0.0))
    np.testing.assert_allclose(ex0.Ad, dm.Ad, atol=1e-13)
    # eq. (27) is first order in δ: 0.56 % relative Frobenius error at |δ| = 1 (docs/paper_errata.md)
    ex = dm.exact_discrete((1.0, 1.0))
    lft = dm.at((1.0, 1.0))["A"]
    rel = np.linalg.norm(lft - ex.Ad) / np.linalg.norm(ex.Ad)
    assert 0.003 < rel < 0.01


def test_eq27_is_first_order_in_delta(m, dm):
    """docs/paper_errata.md: eq. (27) is 0.56 % / 1.7 % off the exact ZOH at δ = 1 / 3 and moves the
    undamped flexible poles to |z| = 1.0083 (δ = +1) and 0.9917 (δ = −1); exact: |z| = 1. A is invertible
    (condition number 1.8e3), so the printed A⁻¹(e^{ATs} − I) form is usable."""

    def rel(d):
        ex = dm.exact_discrete((d, d)).Ad
        return np.linalg.norm(dm.at((d, d))["A"] - ex) / np.linalg.norm(ex)

    def flexible_moduli(A):
        ev = np.linalg.eigvals(A)
        return np.abs(ev[np.abs(ev.imag) > 1e-6])

    assert rel(1.0) == pytest.approx(0.0056, abs=5e-5)
    assert rel(3.0) == pytest.approx(0.017, abs=5e-4)
    assert flexible_moduli(dm.at((1.0, 1.0))["A"]).max() == pytest.approx(1.0083, abs=5e-5)
    assert flexible_moduli(dm.at((-1.0, -1.0))["A"]).min() == pytest.approx(0.9917, abs=5e-5)
    for d in (1.0, -1.0):
        np.testing.assert_allclose(flexible_moduli(dm.exact_discrete((d, d)).Ad), 1.0, atol=1e-9)
    assert np.linalg.cond(m.A) == pytest.approx(1.8e3, rel=0.05)


def test_to_statespace(m, dm):
    sys = m.to_statespace()
    assert sys.nstates == 8 and sys.ninputs == 4 and sys.noutputs == 6 and sys.isctime()
    np.testing.assert_allclose(sys.A, m.A)
    sysd = dm.to_statespace((0.5, -0.5))
    assert sysd.dt == 0.01
    np.testing.assert_allclose(sysd.A, dm.at((0.5, -0.5))["A"])


@pytest.mark.parametrize("W", [(0.0, 0.2), (0.2, 1.0), (-0.1, 0.2), (1.5, 0.2), (np.nan, 0.2)])
def test_bad_W(W):
    with pytest.raises(ParameterError, match="W"):
        lft_model(W=W)


def test_bad_inputs(m):
    with pytest.raises(ShapeError, match="W"):
        lft_model(W=(0.2, 0.2, 0.2))
    with pytest.raises(ParameterError, match="disturbance"):
        lft_model(disturbance="wind")
    with pytest.raises(ShapeError, match="disturbance"):
        lft_model(disturbance=np.zeros((8, 3)))
    with pytest.raises(ParameterError, match="disturbance"):
        lft_model(disturbance=np.full((8, 2), np.inf))
    for Ts in (0.0, -0.01, np.nan, "x"):
        with pytest.raises(ParameterError, match="Ts"):
            m.discretize(Ts)
    with pytest.raises(ParameterError, match="k"):
        linearization(P, (1000.0, -1.0))
    with pytest.raises(ShapeError, match="delta"):
        m.at((0.1,))
    with pytest.raises(ParameterError, match="params"):
        lft_model(params={"k1": 1.0})


def test_exact_discrete_refuses_non_physical_delta():
    """δ_i <= -1/W_i leaves no stiffness (k <= 0): a typed error naming delta, not a bogus model."""
    dm = lft_model(Params(), W=(0.2, 0.2)).discretize(0.01)
    for d in ((-5.0, 0.0), (0.0, -7.0)):
        with pytest.raises(ParameterError, match="delta"):
            dm.exact_discrete(d)
    ex = dm.exact_discrete((-4.9, 3.0))  # still k > 0: allowed (robustness checks beyond |δ| <= 1)
    assert np.all(np.isfinite(ex.Ad))
    with pytest.raises(ParameterError, match="delta"):
        lft_model().stiffness((1e308, 0.0))  # overflows: refused, not a RuntimeWarning


def test_model_bad_types_are_typed():
    m = lft_model()
    for bad in ("0.01", True, np.array([0.01])):
        with pytest.raises(ParameterError, match="Ts"):
            m.discretize(bad)
    with pytest.raises(ParameterError, match="params"):
        linearization(1)
    with pytest.raises(ParameterError, match="params"):
        disturbance_matrix("link_torque", object())
    with pytest.raises(ParameterError, match="disturbance"):
        disturbance_matrix(np.ones((8, 2)) * 1j)  # complex: refused, not silently truncated
