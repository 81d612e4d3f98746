"""The ``"ipm"`` backend (the Rust interior-point solver behind :mod:`fjms.lmi`), against
independent references: Clarabel at 1e-10 on the same problems, CVXOPT, and the reference path
``backend="cvxpy"`` in closed loop.
"""

from __future__ import annotations

import json
from pathlib import Path

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp

from fjms import closed_loop, conic, lmi
from fjms.closed_loop import Scenario
from fjms.errors import ParameterError
from fjms.controllers import RCMHHC
from fjms.model import lft_model

RHO_F = 10.0
DATA = Path(__file__).resolve().parents[1] / "benches" / "data"
TIGHT = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}


@pytest.fixture(scope="module")
def dm():
    return lft_model(disturbance="link_rate").discretize(0.01)


def test_default_backend_is_ipm_everywhere():
    """One default: the controllers, the staged solves, the campaign configuration and the CLI."""
    import inspect

    from fjms import campaign, cli
    from fjms.controllers import RCHC

    assert lmi.DEFAULT_BACKEND == "ipm" and "ipm" in lmi.BACKENDS
    assert campaign.CampaignConfig(n=1, seed=0).backend == lmi.DEFAULT_BACKEND
    for f in (RCHC.__init__, RCMHHC.__init__, lmi.solve_rchc, lmi.solve_rcmhhc, campaign.run, campaign.worst_case):
        assert inspect.signature(f).parameters["backend"].default == lmi.DEFAULT_BACKEND, f
    parser = cli.build_parser()
    for argv in (["paper", "--out", "x"], ["campaign", "--out", "x", "--n", "1", "--seed", "0"],
                 ["worst-case", "--out", "x", "--controller", "rcmhhc"]):
        assert parser.parse_args(argv).backend == lmi.DEFAULT_BACKEND, argv


@pytest.mark.parametrize("channel", ["link_rate", "link_acc", "link_torque", "motor_torque"])
def test_rchc_all_channels_against_clarabel_tight(channel):
    """(51) for every disturbance channel: the ipm's verified λ against Clarabel at 1e-10."""
    dmc = lft_model(disturbance=channel).discretize(0.01)
    a = lmi.solve_rchc(dmc, RHO_F, backend="ipm")
    b = lmi.solve_rchc(dmc, RHO_F, backend="clarabel_direct", solver_opts=TIGHT)
    assert a.accepted and a.solver == "ipm", a.message
    assert b.accepted and b.solver == "clarabel", b.message
    assert a.lam2 == pytest.approx(b.lam2, rel=2e-6)


def _committed(name: str) -> dict:
    return json.loads((DATA / f"conic_{name}.json").read_text())


@pytest.mark.parametrize("name", ["step_k0", "step_sigma", "infeasible_sigma0"])
def test_committed_problems_against_clarabel(name):
    """The committed per-step problems (benches/data): optimum within 2e-6 of Clarabel at 1e-10,
    or a certificate that passes the independent check where Clarabel finds none."""
    d = _committed(name)
    A = sp.csc_matrix((d["data"], d["indices"], d["indptr"]), shape=(d["m"], d["n"]))
    cones = [tuple(c) for c in d["cones"]]
    r = conic.solve(d["q"], A, d["b"], cones, **lmi.backends.ipm.IPM_STEP_SETTINGS)
    assert r.status == d["expected"]
    st = clarabel.DefaultSettings()
    st.verbose, st.max_threads = False, 1
    for k, v in TIGHT.items():
        setattr(st, k, v)
    cl_cones = [clarabel.NonnegativeConeT(n) if k == "l" else clarabel.PSDTriangleConeT(n) for k, n in cones]
    c = clarabel.DefaultSolver(sp.csc_matrix((d["n"], d["n"])), np.array(d["q"]), A, np.array(d["b"]),
                               cl_cones, st).solve()
    if r.status == "optimal":
        assert str(c.status) == "Solved"
        assert abs(r.pobj - c.obj_val) <= 2e-6 * max(1.0, abs(c.obj_val))
    else:
        assert str(c.status) != "Solved"  # Clarabel finds no solution either (it reports no certificate)
        chk = lmi.certificate.check_infeasibility_certificate(A, np.array(d["b"]), r.z, cones)
        assert chk.passed, chk.describe()


X_SMALL = np.array([0.01, 0, 0.01, 0, 0, 0, 0, 0])  # infeasible at sigma = 0 (CVXOPT certifies it)


