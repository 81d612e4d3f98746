"""The Rust verification (``fjms._core.LmiVerifier``, rust/src/verify) against the numpy reference of
:func:`fjms.lmi.verify` (``engine="numpy"``).

Candidates: every call of ``verify`` made by the moving-horizon controller (and its RCHC fallback gain)
along the committed closed loops of the benches (benches/data/sdp_states.csv, loaded as
benches/sdp_bench.py does), plus perturbed and failing ones made from them. Both engines must agree on
pass/fail, on the reasons (their words, and their numbers through the reported fields) and on every
reported number to a tight tolerance; the Rust one must never pass a candidate the numpy one rejects.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from fjms import lmi
from fjms._core import LmiVerifier
from fjms.errors import ParameterError, ShapeError
from fjms.lmi import solve as lmi_solve
from fjms.lmi import verification as V
from fjms.model import lft_model

BENCHES = Path(__file__).resolve().parents[1] / "benches"

#: Tolerances of the agreement: λ_min/‖M‖₂ lie in [-1, 1] (absolute); spectral radii and the ellipsoid
#: bounds relative. The largest differences measured on all 350 steps are in the report of
#: test_every_step_of_the_benches_agrees (printed with -s).
TOL_EIG = 1e-11
TOL_RHO = 1e-11
TOL_ZINF = 1e-10


def _sdp_bench():
    spec = importlib.util.spec_from_file_location("_sdp_bench_for_tests", BENCHES / "sdp_bench.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _record(runs: dict[str, int | None], monkeypatch) -> list[tuple]:
    """Every (dmodel, values, keyword arguments) ``lmi.verify`` is called with along the committed
    closed loops ``runs`` (name → number of steps, None = all), the controller as sdp_bench replays it."""
    bench = _sdp_bench()
    states = bench.load_states()
    calls: list[tuple] = []
    orig = lmi_solve.verify

    def spy(dmodel, values, **kw):
        calls.append((dmodel, {k: (None if v is None else np.array(v, dtype=float)) for k, v in values.items()},
                      {k: (dict(v) if k == "data" else v) for k, v in kw.items()}))
        return orig(dmodel, values, **kw)

    monkeypatch.setattr(lmi_solve, "verify", spy)
    scens = bench.scenarios()
    for name, steps in runs.items():
        xs = states[name] if steps is None else states[name][:steps]
        ctrl = bench.controller(scens[name], "ipm")
        ctrl.reset(xs[0])
        for x in xs:
            ctrl.step(x)
    monkeypatch.setattr(lmi_solve, "verify", orig)
    return calls


_NUM = re.compile(r"[-+]?(?:\d+\.?\d*(?:e[-+]\d+)?|inf|nan)")


def _template(reason: str) -> str:
    return _NUM.sub("#", reason)


def _agree(dmodel, values, kw, diffs: dict[str, float] | None = None, exact: bool = True) -> tuple:
    """Both engines on one candidate; ``exact=False`` (a candidate with NaN/inf entries): both fail,
    nothing else compared (the numpy engine's Cholesky does not refuse a NaN N, so it does not say
    "N not positive definite"; the Rust one does)."""
    a = lmi.verify(dmodel, values, engine="rust", **kw)
    b = lmi.verify(dmodel, values, engine="numpy", **kw)
    assert a.passed == b.passed, (a.reasons, b.reasons)
    if not exact:
        assert not a.passed and a.reasons
        return a, b
    assert [_template(r) for r in a.reasons] == [_template(r) for r in b.reasons], (a.reasons, b.reasons)
    assert list(a.lmi_min_eig) == list(b.lmi_min_eig)
    pairs = [("min_eig", a.min_eig, b.min_eig), ("min_eig_scaled", a.min_eig_scaled, b.min_eig_scaled)]
    pairs += [(f"lmi {k}", a.lmi_min_eig[k], b.lmi_min_eig[k]) for k in b.lmi_min_eig]
    for name, x, y in pairs:
        if np.isfinite(y) or np.isfinite(x):
            d = abs(x - y)
            assert d <= TOL_EIG, (name, x, y)
            if diffs is not None:
                diffs[name.split()[0]] = max(diffs.get(name.split()[0], 0.0), d)
        else:
            assert x == y, (name, x, y)
    for name, x, y in (("rho_lft", a.rho_lft, b.rho_lft), ("rho_exact", a.rho_exact, b.rho_exact)):
        if np.isfinite(y):
            d = abs(x - y) / max(1.0, abs(y))
            assert d <= TOL_RHO, (name, x, y)
            if diffs is not None:
                diffs[name] = max(diffs.get(name, 0.0), d)
        else:
            assert x == y, (name, x, y)
    assert (a.zinf_bound is None) == (b.zinf_bound is None)
    if b.zinf_bound is not None:
        fin = np.isfinite(b.zinf_bound)
        assert np.array_equal(fin, np.isfinite(a.zinf_bound))
        np.testing.assert_allclose(a.zinf_bound[fin], b.zinf_bound[fin], rtol=TOL_ZINF, atol=0.0)
    return a, b


@pytest.fixture(scope="module")
def paper_calls():
    mp = pytest.MonkeyPatch()
    try:
        return _record({"paper": 40}, mp)
    finally:
        mp.undo()


def test_the_first_steps_of_the_paper_run_agree(paper_calls):
    assert len(paper_calls) >= 40
    kinds = {kw["kind"] for _, _, kw in paper_calls}
    assert kinds == {"rchc", "rcmhhc"}
    passed = 0
    for dmodel, values, kw in paper_calls:
        a, _ = _agree(dmodel, values, kw)
        passed += a.passed
    assert passed >= 40


@pytest.mark.slow
def test_every_step_of_the_benches_agrees(monkeypatch):
    calls = _record({name: None for name in ("paper", "seed0", "seed1", "seed2", "seed3")}, monkeypatch)
    assert len(calls) >= 350
    diffs: dict[str, float] = {}
    for dmodel, values, kw in calls:
        _agree(dmodel, values, kw, diffs)
    print(f"\n{len(calls)} candidates; largest differences (rust - numpy): {diffs}")


def _perturbed(values: dict, kw: dict, rng: np.random.Generator) -> list[tuple[str, dict, dict]]:
    """Failing and perturbed variants of an accepted candidate."""
    out = []
    N = values["N"]
    w, U = np.linalg.eigh(0.5 * (N + N.T))
    v = dict(values)
    v["N"] = N - 2.0 * w[0] * np.outer(U[:, 0], U[:, 0])  # one eigenvalue −λ_min: not PD
    out.append(("N not PD", v, kw))
    v = dict(values)
    v["K"] = values["K"] * 50.0
    out.append(("K destabilising", v, kw))
    v = dict(values)
    v["K"] = values["K"] + 1e3 * rng.standard_normal(values["K"].shape)
    out.append(("K random", v, kw))
    v = dict(values)
    v["lam2"] = values["lam2"] * (1.0 - 1e-3)
    out.append(("lam2 short", v, kw))
    if "rho" in values and float(values["rho"]) > 1e-6:
        v = dict(values)
        v["rho"] = values["rho"] * (1.0 - 1e-3)
        out.append(("rho short", v, kw))
        d = dict(kw["data"])
        d["rho_bound"] = float(values["rho"]) * (1.0 - 1e-6)
        out.append(("rho_bound", values, {**kw, "data": d}))
        if "ck" in d:
            d = dict(kw["data"])
            d["ck"] = 0.0
            out.append(("ck", values, {**kw, "data": d}))
    v = dict(values)
    v["tc"] = -values["tc"]
    out.append(("tc negative", v, kw))
    v = dict(values)
    v["N"] = N.copy()
    v["N"][0, 3] = np.nan
    out.append(("N nan", v, kw))
    v = dict(values)
    v["K"] = np.full_like(values["K"], 1e200)
    out.append(("K huge", v, kw))
    v = dict(values)
    v.pop("K")
    out.append(("K from R N^-1", v, kw))
    for eps in (1e-9, 1e-7, 1e-5, 1e-3):
        v = dict(values)
        S = rng.standard_normal(N.shape)
        v["N"] = N + eps * np.linalg.norm(N, 2) * 0.5 * (S + S.T)
        v["R"] = values["R"] * (1.0 + eps * rng.standard_normal(values["R"].shape))
        v.pop("K")
        out.append((f"random {eps:g}", v, kw))
    return out


def test_perturbed_and_failing_candidates_agree(paper_calls):
    rng = np.random.default_rng(7)
    accepted = [c for c in paper_calls if lmi.verify(c[0], c[1], engine="numpy", **c[2]).passed]
    rejected = set()
    for dmodel, values, kw in accepted[::4]:
        for label, v, k in _perturbed(values, kw, rng):
            a, b = _agree(dmodel, v, k, exact=label not in ("N nan",))
            assert not (a.passed and not b.passed), label
            if not b.passed:
                rejected.add(label)
    # the failing variants do fail (the test is not vacuous)
    assert {"N not PD", "K destabilising", "lam2 short", "rho short", "rho_bound", "tc negative", "N nan",
            "K huge"} <= rejected


def test_the_broken_candidates_of_test_lmi_agree():
    """tests/test_lmi.py's real, perturbed and broken candidates (NaN, 1e300, 1e307 entries, both
    kinds and forms, three grids): the same decisions; reasons alike up to their numbers, which agree
    through the reported fields (a finite radius of 1e305 is printed with all its digits)."""
    import test_lmi as T

    dm = lft_model(disturbance="link_rate").discretize(0.01)
    x = np.array([0.008, -0.05, -0.006, 0.07, 0.008, -0.05, -0.006, 0.07])
    cases = [("rchc", "reduced", False, lmi.solve_rchc(dm, T.RHO_F), {"inv_rho54": 1.0 / T.RHO_F}, T.RHO_F)]
    for ck, form in ((None, "reduced"), (30.0, "paper")):
        sol = lmi.solve_rcmhhc(dm, x, sigma=1.0, ck=ck, form=form)
        data = {"x": x, "rho_bound": 2.0 * T.RHO_F, "inv_rho54": 1.0 / T.RHO_F, **({"ck": ck} if ck is not None else {})}
        cases.append(("rcmhhc", form, ck is not None, sol, data, None))
    n = 0
    for kind, form, with_56, sol, data, rho_f in cases:
        for values in T.candidates(sol, kind):
            for n_grid in (5, 0):
                kw = dict(kind=kind, form=form, with_56=with_56, data=data, rho_f=rho_f, n_grid=n_grid)
                _agree(dm, values, kw)
                n += 1
    assert n >= 80


def test_blocks_equal_the_formulation(paper_calls):
    """The Rust transcription of the LMIs equals lmi_blocks' numpy side, for both kinds and forms."""
    dmodel = paper_calls[0][0]
    M = lmi.model_matrices(dmodel)
    ver = V._rust_verifier(dmodel, 5)
    rng = np.random.default_rng(3)
    for kind in ("rchc", "rcmhhc"):
        for form in ("reduced", "paper"):
            for with_56 in (False, True):
                S = rng.standard_normal((8, 8))
                v = {"N": S @ S.T + np.eye(8), "R": rng.standard_normal((2, 8)), "lam2": 3.0,
                     "tc": rng.uniform(0.5, 2, 2), "vc": rng.uniform(0.5, 2, (4, 2)), "inv_rho54": 0.1,
                     "rho": 2.5, "x": rng.standard_normal(8), "ck": 4.0}
                want = lmi.lmi_blocks(M, v, kind=kind, form=form, with_56=with_56)
                got = ver.blocks(kind, form, with_56, v["N"], v["R"], v["lam2"], v["tc"], v["inv_rho54"],
                                 vc=v["vc"] if form == "paper" else None, rho=v["rho"] if kind == "rcmhhc" else None,
                                 x=v["x"] if kind == "rcmhhc" else None, rho_bound=10.0, ck=v["ck"], rho_f=10.0)
                names = [name if len(g) == 1 else f"{name}_{j + 1}" for name, g in want.items() for j in range(len(g))]
                mats = [m for g in want.values() for m in g]
                assert [n for n, _ in got] == names
                for (name, g), w in zip(got, mats):
                    np.testing.assert_allclose(g, w, rtol=1e-13, atol=1e-13 * np.abs(w).max(), err_msg=name)


