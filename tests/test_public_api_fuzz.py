"""Hypothesis fuzzing of the public entry points of fjms.model, fjms.lmi, fjms.controllers, fjms.closed_loop
and fjms.cli: with one argument replaced by an arbitrary value, only a valid result or an exception from
fjms.errors naming that argument comes out (never TypeError/KeyError/IndexError/LinAlgError, a cvxpy error
or a warning: pytest runs with filterwarnings=error).

No SDP is solved inside the fuzz loops: the solve entry points run with a stub backend that counts its calls,
and for an argument that is invalid the stub must not have been called (validation happens before any
solve). The one real solve is the module-scoped RCHC gain used to fuzz ``RCHC.step``.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fjms import Params, cli, closed_loop, controllers, lmi, model, plant
from fjms.errors import FjmsError, ParameterError, ScenarioError, ShapeError

P = Params()
M = model.lft_model(P)
DM = M.discretize(0.01)
MATS = lmi.model_matrices(DM)
X_SMALL = np.array([0.01, 0, 0.01, 0, 0, 0, 0, 0])
N_OK = np.eye(8) * 1e-3
K_OK = np.zeros((2, 8))

_HC = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=_HC)
FUZZ_FEW = settings(max_examples=15, deadline=None, suppress_health_check=_HC)

# --------------------------------------------------------------------------------------------- strategies
_floats = st.floats(allow_nan=True, allow_infinity=True)
JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    _floats,
    st.complex_numbers(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
    st.binary(max_size=3),
    st.lists(_floats, max_size=10),
    st.lists(st.text(max_size=2), min_size=1, max_size=3),
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, max_side=9), elements=_floats),
    hnp.arrays(np.complex128, hnp.array_shapes(min_dims=1, max_dims=2, max_side=8)),
    st.just(object()),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def vec(n: int) -> st.SearchStrategy:
    """Mostly right-sized float vectors (so the value checks, not only the shape checks, are exercised)."""
    return st.one_of(
        hnp.arrays(np.float64, (n,), elements=_floats),
        hnp.arrays(np.float64, (n,), elements=st.floats(-1e3, 1e3)),
        JUNK,
    )


def mat(shape: tuple[int, int]) -> st.SearchStrategy:
    return st.one_of(hnp.arrays(np.float64, shape, elements=_floats), JUNK)


# ---------------------------------------------------------------------------------------------- helpers
def outcome(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, FjmsError | None]:
    """(result, None) or (None, the FjmsError); any other exception fails the test."""
    try:
        return fn(*args, **kwargs), None
    except FjmsError as e:
        return None, e


def names(err: FjmsError, *args: str) -> None:
    msg = str(err)
    assert any(a in msg for a in args), f"{type(err).__name__} does not name {args}: {msg}"


class StubBackend:
    """A backend that solves nothing: counts calls and reports "unknown" (a solver error)."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, sdp, solver, opts):
        self.calls += 1
        return lmi.RawSolution("unknown", "solver_error", solver, None, -1, 0.0, "stub")


@pytest.fixture
def stub(monkeypatch):
    s = StubBackend()
    monkeypatch.setitem(lmi.BACKENDS, "fuzz_stub", s)
    return s


def _finite(a: Any) -> bool:
    return bool(np.all(np.isfinite(np.asarray(a, dtype=float))))


# ------------------------------------------------------------------------------------------------- model
@FUZZ
@given(arg=st.sampled_from(["params", "W", "disturbance"]), value=st.one_of(JUNK, vec(2), mat((8, 2))))
def test_fuzz_lft_model(arg: str, value: Any) -> None:
    kw = {"params": P, "W": (0.2, 0.2), "disturbance": "link_rate", arg: value}
    res, err = outcome(model.lft_model, **kw)
    if err is not None:
        names(err, arg)
        return
    assert isinstance(res, model.LFTModel)
    assert all(_finite(getattr(res, k)) for k in ("A", "Bu", "Bw", "E1", "F1", "C2", "E2"))
    assert all(0.0 < w < 1.0 for w in res.W)


@FUZZ
@given(name=JUNK, params=st.one_of(st.just(P), JUNK))
def test_fuzz_disturbance_matrix(name: Any, params: Any) -> None:
    res, err = outcome(model.disturbance_matrix, name, params)
    if err is not None:
        names(err, "disturbance", "params")
        return
    assert res.shape == (8, 2) and _finite(res)


