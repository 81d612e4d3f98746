"""Tests of fjms.campaign: plan, runner (processes, Dask), store, faults, evaluators, worst-case search.

The machinery tests use LinearTestEvaluator (a cheap deterministic case function) so that they exercise
plan/runner/store only; the evaluator tests at the end run the real plant and controllers on few, short cases.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fjms
from fjms import campaign
from fjms.campaign import EXECUTION_COLUMNS, CampaignConfig, LinearTestEvaluator
from fjms.errors import ParameterError

PYTHON_DIR = str(Path(fjms.__file__).absolute().parent.parent)  # the directory holding the fjms package


def _ev(n=8, seed=3, **kw):
    cfg = CampaignConfig(n=n, seed=seed, **kw)
    return LinearTestEvaluator(cfg, steps=30, batch_size=2)


def _run(out, n=8, seed=3, workers=1, **kw):
    opts = {k: kw.pop(k) for k in list(kw) if k in ("random_phase", "x0_scale", "disturbance_scale", "delta", "delta_scale")}
    return campaign.run(out, n, seed, evaluator=_ev(n, seed, **opts), workers=workers, **opts, **kw)


def _rows(out):
    df = pd.read_parquet(Path(out) / "runs.parquet")
    return df.drop(columns=[c for c in EXECUTION_COLUMNS if c in df]).sort_values("case_id").reset_index(drop=True)


# ------------------------------------------------------------------------------------------------- plan
def test_case_draws_come_from_the_spawned_seed_sequence():
    cfg = CampaignConfig(n=10, seed=12345, random_phase=True, x0_scale=2.0, disturbance_scale=0.5, delta_scale=2.0)
    cases = campaign.plan(cfg)
    children = np.random.SeedSequence(12345).spawn(10)
    for i in (0, 3, 9):
        u = np.random.default_rng(children[i]).random(9)
        c = cases[i]
        assert c.case_id == i
        assert c.delta == pytest.approx((2.0 * (2 * u[0] - 1), 2.0 * (2 * u[1] - 1)), abs=0, rel=1e-15)
        assert c.amplitude_scale == pytest.approx(0.5 * u[2], rel=1e-15)
        assert c.phase == pytest.approx(2 * math.pi * u[3], rel=1e-15)
        q1, dq1, q2, dq2 = 0.02 * (2 * u[4] - 1), 0.2 * (2 * u[5] - 1), 0.02 * (2 * u[6] - 1), 0.2 * (2 * u[7] - 1)
        assert c.x0_offset == pytest.approx((q1, dq1, q2, dq2, q1, dq1, q2, dq2), rel=1e-14)


def test_a_case_depends_only_on_seed_and_id():
    small = campaign.plan(CampaignConfig(n=5, seed=7, random_phase=True, x0_scale=1.0))
    large = campaign.plan(CampaignConfig(n=500, seed=7, random_phase=True, x0_scale=1.0))
    picked = campaign.plan(CampaignConfig(n=500, seed=7, random_phase=True, x0_scale=1.0), ids=[4, 2])
    assert small == large[:5]
    assert picked == [large[4], large[2]]
    other = campaign.plan(CampaignConfig(n=5, seed=8, random_phase=True, x0_scale=1.0))
    assert all(a.delta != b.delta for a, b in zip(small, other))


def test_options_do_not_shift_other_draws():
    a = campaign.plan(CampaignConfig(n=6, seed=1))
    b = campaign.plan(CampaignConfig(n=6, seed=1, random_phase=True, x0_scale=1.0))
    assert [c.delta for c in a] == [c.delta for c in b]
    assert [c.phase for c in a] == [None] * 6
    assert all(c.x0_offset == (0.0,) * 8 for c in a)


def test_delta_designs_cover_their_sets():
    F = 2.5
    v = campaign.plan(CampaignConfig(n=8, seed=0, delta="vertices", delta_scale=F))
    assert [c.delta for c in v[:4]] == [(-F, -F), (F, -F), (-F, F), (F, F)]
    assert [c.delta for c in v[4:]] == [c.delta for c in v[:4]]
    g = campaign.plan(CampaignConfig(n=9, seed=0, delta="grid", delta_scale=F))
    assert sorted({c.delta for c in g}) == sorted((a, b) for a in (-F, 0.0, F) for b in (-F, 0.0, F))
    n = 50
    lhs = campaign.plan(CampaignConfig(n=n, seed=4, delta="lhs", delta_scale=F))
    d = np.array([c.delta for c in lhs])
    assert np.all(np.abs(d) <= F)
    for j in range(2):  # exactly one point per stratum in each dimension (Latin hypercube property)
        strata = np.floor((d[:, j] / F + 1) / 2 * n).astype(int)
        assert sorted(strata) == list(range(n))
    u = campaign.plan(CampaignConfig(n=200, seed=4, delta_scale=F))
    du = np.array([c.delta for c in u])
    assert np.all(np.abs(du) <= F) and du.min() < -0.9 * F and du.max() > 0.9 * F


# ------------------------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kw, word",
    [
        ({"n": 0}, "n"),
        ({"n": -3}, "n"),
        ({"delta_scale": -0.1}, "delta_scale"),
        ({"delta_scale": 5.0}, "F*W"),
        ({"delta_scale": float("nan")}, "delta_scale"),
        ({"disturbance_scale": -1.0}, "disturbance_scale"),
        ({"x0_scale": -1.0}, "x0_scale"),
        ({"steps": 0}, "steps"),
        ({"controller": "lqr"}, "controller"),
        ({"delta": "sobol"}, "delta"),
        ({"workers": 0}, "workers"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_arguments_are_refused_before_any_work(tmp_path, kw, word):
    args = {"n": 4, "seed": 0}
    args.update(kw)
    out = tmp_path / "c"
    n, seed = args.pop("n"), args.pop("seed")
    with pytest.raises(ParameterError, match=word):
        campaign.run(out, n, seed, evaluator=LinearTestEvaluator(CampaignConfig(n=4, seed=0)), **args)
    assert not (out / "store.sqlite").exists()


def test_unwritable_out_dir_is_refused(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ParameterError, match="not writable"):
        _run(blocker / "sub", n=2)


def test_unknown_option_is_refused(tmp_path):
    with pytest.raises(TypeError):
        campaign.run(tmp_path, 2, 0, delta_scael=1.0)  # type: ignore[call-arg]


def test_bad_fault_spec_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv(campaign.FAULT_ENV, "explode:3")
    with pytest.raises(ParameterError, match=campaign.FAULT_ENV):
        _run(tmp_path / "c", n=2)
    assert not (tmp_path / "c" / "store.sqlite").exists()


def test_unreachable_scheduler_fails_fast_before_work(tmp_path):
    out = tmp_path / "c"
    with pytest.raises(ParameterError, match="unreachable"):
        _run(out, n=2, scheduler="tcp://127.0.0.1:9", connect_timeout=1.0)
    assert not (out / "store.sqlite").exists()
    with pytest.raises(ParameterError, match="scheduler"):
        _run(out, n=2, scheduler="localhost:8786")


# ------------------------------------------------------------------------------------ runner and store
@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    res = _run(out, n=8, workers=1, random_phase=True, x0_scale=1.0, disturbance_scale=20.0)
    assert (res.n_total, res.n_skipped, res.n_run, res.n_errors) == (8, 0, 8, 0)
    return _rows(out)


def test_reference_rows_are_complete_and_meaningful(reference):
    assert list(reference.case_id) == list(range(8))
    assert (reference.error == "").all()
    # the scaled disturbance drives some cases over the q bound: the metrics are not constant
    assert reference.worst_peak_norm.nunique() == 8
    assert (reference.viol_steps_q1 + reference.viol_steps_q2 > 0).any()
    assert not (reference.viol_steps_q1 + reference.viol_steps_q2 > 0).all()


def test_rows_identical_for_two_workers(tmp_path, reference):
    res = _run(tmp_path / "w2", n=8, workers=2, random_phase=True, x0_scale=1.0, disturbance_scale=20.0,
               batch_size=1)
    assert res.n_run == 8
    pd.testing.assert_frame_equal(_rows(tmp_path / "w2"), reference)


def test_rows_identical_on_a_dask_local_cluster(tmp_path, reference):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, processes=False, threads_per_worker=2, dashboard_address=None, host="127.0.0.1",
        protocol="tcp",
    ) as cluster:
        res = _run(tmp_path / "dask", n=8, scheduler=cluster.scheduler_address, connect_timeout=5.0,
                   random_phase=True, x0_scale=1.0, disturbance_scale=20.0)
    assert res.n_run == 8
    pd.testing.assert_frame_equal(_rows(tmp_path / "dask"), reference)


def test_campaign_json_and_resume_refuses_other_arguments(tmp_path):
    out = tmp_path / "c"
    _run(out, n=4)
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["plan_size"] == 4 and meta["seed"] == 3
    assert meta["arguments"]["n"] == 4 and meta["arguments"]["evaluator"] == "linear_test"
    assert {"fjms", "numpy", "python"} <= set(meta["versions"])
    again = _run(out, n=4)
    assert (again.n_skipped, again.n_run) == (4, 0)
    with pytest.raises(ParameterError, match="delta_scale"):
        _run(out, n=4, delta_scale=0.5)
    with pytest.raises(ParameterError, match="different arguments"):
        _run(out, n=5)


def test_store_never_duplicates_and_compaction_is_atomic(tmp_path):
    with campaign.Store(tmp_path) as st:
        assert st.put([{"case_id": 1, "x": 1.0}, {"case_id": 0, "x": float("nan")}]) == 2
        assert st.put([{"case_id": 1, "x": 2.0}]) == 0
        assert st.begin_attempt([0, 1]) == {0: 1, 1: 1}
        assert st.begin_attempt([1]) == {1: 2}
        st.refund_attempt([1])
        assert st.attempts([0, 1]) == {0: 1, 1: 1}
        p = st.compact()
        assert st.put([{"case_id": 2, "x": 3.0}]) == 1
        p2 = st.compact()
    assert p == p2 == tmp_path / "runs.parquet"
    df = pd.read_parquet(p)
    assert list(df.case_id) == [0, 1, 2] and df.x.iloc[1] == 1.0 and math.isnan(df.x.iloc[0])
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]
    db = sqlite3.connect(tmp_path / "store.sqlite")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


# ------------------------------------------------------------------------------------------------ faults
def test_killed_worker_case_is_rerun_and_campaign_completes(tmp_path, reference, monkeypatch):
    monkeypatch.setenv(campaign.FAULT_ENV, "kill:3")
    res = _run(tmp_path / "k", n=8, workers=2, random_phase=True, x0_scale=1.0, disturbance_scale=20.0)
    assert (res.n_run, res.n_errors) == (8, 0)
    raw = pd.read_parquet(tmp_path / "k" / "runs.parquet")
    assert raw.set_index("case_id").attempts[3] == 2
    pd.testing.assert_frame_equal(_rows(tmp_path / "k"), reference)


def test_raising_case_is_stored_with_its_error(tmp_path, monkeypatch):
    monkeypatch.setenv(campaign.FAULT_ENV, "raise:5")
    res = _run(tmp_path / "r", n=8, workers=1)
    assert (res.n_run, res.n_errors) == (8, 1)
    df = pd.read_parquet(tmp_path / "r" / "runs.parquet").set_index("case_id")
    assert "InjectedFault" in df.error[5]
    assert (df.drop(index=5).error == "").all()
    assert math.isnan(df.peak_u_norm_1[5]) and np.isfinite(df.drop(index=5).peak_u_norm_1).all()
    assert df.delta1[5] == campaign.plan(CampaignConfig(n=8, seed=3), ids=[5])[0].delta[0]


class _Boom(LinearTestEvaluator):
    def evaluate(self, cases, prepared):
        if any(c.case_id == 2 for c in cases):
            raise FloatingPointError("case 2 is poisoned")
        return super().evaluate(cases, prepared)


def test_genuine_error_in_a_batch_is_attributed_to_its_case():
    cfg = CampaignConfig(n=4, seed=0)
    ev = _Boom(cfg, steps=5)
    rows = campaign._run_task(ev, ev.prepare(None), campaign.plan(cfg), {}, campaign.parse_faults(""))
    assert [r["case_id"] for r in rows] == [0, 1, 2, 3]
    assert rows[2]["error"] == "FloatingPointError: case 2 is poisoned"
    assert [r["error"] for r in rows if r["case_id"] != 2] == ["", "", ""]


def test_ctrl_c_leaves_finished_cases_on_disk_and_resume_completes(tmp_path, reference, monkeypatch):
    out = tmp_path / "int"
    monkeypatch.setenv(campaign.FAULT_ENV, "driver-int:2")
    with pytest.raises(KeyboardInterrupt):
        _run(out, n=8, workers=1, batch_size=1, random_phase=True, x0_scale=1.0, disturbance_scale=20.0)
    partial = pd.read_parquet(out / "runs.parquet")
    assert 2 in set(partial.case_id) and len(partial) < 8
    with campaign.Store(out) as st:
        assert st.finished_ids() == set(partial.case_id)
    monkeypatch.delenv(campaign.FAULT_ENV)
    res = _run(out, n=8, workers=1, batch_size=1, random_phase=True, x0_scale=1.0, disturbance_scale=20.0)
    assert res.n_skipped == len(partial) and res.n_run == 8 - len(partial)
    pd.testing.assert_frame_equal(_rows(out), reference)


_DRIVER = textwrap.dedent(
    """
    import sys
    from fjms import campaign
    cfg = campaign.CampaignConfig(n=8, seed=3, random_phase=True, x0_scale=1.0, disturbance_scale=20.0)
    ev = campaign.LinearTestEvaluator(cfg, steps=30, batch_size=2)
    campaign.run(sys.argv[1], 8, 3, evaluator=ev, workers=2, batch_size=1, random_phase=True, x0_scale=1.0,
                 disturbance_scale=20.0)
    """
)


def test_killed_driver_rerun_completes_without_lost_or_duplicated_rows(tmp_path, reference):
    out = tmp_path / "drv"
    env = dict(os.environ, PYTHONPATH=PYTHON_DIR + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env[campaign.FAULT_ENV] = "driver-kill:4"
    p = subprocess.run([sys.executable, "-c", _DRIVER, str(out)], env=env, capture_output=True, timeout=120)
    assert p.returncode == -9, p.stderr.decode()
    with campaign.Store(out) as st:
        done = st.finished_ids()
    assert 4 in done and len(done) < 8
    assert not (out / "runs.parquet").exists()
    env.pop(campaign.FAULT_ENV)
    p = subprocess.run([sys.executable, "-c", _DRIVER, str(out)], env=env, capture_output=True, timeout=120)
    assert p.returncode == 0, p.stderr.decode()
    rows = _rows(out)
    assert list(rows.case_id) == list(range(8))  # none lost, none duplicated
    pd.testing.assert_frame_equal(rows, reference)


# ----------------------------------------------------------------------------------------------- metrics
def test_metrics_from_a_hand_made_trajectory():
    x = np.zeros((4, 8))
    x[:, 0] = [0.0, 0.1, 0.2, 0.16]  # q1: samples 2 and 3 above 0.15
    x[:, 2] = [0.0, -0.03, 0.0, 0.0]
    u = np.array([[10.0, 0.0], [-150.0, 25.0], [0.0, -60.0]])
    m = campaign.metrics_from_trajectory(x, u, -1, u_max=(100, 50), q_max=(0.15, 0.15))
    assert m["peak_u_norm_1"] == pytest.approx(1.5) and m["peak_u_norm_2"] == pytest.approx(1.2)
    assert m["peak_q_norm_1"] == pytest.approx(0.2 / 0.15) and m["peak_q_norm_2"] == pytest.approx(0.2)
    assert (m["viol_steps_u1"], m["viol_steps_u2"], m["viol_steps_q1"], m["viol_steps_q2"]) == (1, 1, 2, 0)
    assert m["violation_steps"] == 3  # samples 1, 2, 3
    assert m["worst_peak_norm"] == pytest.approx(1.5) and m["max_violation"] == pytest.approx(0.5)
    assert m["diverged"] is False
    x[3] = np.nan
    m = campaign.metrics_from_trajectory(x, u, 3, u_max=(100, 50), q_max=(0.15, 0.15))
    assert m["diverged"] is True and m["diverged_at"] == 3 and m["viol_steps_q1"] == 1


# ---------------------------------------------------------------------------------------------------- CLI
def _parser():
    from fjms import cli_campaign

    p = argparse.ArgumentParser(prog="fjms")
    cli_campaign.register(p.add_subparsers(dest="command", required=True))
    return p


def test_cli_registers_subcommands_with_handlers():
    p = _parser()
    for argv in (["campaign", "--out", "d", "--n", "3", "--seed", "1"], ["report", "d"],
                 ["worst-case", "--controller", "rchc", "--out", "d"]):
        ns = p.parse_args(argv)
        assert callable(ns.func) and ns.func is ns.handler
    with pytest.raises(SystemExit) as e:
        p.parse_args(["campaign", "--out", "d", "--n", "0", "--seed", "1"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        p.parse_args(["campaign", "--out", "d", "--n", "3", "--seed", "1", "--bogus"])
    assert e.value.code == 2


def test_cli_campaign_bad_arguments_exit_2(tmp_path, capsys):
    p = _parser()
    ns = p.parse_args(["campaign", "--out", str(tmp_path / "c"), "--n", "3", "--seed", "1", "--delta-scale", "5"])
    assert ns.func(ns) == 2
    assert "F*W" in capsys.readouterr().err
    ns = p.parse_args(["campaign", "--out", str(tmp_path / "c"), "--n", "3", "--seed", "1", "--scheduler",
                       "tcp://127.0.0.1:9", "--connect-timeout", "1", "--quiet"])
    assert ns.func(ns) == 2
    assert "unreachable" in capsys.readouterr().err


# ------------------------------------------------------------------------- real evaluators (plant, SDP)
@pytest.mark.parametrize("opts", [dict(delta_scale=3.0, random_phase=True, x0_scale=1.0), dict(),
                                  dict(steps=37, disturbance_scale=5.0, delta="lhs")])
def test_case_arrays_equal_the_case_scenarios(opts):
    """The fixed-gain evaluator's vectorised x0, omega and stiffness are those of each case's Scenario, bit for bit,
    whatever batch the case is in."""
    import fjms
    from fjms.campaign.evaluators import _case_arrays

    cfg = CampaignConfig(n=60, seed=4, **opts)
    base, params = campaign._base_scenario(cfg), fjms.Params()
    cases = campaign.plan(cfg)
    x0, w, k = _case_arrays(base, cases, cfg.W, params)
    scen = [campaign._case_scenario(base, c, cfg.W) for c in cases]
    np.testing.assert_array_equal(x0, np.array([s.x0 for s in scen]))
    np.testing.assert_array_equal(w, np.stack([s.disturbance_sequence() for s in scen]))
    np.testing.assert_array_equal(k, np.stack([s.stiffness_sequence(params) for s in scen]))
    x0b, wb, kb = _case_arrays(base, cases[5:12], cfg.W, params)
    np.testing.assert_array_equal(wb, w[5:12])
    np.testing.assert_array_equal(x0b, x0[5:12])


def test_planner_chunks_equal_the_plan():
    """Cases drawn chunk by chunk (on the workers) are the cases of plan(), also for the LHS design."""
    import pickle

    from fjms.campaign.config import _Planner

    for design in ("uniform", "lhs", "grid", "vertices"):
        cfg = CampaignConfig(n=50, seed=9, delta=design, random_phase=True, x0_scale=1.0)
        ref = campaign.plan(cfg)
        chunk = pickle.loads(pickle.dumps(_Planner(cfg).chunk([7, 3, 41])))
        assert list(chunk) == [ref[7], ref[3], ref[41]] and len(chunk) == 3 and chunk[1] == ref[3]
        assert _Planner(cfg, [1, 2])[2] == ref[2]


def test_store_put_encoded_and_error_count(tmp_path):
    from fjms.campaign.store import _row_json

    with campaign.Store(tmp_path) as st:
        rows = [{"case_id": 0, "error": "", "x": float("nan")}, {"case_id": 1, "error": "Boom: x", "x": np.float64(2.0)}]
        assert st.put_encoded([(0, _row_json(rows[0]))]) == 1
        assert st.put(rows) == 1  # case 0 already stored
        assert st.error_count() == 1
        got = st.rows()
        assert got[1] == {"case_id": 1, "error": "Boom: x", "x": 2.0} and np.isnan(got[0]["x"])
        with pytest.raises(ParameterError, match="items"):
            st.put_encoded([("0", "{}")])
        # rows the runner already holds decoded are used only where the stored text is exactly theirs
        stale = {"case_id": 1, "error": "", "x": 3.0}
        known = {0: (_row_json(rows[0]), rows[0]), 1: (_row_json(stale), stale)}
        pd.testing.assert_frame_equal(st.frame(known), st.frame())
        assert st.rows(known)[0] is rows[0] and st.rows(known)[1]["x"] == 2.0


def test_fixed_gain_batch_matches_step_by_step_closed_loop(tmp_path):
    """The batched Rust path (one gain, B cases) against closed_loop.run stepping rk4_step one sample at a time."""
    from fjms import closed_loop

    steps = 60
    res = campaign.run(tmp_path / "fg", 3, 11, controller="rchc", steps=steps, delta_scale=3.0,
                       random_phase=True, x0_scale=1.0, workers=1)
    assert res.n_errors == 0
    df = pd.read_parquet(tmp_path / "fg" / "runs.parquet")
    gain = json.loads((tmp_path / "fg" / "gain.json").read_text())
    assert {"status", "solver", "iterations", "solve_time", "verification", "lam"} <= set(gain)
    cfg = CampaignConfig(n=3, seed=11, controller="rchc", steps=steps, delta_scale=3.0, random_phase=True,
                         x0_scale=1.0)
    base = campaign._base_scenario(cfg)
    assert base.steps == steps and base.w_windows == ((0, 20, 1.0),)
    ctrl = closed_loop.build_controller("rchc", base)
    for case in campaign.plan(cfg):
        sc = campaign._case_scenario(base, case, (0.2, 0.2))
        assert sc.stiffness == ((0, 1 + 0.2 * case.delta[0], 1 + 0.2 * case.delta[1]),)
        ref = closed_loop.run(ctrl, sc, batched=False)
        np.testing.assert_allclose(ref.K[0], gain["K"], rtol=1e-9, atol=1e-9)
        row = df.set_index("case_id").loc[case.case_id]
        zu = np.nanmax(np.abs(ref.u), axis=0) / (100.0, 50.0)
        zq = np.nanmax(np.abs(ref.x[:, [0, 2]]), axis=0) / 0.15
        np.testing.assert_allclose([row.peak_u_norm_1, row.peak_u_norm_2], zu, rtol=1e-8)
        np.testing.assert_allclose([row.peak_q_norm_1, row.peak_q_norm_2], zq, rtol=1e-8)
        assert bool(row.diverged) == (ref.diverged_at >= 0)


def test_moving_horizon_case_runs_through_closed_loop(tmp_path):
    with pytest.raises(ParameterError, match="backend"):
        campaign.run(tmp_path / "bad", 1, 5, controller="rcmhhc", backend="nonesuch")
    assert not (tmp_path / "bad" / "store.sqlite").exists()
    res = campaign.run(tmp_path / "mh", 1, 5, controller="rcmhhc", steps=8, workers=1,
                       constraint_mode="consistent")
    df = pd.read_parquet(tmp_path / "mh" / "runs.parquet")
    assert res.n_run == 1 and df.error.iloc[0] == "", df.error.iloc[0]
    row = df.iloc[0]
    assert row.controller == "rcmhhc" and np.isfinite(row.lambda_min) and row.lambda_max >= row.lambda_min
    assert row.solve_time_max >= row.solve_time_median > 0


def test_worst_case_search_beats_the_vertices(tmp_path):
    res = campaign.worst_case("rchc", budget=8, steps=100, out=tmp_path / "wc")
    objs = [e["objective"] for e in res.evaluations]
    assert len(objs) <= 8 and [e["stage"] for e in res.evaluations[:4]] == ["vertex"] * 4
    assert res.worst_peak_norm == max(objs)
    assert all(abs(d) <= 1 for d in res.delta) and 0 <= res.amplitude_scale <= 1
    assert res.guarantee["constraint_bound"] == 1.0 and res.guarantee["lmi_lambda_max"] > 0
    names = {p.name for p in res.files}
    assert names == {"worst_case.csv", "worst_case.json"}
    def no_nan(tok):
        raise AssertionError(f"worst_case.json holds the non-standard JSON number {tok}")

    saved = json.loads((tmp_path / "wc" / "worst_case.json").read_text(), parse_constant=no_nan)
    assert saved["worst_peak_norm"] == pytest.approx(res.worst_peak_norm)
    assert saved["row"]["phase"] == pytest.approx(res.phase)  # searched phase: a number, not null
    assert res.guarantee["ellipsoid_nonfinite_steps"] >= 0


@pytest.mark.slow
def test_fixed_gain_campaign_identical_rows_local_and_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    kw = dict(controller="rchc", delta_scale=3.0, random_phase=True, x0_scale=1.0)
    campaign.run(tmp_path / "a", 40, 2, workers=1, **kw)
    campaign.run(tmp_path / "b", 40, 2, workers=2, batch_size=7, **kw)
    with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None, host="127.0.0.1",
                                   protocol="tcp") as cl:
        campaign.run(tmp_path / "c", 40, 2, scheduler=cl.scheduler_address, **kw)
    a = _rows(tmp_path / "a")
    pd.testing.assert_frame_equal(_rows(tmp_path / "b"), a)
    pd.testing.assert_frame_equal(_rows(tmp_path / "c"), a)



def test_fjms_console_script_campaign_resume_and_report(tmp_path, capsys):
    """Through fjms.cli.main (the real console-script parser): run, resume, refuse other arguments, report."""
    from fjms import cli

    out = tmp_path / "cli"
    argv = ["campaign", "--out", str(out), "--n", "4", "--seed", "9", "--steps", "30", "--delta-scale", "3",
            "--random-phase", "--workers", "1", "--quiet"]
    assert cli.main(argv) == 0
    assert json.loads((out / "summary.json").read_text())["n_cases"] == 4
    df = pd.read_parquet(out / "runs.parquet")
    assert list(df.case_id) == [0, 1, 2, 3] and (df.error == "").all() and (df.controller == "rchc").all()
    assert cli.main(argv) == 0  # resume: nothing left to do
    assert len(pd.read_parquet(out / "runs.parquet")) == 4
    assert cli.main(argv[:-1] + ["--x0-scale", "1", "--quiet"]) == 2
    assert "x0_scale" in capsys.readouterr().err
    assert cli.main(["report", str(out), "--no-figures", "--quiet"]) == 0
    assert json.loads((out / "summary.json").read_text())["n_evaluated"] == 4


def test_batched_metrics_equal_per_run_metrics():
    rng = np.random.default_rng(1)
    B, S = 7, 25
    states = rng.normal(scale=0.12, size=(B, S + 1, 8))
    inputs = rng.normal(scale=60.0, size=(B, S, 2))
    dv = np.full(B, -1)
    states[2, 10:] = np.nan  # diverged at 10: NaN from there on
    inputs[2, 10:] = np.nan
    dv[2] = 10
    states[4, 1:] = np.nan  # only x(0) finite, no finite input
    inputs[4] = np.nan
    dv[4] = 1
    got = campaign.metrics_batch(states, inputs, dv, u_max=(100, 50), q_max=(0.15, 0.15))
    for b in range(B):
        ref = campaign.metrics_from_trajectory(states[b], inputs[b], int(dv[b]), u_max=(100, 50), q_max=(0.15, 0.15))
        assert got[b] == ref
    assert got[4]["peak_u_norm_1"] == math.inf and got[2]["diverged"] and not got[0]["diverged"]


@pytest.mark.slow
def test_killed_dask_worker_case_is_rerun(tmp_path, monkeypatch):
    """A Dask worker process (under a nanny) that dies: its case is resubmitted and the campaign completes."""
    distributed = pytest.importorskip("distributed")
    import dask

    monkeypatch.setenv(campaign.FAULT_ENV, "kill:3")
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        with distributed.LocalCluster(n_workers=1, processes=True, threads_per_worker=1, dashboard_address=None,
                                      host="127.0.0.1") as cl:
            res = _run(tmp_path / "dk", n=6, scheduler=cl.scheduler_address, batch_size=1)
    assert (res.n_run, res.n_errors) == (6, 0)
    df = pd.read_parquet(tmp_path / "dk" / "runs.parquet").set_index("case_id")
    assert df.attempts[3] == 2 and (df.drop(index=3).attempts == 1).all()


def test_crashing_case_is_given_up_without_charging_innocent_cases(tmp_path, monkeypatch):
    monkeypatch.setenv(campaign.FAULT_ENV, "kill-always:1,kill-always:4,kill-always:6")
    res = _run(tmp_path / "g", n=8, workers=2, batch_size=1, max_attempts=2)
    df = pd.read_parquet(tmp_path / "g" / "runs.parquet").set_index("case_id")
    assert res.n_run == 8 and len(df) == 8
    lost = df.index[df.error != ""].tolist()
    assert lost == [1, 4, 6]
    assert all(df.error[i].startswith("WorkerLost") for i in lost)
    assert (df.attempts[lost] == 2).all()
    assert (df.drop(index=lost).attempts <= 2).all()  # innocent cases: at most one extra attempt each


def test_scenario_file_is_recorded_and_used(tmp_path):
    from fjms import cli

    toml = tmp_path / "s.toml"
    toml.write_text("steps = 40\nw_amplitude = 0.3\nw_windows = [[0, 20, 1.0]]\nstiffness = [[0, 1.0, 1.0]]\n")
    out = tmp_path / "sc"
    assert cli.main(["campaign", "--out", str(out), "--n", "2", "--seed", "1", "--scenario", str(toml),
                     "--workers", "1", "--quiet"]) == 0
    args = json.loads((out / "campaign.json").read_text())["arguments"]
    assert args["scenario"]["w_amplitude"] == 0.3 and args["scenario"]["steps"] == 40
    cfg = CampaignConfig(**{k: (tuple(v) if k == "W" else v) for k, v in args.items()})
    base = campaign._base_scenario(cfg)
    case = campaign.plan(cfg)[0]
    sc = campaign._case_scenario(base, case, cfg.W)
    assert sc.steps == 40 and sc.w_amplitude == pytest.approx(0.3 * case.amplitude_scale)
    toml.write_text("steps = 40\nw_amplitude = 0.3\nbogus = 1\n")
    assert cli.main(["campaign", "--out", str(tmp_path / "sc2"), "--n", "2", "--seed", "1", "--scenario",
                     str(toml), "--quiet"]) == 2


# ------------------------------------------------------------------------------------------------- hardening
@pytest.mark.parametrize(
    "kw, word",
    [
        ({"out": None}, "out"),
        ({"progress": 3}, "progress"),
        ({"connect_timeout": 0.0}, "connect_timeout"),
        ({"scheduler": 5}, "scheduler"),
        ({"params": 7}, "params"),
        ({"evaluator": object()}, "evaluator"),
        ({"scenario": {"x0": [float("nan")] * 8}}, "finite"),
        ({"scenario": {"no_such_key": 1}}, "no_such_key"),
    ],
)
def test_more_bad_arguments_are_refused_before_dir_is_touched(tmp_path, kw, word):
    out = tmp_path / "c"
    args = {"out": out, "n": 4, "seed": 0, "workers": 1}
    args.update(kw)
    with pytest.raises(Exception) as ei:
        campaign.run(args.pop("out"), args.pop("n"), args.pop("seed"), **args)
    from fjms.errors import FjmsError

    assert isinstance(ei.value, FjmsError) and word in str(ei.value)
    assert not out.exists()


def test_plan_refuses_non_integer_ids_and_configs():
    cfg = CampaignConfig(n=4, seed=0)
    with pytest.raises(ParameterError, match="case id"):
        campaign.plan(cfg, [1.5])
    with pytest.raises(ParameterError, match="ids"):
        campaign.plan(cfg, "12")
    with pytest.raises(ParameterError, match="CampaignConfig"):
        campaign.plan({"n": 4, "seed": 0})


def test_metrics_refuse_mis_shaped_arrays():
    from fjms.errors import ShapeError

    with pytest.raises(ShapeError, match="x must"):
        campaign.metrics_from_trajectory(np.zeros((5, 4)), np.zeros((4, 2)), -1, u_max=(1, 1), q_max=(1, 1))
    with pytest.raises(ShapeError, match="u must"):
        campaign.metrics_from_trajectory(np.zeros((5, 8)), np.zeros((4, 3)), -1, u_max=(1, 1), q_max=(1, 1))
    with pytest.raises(ParameterError, match="u_max"):
        campaign.metrics_from_trajectory(np.zeros((5, 8)), np.zeros((4, 2)), -1, u_max=(0, 1), q_max=(1, 1))
    with pytest.raises(ShapeError, match="diverged_at"):
        campaign.metrics_batch(np.zeros((2, 5, 8)), np.zeros((2, 4, 2)), np.zeros(3, int), u_max=(1, 1), q_max=(1, 1))
    with pytest.raises(ShapeError, match="inputs"):
        campaign.metrics_batch(np.zeros((2, 5, 8)), np.zeros((1, 4, 2)), np.zeros(2, int), u_max=(1, 1), q_max=(1, 1))


def test_store_refuses_bad_dirs_rows_and_foreign_files(tmp_path):
    with pytest.raises(ParameterError, match="not an existing directory"):
        campaign.Store(tmp_path / "missing")
    with pytest.raises(ParameterError, match="out_dir"):
        campaign.Store(None)
    (tmp_path / "store.sqlite").write_bytes(b"this is not a database" * 100)
    with pytest.raises(ParameterError, match="campaign store"):
        campaign.Store(tmp_path)
    good = tmp_path / "g"
    good.mkdir()
    with campaign.Store(good) as st:
        with pytest.raises(ParameterError, match="case_id"):
            st.put([{"case_id": 0}, {"x": 1}])
        assert st.finished_ids() == set()  # nothing of the bad batch was written


def test_corrupt_gain_json_is_refused_not_applied(tmp_path):
    from fjms.errors import StateError

    cfg = CampaignConfig(n=1, seed=0, steps=5)
    (tmp_path / "gain.json").write_text(json.dumps({"K": [[float("nan")] * 8] * 2, "lam": 1.0, "solve_time": 0.1}))
    with pytest.raises(StateError, match="gain"):
        campaign.FixedGainEvaluator(cfg).prepare(tmp_path)
    (tmp_path / "gain.json").write_text("{not json")
    with pytest.raises(StateError, match="cannot be read"):
        campaign.FixedGainEvaluator(cfg).prepare(tmp_path)


def test_evaluator_that_drops_a_row_is_a_state_error():
    from fjms.errors import StateError

    ev = _ev(4)

    class Dropping(LinearTestEvaluator):
        def evaluate(self, cases, prepared):
            return super().evaluate(cases, prepared)[:-1]

    bad = Dropping(ev.config, steps=5)
    with pytest.raises(StateError, match="no row"):
        campaign._run_task(bad, bad.prepare(None), campaign.plan(ev.config, [0, 1]), {}, {})


@pytest.mark.parametrize(
    "kw, word",
    [({"amplitude_bounds": 1.0}, "amplitude_bounds"), ({"search_phase": "yes"}, "search_phase"),
     ({"progress": 1}, "progress"), ({"out": 3}, "out"), ({"scenario": {"bogus": 1}}, "bogus")],
)
def test_worst_case_refuses_bad_arguments_before_any_solve(kw, word):
    from fjms.errors import FjmsError

    with pytest.raises(FjmsError, match=word):
        campaign.worst_case("rchc", budget=4, **kw)


def test_store_write_failure_is_a_state_error_and_commits_nothing(tmp_path):
    from fjms.errors import StateError

    st = campaign.Store(tmp_path)
    st._db.close()  # stands in for a disk or I/O failure under the store
    with pytest.raises(StateError, match="store"):
        st.put([{"case_id": 0}])
    with pytest.raises(StateError, match="cannot be read"):
        st.finished_ids()
    with campaign.Store(tmp_path) as st2:
        assert st2.finished_ids() == set()


def test_cli_campaign_refuses_zero_timeout_and_corrupt_store_with_exit_2(tmp_path, capsys):
    p = _parser()
    with pytest.raises(SystemExit) as e:
        p.parse_args(["campaign", "--out", "d", "--n", "3", "--seed", "1", "--connect-timeout", "0"])
    assert e.value.code == 2
    assert "--connect-timeout must be > 0" in capsys.readouterr().err
    out = tmp_path / "c"
    out.mkdir()
    (out / "store.sqlite").write_bytes(b"not a database" * 100)
    ns = p.parse_args(["campaign", "--out", str(out), "--n", "3", "--seed", "1", "--steps", "5", "--quiet",
                       "--workers", "1"])
    assert ns.func(ns) == 2
    err = capsys.readouterr().err
    assert "campaign store" in err and "Traceback" not in err


def test_cli_report_of_a_damaged_campaign_exits_2(tmp_path, capsys):
    p = _parser()
    out = tmp_path / "c"
    _run(out, n=4)
    (out / "campaign.json").write_text("{broken")
    ns = p.parse_args(["report", str(out), "--no-figures", "--quiet"])
    assert ns.func(ns) == 2
    assert "campaign.json" in capsys.readouterr().err


def test_moving_horizon_columns_count_only_samples_that_were_run():
    from types import SimpleNamespace

    nan = float("nan")
    recs = [SimpleNamespace(iterations=24, gap=2e-9, warm=False, truncated=False),
            SimpleNamespace(iterations=7, gap=3e-5, warm=True, truncated=True),
            SimpleNamespace(iterations=-1, gap=nan, warm=False, truncated=False)]  # the fallback sample
    res = SimpleNamespace(
        records=recs,
        steps_run=3,
        lam=np.array([2.0, 3.0, 2.5, nan, nan]),
        sigma=np.array([0.0, 0.1, 0.0, nan, nan]),
        solve_time=np.array([0.1, 0.3, 0.2, nan, nan]),
        verified=np.array([True, True, False, False, False]),
        fallback=np.array([False, False, True, False, False]),
        status=["optimal", "optimal", "fallback", "not_run", "not_run"],
    )
    c = campaign._moving_horizon_columns(res)
    assert c["solver_failures"] == 1  # the fallback sample, not the two samples never run
    assert (c["fallback_steps"], c["sigma_steps"]) == (1, 1)
    assert c["solve_time_median"] == pytest.approx(0.2) and c["solve_time_max"] == pytest.approx(0.3)
    assert (c["lambda_min"], c["lambda_max"]) == (2.0, 3.0)
    assert (c["warm_steps"], c["truncated_steps"], c["iterations_total"]) == (1, 1, 31)
    assert c["gap_max"] == 3e-5 and c["solve_time_total"] == pytest.approx(0.6)
    none_reported = SimpleNamespace(**{**vars(res), "records": [SimpleNamespace(iterations=-1, gap=nan,
                                                                                 warm=False, truncated=False)] * 3})
    c = campaign._moving_horizon_columns(none_reported)
    assert c["iterations_total"] == -1 and math.isnan(c["gap_max"])
