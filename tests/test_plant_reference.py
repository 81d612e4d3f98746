"""fjms.plant.dynamics against equations of motion derived here from the Lagrangian (sympy), and its
Jacobian at the upright equilibrium against the paper's A, Bu of eq. (11)-(12) (fixes of docs/paper_errata.md).

Model written down independently of the package: two links in a vertical plane, angles q1 (link 1
from the upward vertical) and q2 (link 2 relative to link 1), centre of mass of link i at Lc_i from
its joint, central inertia I_i; motor rotors of inertia J_i spinning with theta_i (Spong: rotor
kinetic energy is 1/2 J_i theta_i'^2 only); torsion springs k_i (theta_i - q_i); torques tau_i act on
theta_i. Gravity potential m g y with y measured upwards, so G = dP/dq = [-a4 sin q1 - a5 sin(q1+q2),
-a5 sin(q1+q2)] as printed in eq. (4).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp

import fjms
from fjms import plant
from paper_reference import paper_A_Bu

PARAM_NAMES = ("L1", "L2", "Lc1", "Lc2", "m1", "m2", "I1", "I2", "J1", "J2", "k1", "k2", "g")


@functools.lru_cache(maxsize=1)
def lagrangian_model():
    """Returns (H(Q, p), rhs(Q, Qd, tau, kreal, p)) as numpy callables: H(Q) Qdd = rhs."""
    q1, q2, t1, t2 = sp.symbols("q1 q2 t1 t2")
    dq1, dq2, dt1, dt2 = sp.symbols("dq1 dq2 dt1 dt2")
    tau1, tau2, kr1, kr2 = sp.symbols("tau1 tau2 kr1 kr2")
    L1, L2, Lc1, Lc2, m1, m2, I1, I2, J1, J2, k1n, k2n, g = sp.symbols(" ".join(PARAM_NAMES))
    Q = sp.Matrix([q1, q2, t1, t2])
    Qd = sp.Matrix([dq1, dq2, dt1, dt2])
    # positions of the centres of mass (x to the right, y up; q measured from the upward vertical)
    x1, y1 = Lc1 * sp.sin(q1), Lc1 * sp.cos(q1)
    x2 = L1 * sp.sin(q1) + Lc2 * sp.sin(q1 + q2)
    y2 = L1 * sp.cos(q1) + Lc2 * sp.cos(q1 + q2)

    def dt(e):
        return sum(sp.diff(e, Q[i]) * Qd[i] for i in range(4))

    T = (
        sp.Rational(1, 2) * m1 * (dt(x1) ** 2 + dt(y1) ** 2)
        + sp.Rational(1, 2) * I1 * dq1**2
        + sp.Rational(1, 2) * m2 * (dt(x2) ** 2 + dt(y2) ** 2)
        + sp.Rational(1, 2) * I2 * (dq1 + dq2) ** 2
        + sp.Rational(1, 2) * J1 * dt1**2
        + sp.Rational(1, 2) * J2 * dt2**2
    )
    V = m1 * g * y1 + m2 * g * y2 + sp.Rational(1, 2) * kr1 * (t1 - q1) ** 2 + sp.Rational(1, 2) * kr2 * (t2 - q2) ** 2
    Lag = T - V
    p_mom = sp.Matrix([sp.diff(Lag, v) for v in Qd])
    H = p_mom.jacobian(Qd)  # mass matrix (4x4)
    # d/dt p = H Qdd + (dp/dQ) Qd ;  Lagrange: d/dt p - dL/dQ = generalised force
    genforce = sp.Matrix([0, 0, tau1, tau2])
    rhs = genforce + sp.Matrix([sp.diff(Lag, v) for v in Q]) - p_mom.jacobian(Q) * Qd
    pars = [L1, L2, Lc1, Lc2, m1, m2, I1, I2, J1, J2, k1n, k2n, g]
    args = [q1, q2, t1, t2, dq1, dq2, dt1, dt2, tau1, tau2, kr1, kr2, *pars]
    H_f = sp.lambdify(args, H, "numpy")
    rhs_f = sp.lambdify(args, rhs, "numpy")
    return H_f, rhs_f


def reference_dynamics(x, u, w, p: dict, k, Bw) -> np.ndarray:
    H_f, rhs_f = lagrangian_model()
    q1, dq1, q2, dq2, t1, dt1, t2, dt2 = x
    args = [q1, q2, t1, t2, dq1, dq2, dt1, dt2, u[0], u[1], k[0], k[1], *[p[n] for n in PARAM_NAMES]]
    H = np.array(H_f(*args), dtype=float)
    rhs = np.array(rhs_f(*args), dtype=float).reshape(4)
    qdd = np.linalg.solve(H, rhs)
    xd = np.array([dq1, qdd[0], dq2, qdd[1], dt1, qdd[2], dt2, qdd[3]])
    return xd + np.asarray(Bw) @ np.asarray(w)


def random_params(rng: np.random.Generator) -> fjms.Params:
    base = fjms.Params().as_dict()
    p = {n: v * float(rng.uniform(0.5, 2.0)) for n, v in base.items()}
    p["Lc1"] = p["L1"] * float(rng.uniform(0.1, 1.0))
    p["Lc2"] = p["L2"] * float(rng.uniform(0.1, 1.0))
    return fjms.Params(**p)


def random_state(rng: np.random.Generator, big: bool) -> np.ndarray:
    x = np.empty(8)
    ang, rate = (np.pi, 5.0) if big else (0.03, 0.3)
    x[[0, 2, 4, 6]] = rng.uniform(-ang, ang, 4)
    x[[1, 3, 5, 7]] = rng.uniform(-rate, rate, 4)
    return x


LINK_RATE = np.array([[1.0, 0], [0, 0], [0, 1.0], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]])


def assert_rel(got: np.ndarray, ref: np.ndarray, rtol: float) -> None:
    """Component-wise relative agreement, with the vector's norm as the floor of the scale."""
    np.testing.assert_allclose(got, ref, rtol=rtol, atol=rtol * float(np.linalg.norm(ref)))