@FUZZ
@given(params=st.one_of(st.just(P), JUNK), k=st.one_of(st.none(), vec(2)))
def test_fuzz_linearization(params: Any, k: Any) -> None:
    res, err = outcome(model.linearization, params, k)
    if err is not None:
        names(err, "params", "k")
        return
    A, Bu = res
    assert A.shape == (8, 8) and Bu.shape == (8, 2) and _finite(A) and _finite(Bu)


@FUZZ
@given(Ts=st.one_of(JUNK, st.floats(1e-6, 1e3)))
def test_fuzz_discretize(Ts: Any) -> None:
    res, err = outcome(M.discretize, Ts)
    if err is not None:
        names(err, "Ts")
        return
    assert isinstance(res, model.DiscreteLFTModel) and _finite(res.Ad) and res.Ts > 0


@FUZZ
@given(meth=st.sampled_from(["at", "stiffness", "exact_discrete", "d_at", "d_exact_discrete", "to_statespace"]),
       delta=st.one_of(vec(2), hnp.arrays(np.float64, (2,), elements=st.floats(-1e6, 1e6))))
def test_fuzz_delta_methods(meth: str, delta: Any) -> None:
    fn = getattr(DM, meth[2:]) if meth.startswith("d_") else getattr(M, meth)
    res, err = outcome(fn, delta)
    if err is not None:
        names(err, "delta")
        return
    if meth == "stiffness":
        assert res.shape == (2,) and _finite(res)
    elif meth.endswith("at"):
        assert all(_finite(v) for v in res.values())
    elif meth.endswith("exact_discrete"):
        assert _finite(res.Ad) and _finite(res.Bud)
        assert np.all(M.stiffness(res.delta) > 0)


# --------------------------------------------------------------------------------------------------- lmi
@FUZZ
@given(value=JUNK)
def test_fuzz_check_rho_f(value: Any) -> None:
    res, err = outcome(lmi.check_rho_f, value)
    if err is not None:
        names(err, "rho_f")
        assert isinstance(err, ParameterError)
        return
    assert isinstance(res, float) and math.isfinite(res) and res > 0


@FUZZ
@given(L=st.one_of(st.just(np.eye(8)), mat((8, 8))), s=st.one_of(st.just(np.ones(2)), vec(2)))
def test_fuzz_coordinates(L: Any, s: Any) -> None:
    res, err = outcome(lmi.Coordinates, L, s)
    if err is not None:
        names(err, "L", "s")
        return
    assert _finite(res.L) and np.all(res.s > 0)
    out, err = outcome(lmi.transform_matrices, MATS, res)
    if err is None:  # a nearly singular finite L may overflow its inverse: must say so, not warn
        assert set(out) == set(MATS)


@FUZZ
@given(N=st.one_of(mat((8, 8)), st.just(-np.eye(8))), Mbad=st.one_of(st.just(MATS), JUNK))
def test_fuzz_coordinates_from_N(N: Any, Mbad: Any) -> None:
    res, err = outcome(lmi.Coordinates.from_N, N, Mbad)
    if err is not None:
        names(err, "N", "M")
        return
    assert isinstance(res, lmi.Coordinates) and _finite(res.L)


@FUZZ
@given(K=st.one_of(mat((2, 8)), hnp.arrays(np.float64, (2, 8), elements=st.floats(-1e300, 1e300))),
       n_grid=st.one_of(st.just(2), JUNK))
def test_fuzz_schur_checks(K: Any, n_grid: Any) -> None:
    res, err = outcome(lmi.schur_checks, DM, K, n_grid)
    if err is not None:
        names(err, "K", "n_grid")
        return
    r_lft, r_ex = res
    assert r_lft >= 0 and r_ex >= 0 and not (math.isnan(r_lft) or math.isnan(r_ex))


@FUZZ
@given(arg=st.sampled_from(["N", "K", "rho"]), value=st.one_of(JUNK, mat((8, 8)), mat((2, 8))))
def test_fuzz_ellipsoid_bounds(arg: str, value: Any) -> None:
    kw = {"N": N_OK, "K": K_OK, "rho": 10.0, arg: value}
    res, err = outcome(lmi.ellipsoid_bounds, DM, **kw)
    if err is not None:
        names(err, arg)
        return
    assert res.shape == (4,) and not np.any(np.isnan(res))


def _candidate() -> tuple[dict, dict]:
    vals = {"N": N_OK, "R": np.zeros((2, 8)), "lam2": 4.0, "tc": np.ones(2), "rho": 1.0}
    data = {"inv_rho54": 0.1, "x": X_SMALL, "rho_bound": 10.0, "ck": 1.0}
    return vals, data


