"""Tests of fjms.lmi: formulation, conditioning, solvers and verification of (51) and (59).

Independent references: the dissipation inequality (32) evaluated directly at δ points (not through
lmi.lmi_blocks), python-control's H∞ norm and a dense unit-circle sweep of the closed loop,
random points of the ellipsoid for the constraint bound, and CVXOPT as a second solver.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from fjms import lmi
from fjms.errors import ParameterError, ShapeError
from fjms.model import DISTURBANCE_CHANNELS, lft_model

RHO_F = 10.0
GRID = [(a, b) for a in np.linspace(-1, 1, 5) for b in np.linspace(-1, 1, 5)]


@pytest.fixture(scope="module")
def dm():
    return lft_model().discretize(0.01)


@pytest.fixture(scope="module", params=["ipm", "cvxpy"])
def rchc(dm, request):
    """RCHC (51) on the default backend (the Rust interior-point solver) and on the reference path."""
    sol = lmi.solve_rchc(dm, RHO_F, backend=request.param)
    assert sol.accepted, sol.message
    return sol


def closed_loop(dm, K, d, exact=False):
    """(A, B, C, D) of ω → z2 with u = K x at δ, on eq. (27) or on the exact ZOH."""
    if exact:
        ex = dm.exact_discrete(d)
        return ex.Ad + ex.Bud @ K, ex.Bwd, ex.C2d + ex.D2d @ K, ex.D2wd
    M = dm.at(d)
    return M["A"] + M["Bu"] @ K, dm.Bwd, M["C2"] + M["D2"] @ K, dm.D2wd


def hinf_control(A, B, C, D, Ts=0.01):
    return float(control.norm(control.ss(A, B, C, D, Ts), "inf", method="scipy", print_warning=False))


def hinf_sweep(A, B, C, D, n=3000):
    """Dense unit-circle sweep of σ_max(C (zI − A)⁻¹ B + D), refined around the peak."""
    n_x = A.shape[0]
    lam, V = np.linalg.eig(A)
    Vi = np.linalg.inv(V)
    CV, ViB = C @ V, Vi @ B

    def gain(th):
        z = np.exp(1j * np.atleast_1d(th))
        G = np.einsum("ik,fk,kj->fij", CV, 1.0 / (z[:, None] - lam[None, :]), ViB) + D
        return np.linalg.svd(G, compute_uv=False)[:, 0]

    th = np.linspace(0, np.pi, n)
    g = gain(th)
    i = int(np.argmax(g))
    lo, hi = th[max(i - 1, 0)], th[min(i + 1, n - 1)]
    fine = np.linspace(lo, hi, 2001)
    assert n_x == 8
    return float(max(g.max(), gain(fine).max()))


def robust_hinf(dm, K, exact=False, points=GRID):
    return max(hinf_control(*closed_loop(dm, K, d, exact)) for d in points)


def dissipation_violation(dm, N, K, lam2, d, exact=False):
    """Largest eigenvalue of (32) at δ, relative to ‖H‖: ≤ ~0 means the dissipation inequality holds."""
    A, B, C, D = closed_loop(dm, K, d, exact)
    H = np.linalg.inv(N)
    G = np.block([[A, B], [C, D]])
    W = np.block([[H, np.zeros((8, 2))], [np.zeros((2, 8)), np.eye(2)]])
    Psi = G.T @ W @ G - np.block([[H, np.zeros((8, 2))], [np.zeros((2, 8)), lam2 * np.eye(2)]])
    return float(np.linalg.eigvalsh(0.5 * (Psi + Psi.T))[-1] / np.linalg.norm(Psi, 2))


# ------------------------------------------------------------------------------------------------
# RCHC (51)
# ------------------------------------------------------------------------------------------------


def test_rchc_verified(rchc):
    v = rchc.verification
    assert rchc.status == "optimal" and rchc.solver in ("ipm", "clarabel") and v.passed
    assert v.min_eig >= -lmi.MIN_EIG_REL_TOL
    assert set(v.lmi_min_eig) == {"53", "54_1", "54_2", "54_3", "54_4"}
    assert v.rho_lft < 1 and v.rho_exact < 1
    assert np.all(v.zinf_bound <= 1 + 1e-6)
    assert np.all(np.isfinite(rchc.K)) and rchc.K.shape == (2, 8)
    assert rchc.iterations > 0 and rchc.solve_time > 0
    assert 5.0 < rchc.lam < 15.0  # link rate channel: λ ≈ 9.52


def test_rchc_dissipation_inequality_directly(dm, rchc):
    """(32) with H = N⁻¹ holds at every δ of the grid, evaluated without lmi.lmi_blocks."""
    for d in GRID:
        assert dissipation_violation(dm, rchc.N, rchc.K, rchc.lam2, d) <= 1e-7


def test_rchc_robust_hinf_norm_independent(dm, rchc):
    """Independent robust H∞ norm ω → z2 over the δ grid on the LFT model is <= λ (python-control and a sweep)."""
    n_ctrl = robust_hinf(dm, rchc.K)
    assert n_ctrl <= rchc.lam * (1 + 1e-6)
    # the dense sweep agrees with python-control at the vertex where the norm is largest
    worst = max(GRID, key=lambda d: hinf_control(*closed_loop(dm, rchc.K, d)))
    n_sw = hinf_sweep(*closed_loop(dm, rchc.K, worst))
    assert n_sw == pytest.approx(hinf_control(*closed_loop(dm, rchc.K, worst)), rel=1e-4)
    # on the exact discretisation the closed loop is stable and the norm is finite and near λ
    n_ex = robust_hinf(dm, rchc.K, exact=True)
    assert np.isfinite(n_ex) and n_ex < 1.1 * rchc.lam


def test_rchc_ellipsoid_constraint_by_sampling(dm, rchc):
    """Random points on {xᵀN⁻¹x = ρ_f}: |z∞,i| <= 1, and the closed form is attained."""
    rng = np.random.default_rng(1)
    Lc = np.linalg.cholesky(rchc.N)
    y = rng.standard_normal((20000, 8))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    X = np.sqrt(RHO_F) * y @ Lc.T
    Z = X @ (dm.Cinfd + dm.Dinfd @ rchc.K).T
    assert np.abs(Z).max() <= 1 + 1e-6
    bound = lmi.ellipsoid_bounds(dm, rchc.N, rchc.K, RHO_F)
    np.testing.assert_allclose(bound, rchc.verification.zinf_bound)
    assert np.all(np.abs(Z).max(axis=0) <= bound * (1 + 1e-9))


def test_rchc_cvxopt_cross_check(dm, rchc):
    sol = lmi.solve_rchc(dm, RHO_F, solver="cvxopt")
    assert sol.accepted and sol.solver == "cvxopt", sol.message
    assert sol.lam2 == pytest.approx(rchc.lam2, rel=1e-4)
    assert sol.iterations > 0


def test_rchc_paper_form_reaches_reduced_optimum(dm, rchc):
    sol = lmi.solve_rchc(dm, RHO_F, form="paper")
    assert sol.accepted, sol.message
    assert sol.lam2 >= rchc.lam2 * (1 - 1e-5)  # paper form is never better (only slack)
    assert sol.lam2 == pytest.approx(rchc.lam2, rel=1e-4)
    assert sol.vc.shape == (4, 2) and np.all(sol.vc > 0)
    assert set(sol.verification.lmi_min_eig) == {"53", "54_1", "54_2", "54_3", "54_4"}


def test_congruence_is_exact(dm, rchc):
    """Solving from different coordinates gives the same optimum (exact change of variables)."""
    M = lmi.model_matrices(dm)
    c = lmi.Coordinates.from_N(rchc.N, M, "test")
    sol = lmi.solve_rchc(dm, RHO_F, coords=c, max_stages=1)
    assert sol.accepted and sol.stages == 1
    assert sol.lam2 == pytest.approx(rchc.lam2, rel=1e-5)
    # transformed closed loop is similar to the original one
    Mt = lmi.transform_matrices(M, c)
    K = rchc.K
    A = M["Ad"] + M["Bud"] @ K + M["E1d"] @ np.diag([1, -1]) @ (M["F1d"] + M["F2d"] @ K)
    Kt = K @ c.L
    At = Mt["Ad"] + Mt["Bud"] @ Kt + Mt["E1d"] @ np.diag([1, -1]) @ (Mt["F1d"] + Mt["F2d"] @ Kt)
    np.testing.assert_allclose(c.L @ At @ np.linalg.inv(c.L), A, atol=1e-9 * np.abs(A).max())


def test_seed_retry_recovers_from_bad_coordinates(dm, rchc):
    """Starting from the physical coordinates (where Clarabel is known to fail, docs/paper_errata.md) the seeds
    of lmi.seed_coordinates still lead to the same verified optimum; each start is recorded."""
    seeds = lmi.seed_coordinates(dm)
    assert seeds[-1].source == "identity" and all(np.all(c.s > 0) for c in seeds)
    for c in seeds[:-1]:
        np.testing.assert_allclose(c.L, np.tril(c.L))  # Cholesky factors
    sol = lmi.solve_rchc(dm, RHO_F, coords=lmi.Coordinates.identity(), retry_seeds=True)
    assert sol.accepted, sol.message
    assert sol.lam2 == pytest.approx(rchc.lam2, rel=1e-5)


def test_formulation_is_dpp():
    for kind, form, w56 in (("rchc", "reduced", False), ("rchc", "paper", False),
                            ("rcmhhc", "reduced", True), ("rcmhhc", "paper", True), ("rcmhhc", "paper", False)):
        sdp = lmi.get_sdp(kind, form, w56)
        assert sdp.problem.is_dcp(dpp=True)
        assert sdp is lmi.get_sdp(kind, form, w56)  # compiled once


@pytest.mark.slow
@pytest.mark.parametrize("channel", DISTURBANCE_CHANNELS)
def test_rchc_all_channels_two_solvers(channel):
    dmc = lft_model(disturbance=channel).discretize(0.01)
    a = lmi.solve_rchc(dmc, RHO_F, solver="clarabel")
    b = lmi.solve_rchc(dmc, RHO_F, solver="cvxopt")
    assert a.accepted and b.accepted, (a.message, b.message)
    assert a.lam2 == pytest.approx(b.lam2, rel=1e-4)
    assert robust_hinf(dmc, a.K) <= a.lam * (1 + 1e-6)
    for d in GRID:
        assert dissipation_violation(dmc, a.N, a.K, a.lam2, d) <= 1e-7
    p = lmi.solve_rchc(dmc, RHO_F, form="paper")
    assert p.accepted and p.lam2 == pytest.approx(a.lam2, rel=1e-4)


# ------------------------------------------------------------------------------------------------
# RCMHHC step (59)
# ------------------------------------------------------------------------------------------------

X_SMALL = np.array([0.01, 0, 0.01, 0, 0, 0, 0, 0])  # q1 = q2 = 0.01 rad, motors at 0 (docs/paper_errata.md)


def test_rcmhhc_infeasible_at_sigma0_certified_by_cvxopt(dm):
    sol = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=0.0, solver="cvxopt")
    assert sol.status == "infeasible" and not sol.accepted and sol.K is None


def test_rcmhhc_feasible_with_sigma_and_verified(dm):
    a = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=10.0)
    assert a.accepted, a.message
    assert 20.0 < a.rho <= RHO_F * 11 * (1 + 1e-9)
    H = np.linalg.inv(a.N)
    assert float(X_SMALL @ H @ X_SMALL) <= a.rho * (1 + 1e-7)  # (55)
    assert set(a.verification.lmi_min_eig) == {"53", "54_1", "54_2", "54_3", "54_4", "55"}
    b = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=10.0, solver="cvxopt", coords=a.coordinates)
    assert b.accepted
    assert b.objective == pytest.approx(a.objective, rel=1e-4)
    # paper form (V multipliers, LMI (56)) reaches the same optimum
    ck = 2.0 * float(X_SMALL @ H @ X_SMALL)
    r = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=10.0, ck=ck, coords=a.coordinates)
    p = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=10.0, ck=ck, form="paper", coords=a.coordinates)
    assert r.accepted and p.accepted, (r.message, p.message)
    assert "56" in p.verification.lmi_min_eig and "56" in r.verification.lmi_min_eig
    assert p.objective == pytest.approx(r.objective, rel=1e-4)


def test_rcmhhc_56_binds(dm):
    """With c_k below the unconstrained ρ, (56) caps xᵀN⁻¹x <= c_k (scalar form ≡ LMI form)."""
    free = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=100.0)
    ck = 0.9 * float(X_SMALL @ np.linalg.inv(free.N) @ X_SMALL)
    cons = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=100.0, ck=ck, coords=free.coordinates)
    if cons.status == "infeasible":
        pytest.fail("(56) with 0.9·c made the problem infeasible")
    assert cons.accepted, cons.message
    assert float(X_SMALL @ np.linalg.inv(cons.N) @ X_SMALL) <= ck * (1 + 1e-6)
    assert cons.objective >= free.objective * (1 - 1e-6)


def test_consistent_mode_keeps_constraint_guarantee(dm):
    sigma = 10.0
    sol = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=sigma, constraint_mode="consistent")
    assert sol.accepted, sol.message
    zb = lmi.ellipsoid_bounds(dm, sol.N, sol.K, RHO_F * (1 + sigma))
    assert np.all(zb <= 1 + 1e-6)
    zx = np.abs((dm.Cinfd + dm.Dinfd @ sol.K) @ X_SMALL)
    assert np.all(zx <= 1 + 1e-6)


def test_solver_error_is_unknown_never_a_solution(dm, monkeypatch):
    def broken(sdp, solver, opts):
        return lmi.RawSolution("unknown", "solver_error", solver, None, -1, 0.0, "stub")

    monkeypatch.setitem(lmi.BACKENDS, "broken", broken)
    sol = lmi.solve_rcmhhc(dm, X_SMALL, sigma=10.0, backend="broken")
    assert sol.status == "unknown" and sol.K is None and not sol.accepted

    def lying(sdp, solver, opts):
        # claims optimal but returns an unstable gain: verification must reject it
        vals = {"N": np.eye(8), "R": np.zeros((2, 8)), "lam2": np.array(1.0), "tc": np.ones(2), "rho": np.array(1.0)}
        return lmi.RawSolution("optimal", "optimal", solver, vals, 1, 0.0)

    monkeypatch.setitem(lmi.BACKENDS, "lying", lying)
    sol = lmi.solve_rcmhhc(dm, X_SMALL, sigma=10.0, backend="lying", coords=lmi.Coordinates.identity(),
                           max_stages=1)
    assert sol.status == "unverified" and not sol.accepted
    assert any("53" in r for r in sol.verification.reasons)
    assert sol.verification.rho_lft > 1


def test_bad_arguments(dm):
    with pytest.raises(ParameterError, match="rho_f"):
        lmi.solve_rchc(dm, 0.0)
    with pytest.raises(ParameterError, match="rho_f"):
        lmi.solve_rchc(dm, np.nan)
    with pytest.raises(ParameterError, match="form"):
        lmi.solve_rchc(dm, 10.0, form="full")
    with pytest.raises(ParameterError, match="solver"):
        lmi.solve_rchc(dm, 10.0, solver="mosek")
    with pytest.raises(ParameterError, match="backend"):
        lmi.solve_rchc(dm, 10.0, backend="gpu")
    with pytest.raises(ParameterError, match="sigma"):
        lmi.solve_rcmhhc(dm, X_SMALL, sigma=-1.0)
    with pytest.raises(ParameterError, match="constraint_mode"):
        lmi.solve_rcmhhc(dm, X_SMALL, constraint_mode="strict")


def test_validation_happens_before_any_solve(dm, monkeypatch):
    """Bad arguments are typed errors naming the argument, raised before the backend is called."""
    calls = []

    def probe(sdp, solver, opts):
        calls.append(1)
        return lmi.RawSolution("unknown", "solver_error", solver, None, -1, 0.0, "probe")

    monkeypatch.setitem(lmi.BACKENDS, "probe", probe)
    bad_rcmhhc = [
        ({"x": np.full(8, np.nan)}, ParameterError, "x"), ({"x": np.zeros(7)}, ShapeError, "x"),
        ({"ck": -1.0}, ParameterError, "ck"), ({"ck": np.nan}, ParameterError, "ck"),
        ({"chi1": -1.0}, ParameterError, "chi1"), ({"chi1": 0.0, "chi2": 0.0}, ParameterError, "chi1 and chi2"),
        ({"sigma": "a"}, ParameterError, "sigma"), ({"sigma": None}, ParameterError, "sigma"),
        ({"max_stages": 0}, ParameterError, "max_stages"), ({"coords": 1}, ParameterError, "coords"),
        ({"solver_opts": 1}, ParameterError, "solver_opts"), ({"backend": []}, ParameterError, "backend"),
    ]
    for kw, exc, word in bad_rcmhhc:
        args = {"x": X_SMALL, "sigma": 1.0, "backend": "probe", **kw}
        with pytest.raises(exc, match=word):
            lmi.solve_rcmhhc(dm, **args)
    with pytest.raises(ParameterError, match="max_stages"):
        lmi.solve_rchc(dm, backend="probe", max_stages=0)  # was an AssertionError / AttributeError
    with pytest.raises(ParameterError, match="dmodel"):
        lmi.solve_rchc(object(), backend="probe")
    assert calls == []


def test_backend_crash_is_unknown_and_not_retried(dm, monkeypatch):
    """A backend that raises is "unknown" with the exception recorded; it is not re-run from other
    coordinates (a crash is not a conditioning problem)."""
    calls = []

    def boom(sdp, solver, opts):
        calls.append(1)
        raise ZeroDivisionError("kaboom")

    monkeypatch.setitem(lmi.BACKENDS, "boom", boom)
    sol = lmi.solve_rchc(dm, backend="boom")
    assert sol.status == "unknown" and sol.raw_status == "exception" and sol.K is None
    assert "ZeroDivisionError: kaboom" in sol.message and len(calls) == 1


def test_verification_never_raises_on_a_broken_candidate(dm):
    """NaN or absurdly large candidate values fail the checks; they do not raise or warn."""
    base = {"N": np.eye(8), "R": np.zeros((2, 8)), "lam2": 1.0, "tc": np.ones(2)}
    for bad in ({"N": np.full((8, 8), np.nan)}, {"R": np.full((2, 8), 1e300)}, {"N": np.eye(8) * 1e300},
                {"tc": np.array([np.inf, 1.0])}):
        ver = lmi.verify(dm, {**base, **bad}, kind="rchc", form="reduced", with_56=False,
                         data={"inv_rho54": 0.1}, rho_f=10.0)
        assert not ver.passed and ver.reasons
    r_lft, r_ex = lmi.schur_checks(dm, np.full((2, 8), 1e307))
    assert r_lft > 1.0 and r_ex > 1.0  # unstable, reported without a LinAlgError or an overflow warning
    with pytest.raises(ParameterError, match="values is missing 'N'"):
        lmi.verify(dm, {}, kind="rchc", form="reduced", with_56=False, data={"inv_rho54": 0.1}, rho_f=10.0)


def test_backend_panic_is_unknown_but_interrupt_propagates(dm, monkeypatch):
    """A Rust panic inside a solver (pyo3 PanicException, a BaseException) is "unknown"; Ctrl-C is not swallowed."""

    class PanicException(BaseException):  # the name pyo3 gives its panic type
        pass

    def panics(sdp, solver, opts):
        raise PanicException("index out of bounds")

    def interrupted(sdp, solver, opts):
        raise KeyboardInterrupt

    monkeypatch.setitem(lmi.BACKENDS, "panics", panics)
    monkeypatch.setitem(lmi.BACKENDS, "interrupted", interrupted)
    sol = lmi.solve_rchc(dm, backend="panics")
    assert sol.status == "unknown" and "PanicException" in sol.message and sol.K is None
    with pytest.raises(KeyboardInterrupt):
        lmi.solve_rchc(dm, backend="interrupted")


# ------------------------------------------------------------------------------------------------
# the fast verification against the straightforward loop (issue 9, item 4)
# ------------------------------------------------------------------------------------------------


def assert_same_verification(fast, ref):
    """Same decision and reasons; the same numbers up to rounding (‖M‖₂ from eigvalsh, not the SVD)."""
    assert fast.passed == ref.passed
    assert fast.reasons == ref.reasons
    assert list(fast.lmi_min_eig) == list(ref.lmi_min_eig)
    for name in (*ref.lmi_min_eig, "min_eig", "min_eig_scaled", "rho_lft", "rho_exact"):
        a = fast.lmi_min_eig[name] if name in ref.lmi_min_eig else getattr(fast, name)
        b = ref.lmi_min_eig[name] if name in ref.lmi_min_eig else getattr(ref, name)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-13, err_msg=name)
    if ref.zinf_bound is None:
        assert fast.zinf_bound is None
    else:
        np.testing.assert_allclose(fast.zinf_bound, ref.zinf_bound, rtol=1e-12)


def candidates(sol, kind):
    """The solved values, and perturbed or broken versions of them (each must be checked alike)."""
    base = {"N": sol.N, "R": sol.R, "lam2": sol.lam2, "tc": sol.tc}
    if kind == "rcmhhc":
        base["rho"] = sol.rho
    if sol.vc is not None:
        base["vc"] = sol.vc
    rng = np.random.default_rng(11)
    E = rng.standard_normal((8, 8))
    out = [base, {**base, "K": sol.K}]
    out += [{**base, "N": base["N"] + eps * (E + E.T) * np.abs(base["N"]).max()} for eps in (1e-12, 1e-9, 1e-5, 1e-2)]
    out += [{**base, "R": base["R"] * 1.5}, {**base, "lam2": base["lam2"] * 0.5}, {**base, "tc": -base["tc"]},
            {**base, "N": -base["N"]}, {**base, "N": np.full((8, 8), np.nan)}, {**base, "R": np.full((2, 8), 1e300)},
            {**base, "N": base["N"] * 1e300}, {**base, "tc": np.array([np.inf, 1.0])},
            {**base, "K": np.full((2, 8), 1e307)}, {**base, "K": np.full((2, 8), np.nan)},
            {**base, "K": sol.K * 3.0}]
    if kind == "rcmhhc":
        out += [{**base, "rho": base["rho"] * 0.5}, {**base, "rho": base["rho"] * 100.0}]
    else:  # an entry the RCHC LMIs do not read is ignored, whatever it holds
        out += [{**base, "rho": complex(1.0, 2.0)}]
    if "vc" in base:
        out += [{**base, "vc": -base["vc"]}]
    return out


def test_fast_verify_equals_straightforward_loop(dm, rchc):
    """lmi.verify(engine="numpy") (batched eigenvalue problems, cached exact discretisations) returns the same
    Verification as the one-matrix-at-a-time loop, on real, perturbed and broken candidates."""
    from fjms.lmi._verify_loop import schur_checks_loop, verify_loop

    x = np.array([0.008, -0.05, -0.006, 0.07, 0.008, -0.05, -0.006, 0.07])
    cases = [("rchc", "reduced", False, rchc, {"inv_rho54": 1.0 / RHO_F}, RHO_F)]
    paper = lmi.solve_rchc(dm, RHO_F, form="paper")
    cases.append(("rchc", "paper", False, paper, {"inv_rho54": 1.0 / RHO_F}, RHO_F))
    for ck, form in ((None, "reduced"), (30.0, "reduced"), (30.0, "paper")):
        sol = lmi.solve_rcmhhc(dm, x, sigma=1.0, ck=ck, form=form)
        assert sol.K is not None, sol.message
        data = {"x": x, "rho_bound": 2.0 * RHO_F, "inv_rho54": 1.0 / RHO_F, **({"ck": ck} if ck is not None else {})}
        cases.append(("rcmhhc", form, ck is not None, sol, data, None))
    n_checked = n_failed = 0
    for kind, form, with_56, sol, data, rho_f in cases:
        for values in candidates(sol, kind):
            for n_grid in (5, 3, 0):
                kw = dict(kind=kind, form=form, with_56=with_56, data=data, rho_f=rho_f, n_grid=n_grid)
                # the numpy engine (the Rust one is compared with it in tests/test_verify_rust.py)
                assert_same_verification(lmi.verify(dm, values, engine="numpy", **kw), verify_loop(dm, values, **kw))
                n_checked += 1
            n_failed += not verify_loop(dm, values, **kw).passed
    assert n_checked >= 150 and n_failed >= 60  # both outcomes, many reasons
    for K in (rchc.K, rchc.K * 3.0, np.full((2, 8), 1e307)):
        assert lmi.schur_checks(dm, K) == pytest.approx(schur_checks_loop(dm, K), rel=1e-12)


def test_package_import_rules():
    """Each module of fjms.lmi imports only what its first lines allow (one-way data flow inside the
    package): parsed from the source, imports inside functions included."""
    import ast
    import pathlib

    root = pathlib.Path(lmi.__file__).parent
    allowed = {
        "checks": set(),
        "coordinates": {"checks"},
        "formulation": {"checks"},
        "conic_form": {"checks", "formulation"},
        "backends.base": {"formulation"},
        "backends.cvxpy": {"checks", "formulation", "backends.base"},
        "backends.clarabel_direct": {"checks", "conic_form", "formulation", "backends.base", "backends.cvxpy"},
        "certificate": set(),
        "warm": {"coordinates"},
        "backends.feasible_start": {"conic_form"},
        "backends.ipm": {"certificate", "checks", "conic_form", "formulation", "warm", "backends.base",
                         "backends.cvxpy", "backends.feasible_start"},
        "backends.registry": {"backends.base", "backends.cvxpy", "backends.clarabel_direct", "backends.ipm"},
        "backends": {"backends.base", "backends.registry"},
        "_stacked": {"formulation"},
        "_verify_common": {"checks"},
        "_verify_rust": {"checks", "_verify_common"},
        "verification": {"checks", "coordinates", "formulation", "_stacked", "_verify_common", "_verify_rust"},
        "_verify_loop": {"checks", "coordinates", "formulation", "verification"},
        "solve": {"checks", "coordinates", "formulation", "backends.base", "backends.registry", "verification",
                  "warm"},
    }
    for name, ok in allowed.items():
        path = root / (name.replace(".", "/") + ("/__init__.py" if name == "backends" else ".py"))
        pkg = name.split(".")[:-1] if name != "backends" else ["backends"]
        got = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = pkg[: len(pkg) - (node.level - 1)] if node.level > 1 else pkg
                if node.level > len(pkg) + 1:
                    continue  # fjms.errors, fjms._validate: below the package
                mod = base + (node.module.split(".") if node.module else [])
                targets = [".".join(mod)] if node.module else [".".join(base + [a.name]) for a in node.names]
                got |= {t for t in targets if t}
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith("fjms") and not a.name.startswith(("fjms.errors", "fjms._validate"))
                               for a in node.names), (name, [a.name for a in node.names])
        assert got <= ok, f"fjms.lmi.{name} imports {sorted(got - ok)}"
        assert not {"cvxpy", "clarabel"} & {n.split(".")[0] for n in got}
    for name in ("verification", "_verify_common", "_verify_rust", "certificate"):
        src = (root / f"{name}.py").read_text()
        assert "import cvxpy" not in src and "clarabel" not in src.replace("Clarabel", ""), name