def test_reference_model_reproduces_eq4() -> None:
    """Self-check of the sympy reference: its mass matrix is M(q) of eq. (4) (and diag J)."""
    H_f, _ = lagrangian_model()
    p = fjms.Params()
    a1, a2, a3, _, _ = p.alphas
    for q2 in (0.0, 0.7, -2.1):
        args = [0.3, q2, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, *[getattr(p, n) for n in PARAM_NAMES]]
        H = np.array(H_f(*args), dtype=float)
        M = np.array([[a1 + a2 + 2 * a3 * np.cos(q2), a2 + a3 * np.cos(q2)], [a2 + a3 * np.cos(q2), a2]])
        np.testing.assert_allclose(H[:2, :2], M, rtol=1e-14)
        np.testing.assert_allclose(np.diag(H)[2:], [p.J1, p.J2], rtol=1e-15)


@pytest.mark.parametrize("big", [False, True], ids=["near-upright", "large-motion"])
def test_dynamics_vs_lagrangian(big: bool) -> None:
    rng = np.random.default_rng(11 + big)
    for i in range(40):
        p = fjms.Params() if i < 10 else random_params(rng)
        x = random_state(rng, big)
        u = rng.uniform(-50, 50, 2)
        w = np.zeros(2)
        k = np.array([p.k1, p.k2]) * rng.uniform(0.5, 2.0, 2)
        got = plant.dynamics(x, u, w, params=p, k=k, Bw=LINK_RATE)
        assert isinstance(got, np.ndarray) and got.shape == (8,) and got.dtype == np.float64
        ref = reference_dynamics(x, u, w, p.as_dict(), k, LINK_RATE)
        assert_rel(got, ref, 1e-10)


def test_dynamics_vs_lagrangian_with_disturbance() -> None:
    rng = np.random.default_rng(12)
    for _ in range(20):
        p = random_params(rng)
        x = random_state(rng, True)
        u = rng.uniform(-50, 50, 2)
        w = rng.uniform(-0.6, 0.6, 2)
        Bw = rng.standard_normal((8, 2))
        k = rng.uniform(500, 2000, 2)
        got = plant.dynamics(x, u, w, params=p, k=k, Bw=Bw)
        assert_rel(got, reference_dynamics(x, u, w, p.as_dict(), k, Bw), 1e-10)


def test_equilibrium_is_exact() -> None:
    p = fjms.Params()
    f0 = plant.dynamics(np.zeros(8), np.zeros(2), np.zeros(2), params=p, k=(1000.0, 1000.0), Bw=LINK_RATE)
    assert np.array_equal(f0, np.zeros(8))


def test_disturbance_enters_additively() -> None:
    rng = np.random.default_rng(13)
    p = fjms.Params()
    for _ in range(20):
        x = random_state(rng, True)
        u = rng.uniform(-50, 50, 2)
        w = rng.uniform(-0.6, 0.6, 2)
        Bw = rng.standard_normal((8, 2))
        k = rng.uniform(800, 1600, 2)
        f_w = plant.dynamics(x, u, w, params=p, k=k, Bw=Bw)
        f_0 = plant.dynamics(x, u, np.zeros(2), params=p, k=k, Bw=Bw)
        f_zero_bw = plant.dynamics(x, u, w, params=p, k=k, Bw=np.zeros((8, 2)))
        np.testing.assert_array_equal(f_0, f_zero_bw)
        np.testing.assert_allclose(f_w - f_0, Bw @ w, rtol=0, atol=1e-12 * max(1.0, np.abs(f_0).max()))


def central_jacobian(fun, z0: np.ndarray, h: float) -> np.ndarray:
    cols = []
    for j in range(z0.size):
        e = np.zeros_like(z0)
        e[j] = h
        cols.append((fun(z0 + e) - fun(z0 - e)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("fac", [(1.0, 1.0), (0.8, 1.2), (1.6, 1.6)])
@pytest.mark.parametrize("which", ["table2", "random"])
def test_jacobian_at_zero_is_paper_A_Bu(fac: tuple[float, float], which: str) -> None:
    p = fjms.Params() if which == "table2" else random_params(np.random.default_rng(14))
    k = np.array([p.k1 * fac[0], p.k2 * fac[1]])
    A_ref, Bu_ref = paper_A_Bu(*k, p=p)
    zero2 = np.zeros(2)

    def fx(x):
        return plant.dynamics(x, zero2, zero2, params=p, k=k, Bw=LINK_RATE)

    def fu(u):
        return plant.dynamics(np.zeros(8), u, zero2, params=p, k=k, Bw=LINK_RATE)

    def fw(w):
        return plant.dynamics(np.zeros(8), zero2, w, params=p, k=k, Bw=LINK_RATE)

    A_fd = central_jacobian(fx, np.zeros(8), 1e-6)
    Bu_fd = central_jacobian(fu, zero2, 1e-3)
    Bw_fd = central_jacobian(fw, zero2, 1e-3)
    np.testing.assert_allclose(A_fd, A_ref, rtol=1e-6, atol=1e-6 * np.abs(A_ref).max())
    assert np.linalg.norm(A_fd - A_ref) <= 1e-6 * np.linalg.norm(A_ref)
    np.testing.assert_allclose(Bu_fd, Bu_ref, rtol=1e-6, atol=1e-6 * np.abs(Bu_ref).max())
    np.testing.assert_allclose(Bw_fd, LINK_RATE, rtol=0, atol=1e-9)