@FUZZ
@given(where=st.sampled_from(["values", "data"]),
       key=st.sampled_from(["N", "R", "lam2", "tc", "rho", "K", "inv_rho54", "x", "rho_bound", "ck"]),
       value=st.one_of(JUNK, mat((8, 8)), vec(8)), drop=st.booleans(),
       kind=st.sampled_from(["rchc", "rcmhhc", "bogus"]), form=st.sampled_from(["reduced", "paper", "x"]))
def test_fuzz_verify(where: str, key: str, value: Any, drop: bool, kind: str, form: str) -> None:
    """verify() on a malformed candidate: typed error naming the entry, or a Verification (never raises on NaN)."""
    vals, data = _candidate()
    if form == "paper":
        vals["vc"] = np.ones((4, 2))
    d = vals if where == "values" else data
    if drop:
        d.pop(key, None)
    else:
        d[key] = value
    res, err = outcome(lmi.verify, DM, vals, kind=kind, form=form, with_56=kind == "rcmhhc", data=data,
                       rho_f=10.0, n_grid=2)
    if err is not None:
        names(err, key, "kind", "form")
        return
    assert isinstance(res, lmi.Verification) and isinstance(res.passed, bool)


@FUZZ
@given(kind=st.one_of(st.sampled_from(["rchc", "rcmhhc"]), JUNK), form=st.one_of(st.sampled_from(["reduced", "paper"]), JUNK),
       with_56=st.one_of(st.booleans(), JUNK), drop=st.sampled_from([None, "N", "R", "tc", "x", "rho", "Ad"]))
def test_fuzz_lmi_blocks_and_get_sdp(kind: Any, form: Any, with_56: Any, drop: str | None) -> None:
    vals, data = _candidate()
    v = {**vals, "inv_rho54": 0.1, "x": X_SMALL, "ck": 1.0, "vc": np.ones((4, 2))}
    Mx = dict(MATS)
    if drop is not None:
        (Mx if drop == "Ad" else v).pop(drop)
    res, err = outcome(lmi.lmi_blocks, Mx, v, kind=kind, form=form, with_56=with_56 is True)
    if err is not None:
        names(err, "kind", "form", "missing")
    else:
        assert all(np.all(np.isfinite(m)) for ms in res.values() for m in ms)
    valid_kind = isinstance(kind, str) and kind in ("rchc", "rcmhhc")  # JUNK may be an array: no bare `in`
    valid_form = isinstance(form, str) and form in ("reduced", "paper")
    if isinstance(with_56, bool) and valid_kind and valid_form:
        return  # valid: compiling is not what this test is about (test_lmi covers it)
    res, err = outcome(lmi.get_sdp, kind, form, with_56)
    assert err is not None
    names(err, "kind", "form", "with_56")


_SOLVE_ARGS = {
    "rho_f": st.one_of(JUNK, st.floats(1e-3, 1e3)),
    "form": JUNK,
    "solver": JUNK,
    "backend": JUNK,
    "solver_opts": JUNK,
    "coords": JUNK,
    "max_stages": JUNK,
    "retry_seeds": JUNK,
}
_RCMHHC_ARGS = {**_SOLVE_ARGS, "x": vec(8), "sigma": JUNK, "ck": JUNK, "chi1": JUNK, "chi2": JUNK,
                "constraint_mode": JUNK}


@FUZZ
@given(data=st.data())
def test_fuzz_solve_rchc_validates_before_solving(stub, data) -> None:
    arg = data.draw(st.sampled_from(sorted(_SOLVE_ARGS)))
    value = data.draw(_SOLVE_ARGS[arg])
    stub.calls = 0
    kw = {"rho_f": 10.0, "backend": "fuzz_stub", "max_stages": 1, arg: value}
    res, err = outcome(lmi.solve_rchc, DM, **kw)
    if err is not None:
        names(err, arg)
        assert stub.calls == 0, "an invalid argument reached the solver"
        return
    assert isinstance(res, lmi.LMISolution) and not res.accepted and res.K is None


@FUZZ
@given(data=st.data())
def test_fuzz_solve_rcmhhc_validates_before_solving(stub, data) -> None:
    arg = data.draw(st.sampled_from(sorted(_RCMHHC_ARGS)))
    value = data.draw(_RCMHHC_ARGS[arg])
    stub.calls = 0
    kw = {"x": X_SMALL, "sigma": 1.0, "backend": "fuzz_stub", "max_stages": 1, arg: value}
    res, err = outcome(lmi.solve_rcmhhc, DM, **kw)
    if err is not None:
        names(err, arg, "chi1 and chi2")
        assert stub.calls == 0, "an invalid argument reached the solver"
        return
    assert isinstance(res, lmi.LMISolution) and not res.accepted and res.K is None