def test_rust_is_the_default_engine(paper_calls):
    dmodel, values, kw = paper_calls[5]
    a = lmi.verify(dmodel, values, **kw)
    b = lmi.verify(dmodel, values, engine="rust", **kw)
    assert a.lmi_min_eig == b.lmi_min_eig and a.reasons == b.reasons and a.rho_exact == b.rho_exact


def test_the_verifier_follows_a_replaced_model_matrix(paper_calls):
    dmodel = paper_calls[0][0]
    dm2 = lft_model(disturbance="link_rate").discretize(0.01)
    assert V._rust_verifier(dm2, 5) is V._rust_verifier(dm2, 5)
    assert V._rust_verifier(dm2, 5) is not V._rust_verifier(dm2, 3)
    assert V._rust_verifier(dm2, 3).n_exact == 9 and V._rust_verifier(dm2, 0).n_exact == 4
    assert dmodel is not dm2


def test_bad_input_raises_named_errors(paper_calls):
    dmodel, values, kw = next(c for c in paper_calls if c[2]["kind"] == "rcmhhc" and c[2]["with_56"])
    data = kw["data"]
    kw = {k: v for k, v in kw.items() if k != "data"}

    def call(values=values, data=data, **over):
        return lmi.verify(dmodel, values, data=data, **{**kw, **over})

    with pytest.raises(ParameterError, match="engine"):
        call(engine="fortran")
    with pytest.raises(ParameterError, match="kind"):
        call(kind="mpc")
    with pytest.raises(ParameterError, match="values is missing 'N'"):
        call(values={k: v for k, v in values.items() if k != "N"})
    with pytest.raises(ParameterError, match="data is missing 'ck'"):
        call(data={k: v for k, v in data.items() if k != "ck"})
    with pytest.raises(ShapeError, match=r"values\['N'\] must have shape \(8, 8\)"):
        call(values={**values, "N": np.eye(7)})
    with pytest.raises(ShapeError, match=r"values\['K'\]"):
        call(values={**values, "K": np.zeros((8, 2))})
    with pytest.raises(ShapeError, match=r"values\['tc'\]"):
        call(values={**values, "tc": [1.0, 2.0, 3.0]})
    with pytest.raises(ParameterError, match=r"values\['N'\]"):
        call(values={**values, "N": values["N"] + 0j})
    with pytest.raises(ParameterError, match=r"values\['lam2'\]"):
        call(values={**values, "lam2": "big"})
    with pytest.raises(ParameterError, match=r"data\['x'\]"):
        call(data={**data, "x": np.full(8, np.nan)})
    with pytest.raises(ParameterError, match=r"data\['x'\]"):
        call(data={**data, "x": np.full(8, 1e101)})
    with pytest.raises(ShapeError, match=r"data\['x'\]"):
        call(data={**data, "x": np.zeros(7)})
    with pytest.raises(ParameterError, match=r"data\['inv_rho54'\]"):
        call(data={**data, "inv_rho54": -1.0})
    with pytest.raises(ParameterError, match=r"data\['rho_bound'\]"):
        call(data={**data, "rho_bound": np.inf})
    with pytest.raises(ParameterError, match="n_grid"):
        call(n_grid=-1)
    with pytest.raises(ParameterError, match="rho_f"):
        lmi.verify(dmodel, values, kind="rchc", form="reduced", with_56=False, data=data)
    with pytest.raises(ParameterError, match="dmodel"):
        lmi.verify(object(), values, data=data, **kw)
    # a list (not an ndarray) is converted, as the numpy engine does
    a = call(values={**values, "N": values["N"].tolist()})
    b = call(values={**values, "N": values["N"].tolist()}, engine="numpy")
    assert a.passed == b.passed


def test_the_core_refuses_malformed_models():
    dm = lft_model().discretize(0.01)
    M = lmi.model_matrices(dm)
    ex_a, ex_b = np.zeros((3, 8, 8)), np.zeros((3, 8, 2))
    with pytest.raises(ShapeError, match="dmodel.Bud"):
        LmiVerifier({**M, "Bud": np.zeros((7, 2))}, ex_a, ex_b, 1e100)
    with pytest.raises(ParameterError, match="dmodel.Cinfd"):
        LmiVerifier({k: v for k, v in M.items() if k != "Cinfd"}, ex_a, ex_b, 1e100)
    with pytest.raises(ParameterError, match=r"dmodel.Ad\[0\]"):
        LmiVerifier({**M, "Ad": np.full((8, 8), np.nan)}, ex_a, ex_b, 1e100)
    with pytest.raises(ShapeError, match="exact_bud"):
        LmiVerifier(M, ex_a, np.zeros((2, 8, 2)), 1e100)
    with pytest.raises(ShapeError, match="exact_ad"):
        LmiVerifier(M, np.zeros((3, 8)), ex_b, 1e100)
    assert LmiVerifier(M, ex_a, ex_b, 1e100).dims == (8, 2, 2, 2, 2, 4)