def test_ipm_certifies_what_cvxopt_certifies(dm):
    a = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=0.0, backend="ipm")
    b = lmi.solve_rcmhhc(dm, X_SMALL, rho_f=RHO_F, sigma=0.0, solver="cvxopt")
    assert b.status == "infeasible"
    assert a.status == "infeasible" and a.solver == "ipm" and a.K is None and not a.accepted
    assert "certificate passed" in a.message


def test_a_certificate_that_fails_the_check_is_unknown():
    """The independent check refuses wrong certificates: z outside the cone, A'z far from 0, b'z >= 0."""
    A = sp.csc_matrix(np.array([[-1.0], [1.0]]))
    b = np.array([-1.0, 0.0])
    good = np.array([1.0, 1.0])
    chk = lmi.certificate.check_infeasibility_certificate
    assert chk(A, b, good, [("l", 2)]).passed
    assert not chk(A, b, np.array([1.0, 0.5]), [("l", 2)]).passed  # A'z = -0.5
    assert not chk(A, b, np.array([-1.0, -1.0]), [("l", 2)]).passed  # b'z > 0
    assert not chk(A, -b, good, [("l", 2)]).passed
    # a record says why without undefined residuals (nothing is normalised when b'z >= 0)
    assert chk(A, -b, good, [("l", 2)]).describe() == "certificate failed: b'z >= 0 (b'z = 1)"
    assert "nan" not in chk(A, b, np.array([np.nan, 1.0]), [("l", 2)]).describe()
    # PSD block: z = diag(1, -1) is not in the cone
    Ap = sp.csc_matrix(np.zeros((3, 1)))
    assert not chk(Ap, np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, -1.0]), [("s", 2)]).passed
    assert chk(Ap, np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 1.0]), [("s", 2)]).passed


def test_ipm_rejects_clarabel_only_settings(dm):
    with pytest.raises(ParameterError, match="max_threads"):
        lmi.solve_rchc(dm, RHO_F, backend="ipm", solver_opts={"max_threads": 1})


@pytest.mark.parametrize("opts, name", [({"tol_feas": -1.0}, "tol_feas"), ({"max_iter": 0}, "max_iter"),
                                        ({"max_step_fraction": 1.5}, "max_step_fraction")])
def test_ipm_settings_out_of_range_are_the_callers_error(dm, opts, name):
    """A setting out of range is a ParameterError naming it, not an "unknown" solve."""
    with pytest.raises(ParameterError, match=name):
        lmi.solve_rchc(dm, RHO_F, backend="ipm", solver_opts=opts)


def test_steps_without_retry_and_named_solver(dm):
    """RCMHHC on ipm: a sigma > 0 step reached through an ipm certificate needs no CVXOPT retry;
    StepRecord names backend and solver."""
    ctrl = RCMHHC(dm, rho_f=RHO_F)
    assert ctrl.backend == "ipm"
    ctrl.reset(np.zeros(8))
    K, rec0 = ctrl.step(np.zeros(8))
    assert rec0.backend == "ipm" and rec0.solver == "ipm" and rec0.verified
    K, rec = ctrl.step(X_SMALL)
    assert rec.verified and not rec.fallback
    assert rec.sigma > 0 and rec.infeasible >= 1 and rec.retries == 0, rec
    assert rec.solver == "ipm" and rec.backend == "ipm"


@pytest.mark.slow
def test_paper_scenario_ipm_against_reference():
    """The paper scenario with backend="ipm" named explicitly: every step verified, the ipm's own
    answer accepted at every step that has one (no retry, no fallback), and the normalised peaks
    within 1e-5 of backend="cvxpy" run at 1e-10. (At Clarabel's default 1e-8 the reference is
    itself 1.3e-5 away from its 1e-10 answer in peak |u2|/u_max: 0.4170500 against 0.4170627; the
    ipm gives 0.4170623.)"""
    scen = Scenario()
    runs = {}
    for backend, opts in (("ipm", None), ("cvxpy", TIGHT)):
        # part 1's comparison: cold solves (issue 10 keeps it so the tolerances above still apply)
        ctrl = closed_loop.build_controller("rcmhhc", scen, backend=backend, solver_opts=opts, warm_start=False)
        runs[backend] = closed_loop.run(ctrl, scen)
    ipm, ref = runs["ipm"], runs["cvxpy"]
    recs = ipm.records
    assert all(r.verified and not r.fallback for r in recs)
    assert all(r.solver == "ipm" and r.retries == 0 for r in recs), [(r.k, r.solver, r.retries) for r in recs]
    a, b = ipm.summary(), ref.summary()
    for key in ("peak_u_norm", "peak_q_norm"):
        assert np.allclose(a[key], b[key], rtol=0, atol=1e-5), (key, a[key], b[key])