@FUZZ
@given(which=st.sampled_from(lmi._MATRIX_NAMES), value=JUNK, drop=st.booleans())
def test_fuzz_dmodel_matrices(stub, which: str, value: Any, drop: bool) -> None:
    """A model with a missing/malformed matrix is refused by name before any solve."""

    class D:
        pass

    d = D()
    for k in lmi._MATRIX_NAMES:
        setattr(d, k, getattr(DM, k))
    d.exact_discrete = DM.exact_discrete
    if drop:
        delattr(d, which)
    else:
        setattr(d, which, value)
    for fn in (lambda: lmi.solve_rchc(d, backend="fuzz_stub", max_stages=1), lambda: controllers.RCHC(d),
               lambda: controllers.RCMHHC(d)):
        stub.calls = 0
        res, err = outcome(fn)
        if err is not None:
            names(err, which, "dmodel")
            assert stub.calls == 0, "an invalid model reached the solver"
        else:
            assert not drop


# ------------------------------------------------------------------------------------------- controllers
_CTRL_ARGS = {
    "rho_f": JUNK, "solver": JUNK, "form": JUNK, "backend": JUNK, "retry_solver": JUNK, "solver_opts": JUNK,
}
_RCMHHC_CTRL_ARGS = {**_CTRL_ARGS, "chi1": JUNK, "chi2": JUNK, "constraint_mode": JUNK, "sigma_max": JUNK,
                     "max_sigma_tries": JUNK}


@FUZZ
@given(data=st.data(), cls=st.sampled_from(["RCHC", "RCMHHC"]))
def test_fuzz_controller_constructors(data, cls: str) -> None:
    table = _CTRL_ARGS if cls == "RCHC" else _RCMHHC_CTRL_ARGS
    arg = data.draw(st.sampled_from(sorted(table)))
    value = data.draw(table[arg])
    res, err = outcome(getattr(controllers, cls), DM, **{arg: value})
    if err is not None:
        names(err, arg, "chi1 and chi2")
        return
    assert isinstance(res, getattr(controllers, cls))


@pytest.fixture(scope="module")
def rchc_solved():
    c = controllers.RCHC(DM)
    c.reset(np.zeros(8))  # the one real SDP solve of this file
    return c


@FUZZ
@given(x=st.one_of(vec(8), hnp.arrays(np.float64, (8, 1), elements=st.floats(-1.0, 1.0))))
def test_fuzz_rchc_step(rchc_solved, x: Any) -> None:
    res, err = outcome(rchc_solved.step, x)
    if err is not None:
        names(err, "x")
        assert isinstance(err, (ParameterError, ShapeError))
        return
    K, rec = res
    assert K.shape == (2, 8) and _finite(K) and rec.verified and rec.certified
    np.testing.assert_array_equal(K, rchc_solved.K)


@FUZZ_FEW
@given(x=st.one_of(vec(8), hnp.arrays(np.float64, (8,), elements=st.floats(-0.05, 0.05))))
def test_fuzz_rcmhhc_step_validates_before_solving(stub, x: Any) -> None:
    c = controllers.RCMHHC(DM, backend="fuzz_stub", retry_solver=None, max_sigma_tries=1)
    stub.calls = 0
    res, err = outcome(c.step, X_SMALL)
    assert err is not None and "reset" in str(err) and stub.calls == 0  # step before reset
    stub.calls = 0
    res, err = outcome(c.reset, x)
    if err is not None:
        names(err, "x0")
        assert stub.calls == 0
        return
    stub.calls = 0
    res, err = outcome(c.step, x)
    # x is valid here: the stub solves nothing, so the k = 0 RCHC fallback has no solution either
    assert err is not None and stub.calls > 0 and "no verified solution" in str(err)


@FUZZ
@given(x=vec(8))
def test_fuzz_rcmhhc_public_helpers(x: Any) -> None:
    c = controllers.RCMHHC(DM)
    res, err = outcome(c.fallback_sigma, x)
    assert err is not None  # no H_{k-1} yet, or bad x
    res, err = outcome(c.sigma_schedule, x)
    if err is not None:
        names(err, "x")
        return
    assert res[0] == 0.0 and all(b > a for a, b in zip(res, res[1:]))


# ------------------------------------------------------------------------------------------- closed_loop
_SCENARIO_KEYS = [f.name for f in dataclasses.fields(closed_loop.Scenario)]


@FUZZ
@given(key=st.sampled_from(_SCENARIO_KEYS), value=st.one_of(JUNK, st.lists(st.lists(_floats, max_size=4),
                                                                          max_size=3)))
def test_fuzz_scenario(key: str, value: Any) -> None:
    res, err = outcome(closed_loop.Scenario, **{key: value})
    if err is not None:
        assert isinstance(err, ScenarioError)
        names(err, key)
        return
    w = res.disturbance_sequence()
    assert w.shape == (res.steps, 2)
    ks, err = outcome(res.stiffness_sequence, P)
    if err is None:
        assert ks.shape == (res.steps, 2) and np.all(ks > 0) and _finite(ks)
    assert closed_loop.Scenario.from_dict(res.to_dict()) == res


@FUZZ
@given(d=st.one_of(JUNK, st.dictionaries(st.sampled_from(_SCENARIO_KEYS + ["bogus"]), JUNK, max_size=3)))
def test_fuzz_scenario_from_dict(d: Any) -> None:
    res, err = outcome(closed_loop.Scenario.from_dict, d)
    if err is not None:
        assert isinstance(err, ScenarioError)
        return
    assert isinstance(res, closed_loop.Scenario)


@FUZZ
@given(path=JUNK, params=st.one_of(st.just(P), JUNK))
def test_fuzz_scenario_io_and_params(path: Any, params: Any) -> None:
    res, err = outcome(closed_loop.Scenario.from_toml, path)
    assert err is not None or isinstance(res, closed_loop.Scenario)
    sc = closed_loop.Scenario(disturbance="link_torque")
    for fn in (sc.stiffness_sequence, sc.Bw):
        res, err = outcome(fn, params)
        if err is not None:
            names(err, "params")


@FUZZ
@given(arg=st.sampled_from(["name", "scenario", "params", "W", "kw"]), value=JUNK,
       kwname=st.sampled_from(["foo", "chi1", "solver", "rho_f", "sigma_max"]))
def test_fuzz_build_controller(arg: str, value: Any, kwname: str) -> None:
    """build_controller only builds (no solve): typed errors for a bad name/scenario/params/W/keyword."""
    kw: dict[str, Any] = {"name": "rcmhhc", "scenario": closed_loop.Scenario(), "params": P, "W": (0.2, 0.2)}
    extra: dict[str, Any] = {}
    if arg == "kw":
        extra[kwname] = value
    else:
        kw[arg] = value
    name = kw.pop("name")
    res, err = outcome(closed_loop.build_controller, name, **kw, **extra)
    if err is not None:
        names(err, kwname if arg == "kw" else arg, "controller name", "chi1 and chi2")
        return
    assert isinstance(res, (controllers.RCHC, controllers.RCMHHC))


class _Ctrl:
    """reset/step protocol returning a fuzzed gain/record/return value."""

    def __init__(self, out: Any) -> None:
        self.out = out

    def reset(self, x0: Any) -> None:
        pass

    def step(self, x: Any) -> Any:
        return self.out


class _Rec:
    def __init__(self, **kw: Any) -> None:
        self.__dict__.update(kw)


SHORT = closed_loop.Scenario(steps=4, w_windows=((0, 3, 1.0),), stiffness=((0, 1.0, 1.0), (2, 1.6, 0.8)))


@FUZZ
@given(K=st.one_of(JUNK, hnp.arrays(np.float64, (2, 8), elements=st.one_of(_floats, st.floats(-1e3, 1e3)))),
       field=st.sampled_from(["lam", "sigma", "verified", "certified", "status"]), fval=JUNK,
       shape=st.sampled_from(["tuple", "single", "triple"]))
def test_fuzz_run_never_feeds_nan_to_the_plant(K: Any, field: str, fval: Any, shape: str) -> None:
    """run() with a controller returning anything: typed error or a result; the plant never sees NaN/inf."""
    calls: list[bool] = []
    orig_step, orig_dyn = plant.rk4_step, plant.dynamics

    def guarded_step(x, u, w, **kw):
        ok = all(_finite(v) for v in (x, u, w, kw["k"]))
        calls.append(ok)
        return orig_step(x, u, w, **kw)

    def guarded_dyn(x, u, w, **kw):
        calls.append(all(_finite(v) for v in (x, u, w, kw["k"])))
        return orig_dyn(x, u, w, **kw)

    rec = _Rec(lam=1.0, rho=10.0, sigma=0.0, solve_time=0.0, ellipsoid=0.0, verified=True, fallback=False,
               certified=True, status="optimal")
    setattr(rec, field, fval)
    out = {"tuple": (K, rec), "single": K, "triple": (K, rec, None)}[shape]
    plant.rk4_step, plant.dynamics = guarded_step, guarded_dyn
    try:
        res, err = outcome(closed_loop.run, _Ctrl(out), SHORT)
    finally:
        plant.rk4_step, plant.dynamics = orig_step, orig_dyn
    assert all(calls), "a non-finite value reached the plant"
    if err is not None:
        assert isinstance(err, (ParameterError, ShapeError)), err
        return
    n = res.steps_run
    assert -1 <= res.diverged_at <= SHORT.steps
    assert _finite(res.x[:n]) and _finite(res.u[:n]) and _finite(res.K[:n])
    if res.diverged_at < 0:
        assert _finite(res.x)
    np.testing.assert_allclose(res.u[:n], np.einsum("kij,kj->ki", res.K[:n], res.x[:n]))


@FUZZ
@given(arg=st.sampled_from(["controller", "scenario", "params", "W", "progress", "batched"]), value=JUNK)
def test_fuzz_run_arguments(arg: str, value: Any) -> None:
    kw: dict[str, Any] = {"controller": _Ctrl((K_OK, None)), "scenario": SHORT}
    kw[arg] = value
    ctrl = kw.pop("controller")
    res, err = outcome(closed_loop.run, ctrl, **kw)
    if err is not None:
        names(err, arg, "controller", "scenario key")
        return
    assert isinstance(res, closed_loop.ClosedLoopResult) and res.x.shape == (res.scenario.steps + 1, 8)


# ----------------------------------------------------------------------------------------------------- cli
_BAD_TOML = {
    "steps": ["0", "-3", "1.5", "\"a\"", "[1]", "20000000"],
    "Ts": ["0.0", "-0.01", "\"x\"", "nan", "inf"],
    "substeps": ["0", "2.5"],
    "x0": ["[1, 2]", "\"a\"", "[nan, 0, 0, 0, 0, 0, 0, 0]"],
    "disturbance": ["\"wind\"", "3"],
    "w_amplitude": ["-1.0", "inf"],
    "w_windows": ["[[0, 200, 1.0]]", "[[5, 2, 1.0]]", "[[0, 10, 1.0], [5, 20, 1.0]]", "3"],
    "stiffness": ["[[1, 1.0, 1.0]]", "[[0, -1.0, 1.0]]", "[[0, 1.0]]", "[]", "[[0, 1e308, 1.0]]"],
    "rho_f": ["0", "-3", "\"ten\""],
    "chi1": ["-0.1"],
    "chi2": ["-1.0"],
    "constraint_mode": ["\"strict\"", "1"],
    "bogus_key": ["1"],
    "Ts ": ["1e6"],  # valid for Scenario, rejected by the model: still a bad scenario (exit 2)
}


@FUZZ
@given(key=st.sampled_from(sorted(_BAD_TOML)), data=st.data())
def test_fuzz_cli_bad_scenario_exits_2(key: str, data, capsys) -> None:
    value = data.draw(st.sampled_from(_BAD_TOML[key]))
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "s.toml"
        f.write_text(f"{key.strip()} = {value}\n")
        code = cli.main(["paper", "--out", str(Path(d) / "o"), "--scenario", str(f), "--quiet",
                         "--controller", "rchc"])
        err = capsys.readouterr().err
        assert code == cli.EXIT_USAGE, err
        assert "error" in err and (key.strip() in err or "TOML" in err), err
        assert not (Path(d) / "o" / "summary.json").exists()


@FUZZ
@given(argv=st.lists(st.text(max_size=8), max_size=4))
def test_fuzz_cli_arguments(argv: list[str], capsys) -> None:
    """Arbitrary argv never runs anything heavy: it exits 0 (help/version) or 2 with a usage message."""
    if argv and argv[0] in ("paper", "campaign", "report", "worst-case"):
        argv = ["--bogus-option"] + argv
    code = cli.main(argv)
    cap = capsys.readouterr()
    assert code in (cli.EXIT_OK, cli.EXIT_USAGE)
    if code == cli.EXIT_USAGE:
        assert "usage" in cap.err
