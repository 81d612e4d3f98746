"""Tests of moving-horizon (RCMHHC) campaigns: warm start and deadline options, campaign.json, resume rules,
reproducible rows (worker, order, resume, Dask), warm against cold.

The machinery of campaigns is tested in tests/test_campaign.py; here the cases run the real plant and the
per-step SDP, on few short cases (12 samples) so that the file stays fast.
"""

from __future__ import annotations

import argparse
import json
import math
import sqlite3
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fjms import campaign, closed_loop, controllers
from fjms.campaign import EXECUTION_COLUMNS, CampaignConfig, LinearTestEvaluator, MovingHorizonEvaluator
from fjms.campaign.evaluators import _moving_horizon_controller
from fjms.errors import ParameterError

STEPS = 12
MH = dict(controller="rcmhhc", steps=STEPS, delta_scale=3.0, random_phase=True, x0_scale=1.0)
PEAKS = ["peak_u_norm_1", "peak_u_norm_2", "peak_q_norm_1", "peak_q_norm_2"]
#: Warm against cold closed loops, normalised peaks (|u|/u_max, |q|/q_max): issue 15 item 3. The optimal K
#: of (59) is not unique where the objective is flat, so two correct runs stop at different points of the
#: optimal face and their trajectories part slightly; what is unique per step (the objective on the same
#: data) is compared in tests/test_warm.py.
PEAK_ATOL = 1e-3


def _rows(out):
    df = pd.read_parquet(Path(out) / "runs.parquet")
    return df.drop(columns=[c for c in EXECUTION_COLUMNS if c in df]).sort_values("case_id").reset_index(drop=True)


def _frame(rows):
    df = pd.DataFrame(rows)
    return df.drop(columns=[c for c in EXECUTION_COLUMNS if c in df]).sort_values("case_id").reset_index(drop=True)


@pytest.fixture(scope="module")
def warm_rows(tmp_path_factory):
    """Three short moving-horizon cases, warm (the default), no deadline, one local worker."""
    out = tmp_path_factory.mktemp("mh") / "warm"
    res = campaign.run(out, 3, 5, workers=1, **MH)
    assert (res.n_run, res.n_errors) == (3, 0)
    return out, _rows(out)


# ------------------------------------------------------------------------------------------- validation
BAD_WARM = ["yes", 1, 0, None, 1.0]
BAD_DEADLINE = [0, 0.0, -0.01, float("nan"), float("inf"), -float("inf"), True, False, np.bool_(True), "0.01",
                [0.01], 1j]


@pytest.mark.parametrize("value", BAD_WARM)
def test_bad_warm_start_is_refused_naming_it(tmp_path, value):
    with pytest.raises(ParameterError, match="warm_start"):
        CampaignConfig(n=2, seed=0, controller="rcmhhc", warm_start=value)
    with pytest.raises(ParameterError, match="warm_start"):
        campaign.run(tmp_path / "c", 2, 0, controller="rcmhhc", warm_start=value)
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("value", BAD_DEADLINE)
def test_bad_deadline_is_refused_naming_it_like_the_controller(tmp_path, value):
    with pytest.raises(ParameterError, match="deadline"):
        CampaignConfig(n=2, seed=0, controller="rcmhhc", deadline=value)
    with pytest.raises(ParameterError, match="deadline"):
        controllers.check_deadline(value)  # the campaign's rule is the controller's
    with pytest.raises(ParameterError, match="deadline"):
        campaign.run(tmp_path / "c", 2, 0, controller="rcmhhc", deadline=value)
    assert not (tmp_path / "c").exists()


def test_good_options_are_normalised_and_reach_the_controller():
    cfg = CampaignConfig(n=2, seed=0, controller="rcmhhc", warm_start=np.bool_(False), deadline=np.float32(0.25))
    assert cfg.warm_start is False and type(cfg.deadline) is float and cfg.deadline == 0.25
    assert controllers.check_deadline(np.float32(0.25)) == cfg.deadline
    assert CampaignConfig(n=1, seed=0, deadline=2).deadline == 2.0
    d = CampaignConfig(n=1, seed=0).to_dict()
    assert (d["warm_start"], d["deadline"], d["backend"]) == (True, None, "ipm")
    ev = MovingHorizonEvaluator(cfg)
    prepared = ev.prepare(None)
    ctrl = _moving_horizon_controller(cfg, prepared["scenario"], campaign._params(prepared["params"]))
    assert (ctrl.warm_start, ctrl.deadline, ctrl.backend) == (False, 0.25, "ipm")
    other = CampaignConfig(n=2, seed=0, controller="rcmhhc")
    ctrl2 = _moving_horizon_controller(other, prepared["scenario"], campaign._params(prepared["params"]))
    assert ctrl2 is not ctrl and (ctrl2.warm_start, ctrl2.deadline) == (True, None)


def test_cli_options_parse_and_bad_deadline_exits_2(capsys):
    from fjms.cli import campaign as cli_campaign

    p = argparse.ArgumentParser(prog="fjms")
    cli_campaign.register(p.add_subparsers(dest="command", required=True))
    base = ["campaign", "--out", "d", "--n", "3", "--seed", "1", "--controller", "rcmhhc"]
    ns = p.parse_args(base)
    assert (ns.warm_start, ns.deadline) == (True, None)
    assert p.parse_args(base + ["--cold"]).warm_start is False
    assert p.parse_args(base + ["--no-warm-start"]).warm_start is False
    assert p.parse_args(base + ["--cold", "--warm-start"]).warm_start is True
    assert p.parse_args(base + ["--deadline", "0.008"]).deadline == 0.008
    for bad in ("0", "-1", "nan", "inf", "soon"):
        with pytest.raises(SystemExit) as e:
            p.parse_args(base + ["--deadline", bad])
        assert e.value.code == 2
        assert "--deadline" in capsys.readouterr().err
    ns = p.parse_args(base + ["--deadline", "0.008", "--deadline-margin", "1e-7"])
    assert (ns.deadline, ns.deadline_margin) == (0.008, 1e-7)
    assert p.parse_args(base).deadline_margin is None
    assert cli_campaign.cmd_campaign(p.parse_args(base + ["--deadline-margin", "1e-7"])) == 2  # needs --deadline
    assert "--deadline-margin applies only with --deadline" in capsys.readouterr().err
    assert p.parse_args(base).feasible_start is True
    assert p.parse_args(base + ["--deadline", "0.008", "--no-feasible-start"]).feasible_start is False
    assert cli_campaign.cmd_campaign(p.parse_args(base + ["--no-feasible-start"])) == 2  # needs --deadline
    assert "--no-feasible-start applies only with --deadline" in capsys.readouterr().err


# ------------------------------------------------------------------------------ campaign.json and resume
def _linear(out, warm_start=True, deadline=None, n=4):
    cfg = CampaignConfig(n=n, seed=3, controller="rcmhhc")
    return campaign.run(out, n, 3, controller="rcmhhc", warm_start=warm_start, deadline=deadline, workers=1,
                        evaluator=LinearTestEvaluator(cfg, steps=20, batch_size=2))


def test_campaign_json_records_backend_warm_start_deadline_and_resume_refuses_others(tmp_path):
    out = tmp_path / "c"
    _linear(out, warm_start=False, deadline=0.5)
    meta = json.loads((out / "campaign.json").read_text())
    args = meta["arguments"]
    assert (args["backend"], args["warm_start"], args["deadline"]) == ("ipm", False, 0.5)
    assert meta["controller_options"] == {"backend": "ipm", "warm_start": False, "deadline": 0.5,
                                          "deadline_margin": 3e-7, "feasible_start": True, "reproducible": False}
    assert args["deadline_margin"] == 3e-7 and args["feasible_start"] is True
    assert (_linear(out, warm_start=False, deadline=0.5).n_skipped) == 4  # the same options resume
    with pytest.raises(ParameterError, match="warm_start: stored False vs given True"):
        _linear(out, warm_start=True, deadline=0.5)
    with pytest.raises(ParameterError, match="deadline"):
        _linear(out, warm_start=False, deadline=None)
    with pytest.raises(ParameterError, match="deadline"):
        _linear(out, warm_start=False, deadline=0.25)
    out2 = tmp_path / "d"
    _linear(out2)
    meta = json.loads((out2 / "campaign.json").read_text())
    assert meta["controller_options"]["reproducible"] is True and meta["arguments"]["deadline"] is None
    assert meta["controller_options"]["deadline_margin"] is None and "deadline_margin" not in meta["arguments"]
    assert meta["controller_options"]["feasible_start"] is None and "feasible_start" not in meta["arguments"]


#: RCMHHC's deadline options as campaign arguments: (name, bad values, a value other than the default,
#: what a campaign.json with a deadline from before the option existed means, how the stored value prints)
_DEADLINE_OPTIONS = [
    ("deadline_margin", (-1e-7, float("nan"), float("inf"), 1e-3, True, "3e-7", None), 1e-7, 0.0,
     ("1e-07", "0.0", "3e-07")),
    ("feasible_start", (1, "yes", None), False, False, ("False", "False", "True")),
]


@pytest.mark.parametrize("name, bad, other, before, shown", _DEADLINE_OPTIONS, ids=[o[0] for o in _DEADLINE_OPTIONS])
def test_deadline_option_is_recorded_checked_and_reaches_the_controller(tmp_path, name, bad, other, before, shown):
    """RCMHHC's deadline_margin and feasible_start as campaign arguments: the default is the controller's, bad
    values are refused naming the option, a value reaches the controller, it is part of a deadline campaign's
    identity (a resume with another value is refused), and a campaign.json with a deadline from before the
    option existed means what that campaign ran with (no margin; the usual warm start)."""
    import inspect

    assert getattr(CampaignConfig, name) == inspect.signature(controllers.RCMHHC).parameters[name].default
    assert campaign.config.DEADLINE_MARGIN_MAX == controllers.DEADLINE_MARGIN_MAX
    for v in bad:
        with pytest.raises(ParameterError, match=name):
            CampaignConfig(n=2, seed=0, controller="rcmhhc", deadline=0.5, **{name: v})
    cfg = CampaignConfig(n=2, seed=0, controller="rcmhhc", deadline=0.25, **{name: before})
    ev = MovingHorizonEvaluator(cfg)
    prepared = ev.prepare(None)
    ctrl = _moving_horizon_controller(cfg, prepared["scenario"], campaign._params(prepared["params"]))
    assert (ctrl.deadline, getattr(ctrl, name)) == (0.25, before)
    out = tmp_path / "m"
    cfg = CampaignConfig(n=4, seed=3, controller="rcmhhc")
    kw = dict(controller="rcmhhc", deadline=0.5, workers=1, evaluator=LinearTestEvaluator(cfg, steps=20, batch_size=2))
    campaign.run(out, 4, 3, **{name: other}, **kw)
    assert json.loads((out / "campaign.json").read_text())["arguments"][name] == other
    assert campaign.run(out, 4, 3, **{name: other}, **kw).n_skipped == 4
    with pytest.raises(ParameterError, match=f"{name}: stored {shown[0]} vs given {shown[2]}"):
        campaign.run(out, 4, 3, **kw)
    path = out / "campaign.json"
    meta = json.loads(path.read_text())
    del meta["arguments"][name]  # written before the option existed
    path.write_text(json.dumps(meta))
    assert campaign.run(out, 4, 3, **{name: before}, **kw).n_skipped == 4
    with pytest.raises(ParameterError, match=f"{name}: stored {shown[1]} vs given {shown[2]}"):
        campaign.run(out, 4, 3, **kw)


def test_campaign_json_from_before_the_options_means_cold(tmp_path):
    """A campaign.json written before warm_start/deadline existed: RCMHHC ran cold, to tolerance."""
    out = tmp_path / "old"
    _linear(out, warm_start=False)
    path = out / "campaign.json"
    meta = json.loads(path.read_text())
    for k in ("warm_start", "deadline"):
        del meta["arguments"][k]
    path.write_text(json.dumps(meta))
    assert _linear(out, warm_start=False).n_skipped == 4
    with pytest.raises(ParameterError, match="warm_start"):
        _linear(out, warm_start=True)


# ------------------------------------------------------------------------------------- reproducible rows
def test_rows_record_the_controllers_counts(warm_rows):
    """The new columns are those of the step records of a direct closed_loop.run of the same case."""
    _, ref = warm_rows
    cfg = CampaignConfig(n=3, seed=5, **MH)
    base = campaign._base_scenario(cfg)
    case = campaign.plan(cfg, [1])[0]
    sc = campaign._case_scenario(base, case, cfg.W)
    res = closed_loop.run(closed_loop.build_controller("rcmhhc", sc), sc)
    recs = res.records[: res.steps_run]
    row = ref.set_index("case_id").loc[1]
    assert row.warm_steps == sum(r.warm for r in recs) and 0 <= row.warm_steps <= STEPS
    assert row.truncated_steps == 0 == sum(r.truncated for r in recs)  # no deadline: never truncated
    assert row.iterations_total == sum(r.iterations for r in recs if r.iterations >= 0) > 0
    assert row.fallback_steps == sum(r.fallback for r in recs)
    assert row.retry_steps == sum(r.retries > 0 and not r.fallback and r.solver == "cvxopt" for r in recs)
    assert row.almost_steps == sum(r.status == "almost_optimal" for r in recs)
    assert row.solver_failures == sum(r.status not in ("optimal", "almost_optimal") or not r.verified for r in recs)
    gaps = [r.gap for r in recs if math.isfinite(r.gap)]
    assert (math.isnan(row.gap_max) and not gaps) or row.gap_max == max(gaps)
    np.testing.assert_allclose(row[PEAKS].to_numpy(dtype=float),
                               [np.nanmax(np.abs(res.u[:, 0])) / 100, np.nanmax(np.abs(res.u[:, 1])) / 50,
                                np.nanmax(np.abs(res.x[:, 0])) / 0.15, np.nanmax(np.abs(res.x[:, 2])) / 0.15],
                               rtol=1e-12)
    assert (ref.error == "").all() and (ref.solver_failures == 0).all()


def test_rows_do_not_depend_on_order_or_on_the_cases_run_before(warm_rows):
    """In this process (the thread's controller is re-used, reset per case), in reverse order, against rows
    computed in a worker process in plan order: identical."""
    _, ref = warm_rows
    cfg = CampaignConfig(n=3, seed=5, evaluator="moving_horizon", **MH)
    ev = MovingHorizonEvaluator(cfg)
    prepared = ev.prepare(None)
    rows = ev.evaluate(campaign.plan(cfg, [2, 1, 0]), prepared) + ev.evaluate(campaign.plan(cfg, [1]), prepared)
    got = _frame(rows)
    pd.testing.assert_frame_equal(got.iloc[[0, 2, 3]].reset_index(drop=True), ref.drop(columns="attempts",
                                                                                          errors="ignore"))
    pd.testing.assert_frame_equal(got.iloc[[1]].reset_index(drop=True), got.iloc[[2]].reset_index(drop=True))


def test_a_resumed_case_gives_the_same_row(tmp_path, warm_rows):
    src, ref = warm_rows
    out = tmp_path / "resume"
    out.mkdir()
    for name in ("campaign.json", "store.sqlite"):
        (out / name).write_bytes((src / name).read_bytes())
    with sqlite3.connect(out / "store.sqlite") as db:  # as if case 1 had not finished
        db.execute("DELETE FROM cases WHERE case_id = 1")
    res = campaign.run(out, 3, 5, workers=1, **MH)
    assert (res.n_skipped, res.n_run) == (2, 1)
    pd.testing.assert_frame_equal(_rows(out), ref)


def test_warm_and_cold_rows_agree_on_the_peaks(tmp_path, warm_rows):
    _, warm = warm_rows
    out = tmp_path / "cold"
    campaign.run(out, 3, 5, workers=1, warm_start=False, **MH)
    cold = _rows(out)
    assert (cold.warm_steps == 0).all() and (cold.truncated_steps == 0).all() and (cold.error == "").all()
    # K is not unique: warm and cold runs part slightly (see PEAK_ATOL)
    np.testing.assert_allclose(warm[PEAKS].to_numpy(dtype=float), cold[PEAKS].to_numpy(dtype=float),
                               rtol=0, atol=PEAK_ATOL)
    assert list(warm.violation_steps) == list(cold.violation_steps)
    assert list(warm.diverged) == list(cold.diverged) == [False] * 3
    np.testing.assert_allclose(warm.lambda_max, cold.lambda_max, rtol=PEAK_ATOL)
    ident = [c for c in cold.columns if c in ("case_id", "delta1", "delta2", "amplitude_scale", "phase")]
    pd.testing.assert_frame_equal(warm[ident], cold[ident])


def test_a_generous_deadline_without_its_margin_changes_nothing(tmp_path, warm_rows):
    _, warm = warm_rows
    out = tmp_path / "dl0"
    campaign.run(out, 1, 5, workers=1, deadline=5.0, deadline_margin=0.0, **MH)
    row = _rows(out).iloc[0]
    assert row.truncated_steps == 0 and row.fallback_steps == warm.fallback_steps[0]
    np.testing.assert_allclose(row[PEAKS].to_numpy(dtype=float), warm.loc[0, PEAKS].to_numpy(dtype=float),
                               rtol=0, atol=PEAK_ATOL)


def test_a_generous_deadline_is_recorded_and_changes_only_what_its_margin_does(tmp_path, warm_rows):
    """Nothing is cut short or falls back; the peaks move only as far as the deadline's margin moves the answers
    (RCMHHC's deadline_margin, 3e-7: 1.2e-3 here on |u1|/u1max, so twice PEAK_ATOL)."""
    _, warm = warm_rows
    out = tmp_path / "dl"
    campaign.run(out, 1, 5, workers=1, deadline=5.0, **MH)
    assert json.loads((out / "campaign.json").read_text())["controller_options"]["deadline"] == 5.0
    row = _rows(out).iloc[0]
    assert row.truncated_steps == 0 and row.fallback_steps == warm.fallback_steps[0]
    np.testing.assert_allclose(row[PEAKS].to_numpy(dtype=float), warm.loc[0, PEAKS].to_numpy(dtype=float),
                               rtol=0, atol=2 * PEAK_ATOL)


def test_rows_identical_on_a_two_process_dask_cluster(tmp_path):
    """dask.distributed LocalCluster, 2 worker processes with 1 thread each: the same rows as a local run with 2
    worker processes (done just before, so that both use the same build of the package)."""
    distributed = pytest.importorskip("distributed")
    local = campaign.run(tmp_path / "local", 3, 5, workers=2, **MH)
    assert (local.n_run, local.n_errors) == (3, 0)
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None,
                                  host="127.0.0.1") as cl:
        res = campaign.run(tmp_path / "dask", 3, 5, scheduler=cl.scheduler_address, connect_timeout=10.0, **MH)
    assert (res.n_run, res.n_errors) == (3, 0)
    pd.testing.assert_frame_equal(_rows(tmp_path / "dask"), _rows(tmp_path / "local"))


# ------------------------------------------------------------------------- retry_steps and almost_steps
def test_retry_and_almost_steps_are_defined_by_the_records():
    """retry_steps: a retry at the sample, an answer applied, and that answer the retry solver's; almost_steps:
    the applied status almost_optimal (which is no solver failure)."""
    from types import SimpleNamespace

    def rec(status="optimal", solver="ipm", retries=0, fallback=False):
        return SimpleNamespace(status=status, solver=solver, retries=retries, fallback=fallback, iterations=10,
                               gap=1e-9, warm=True, truncated=False)

    recs = [rec(), rec(solver="cvxopt", retries=1),                     # answered by the retry
            rec(retries=1),                                             # retried, then ipm at a higher sigma
            rec(status="fallback", solver="cvxopt", retries=2, fallback=True),  # retried, nothing applied
            rec(status="almost_optimal"), rec(status="almost_optimal", solver="cvxopt", retries=1)]
    n = len(recs)
    res = SimpleNamespace(records=recs, steps_run=n, lam=np.full(n, 2.0), sigma=np.zeros(n),
                          solve_time=np.full(n, 0.01), verified=np.ones(n, dtype=bool),
                          fallback=np.array([r.fallback for r in recs]), status=[r.status for r in recs])
    c = campaign._moving_horizon_columns(res)
    assert (c["retry_steps"], c["almost_steps"], c["solver_failures"], c["fallback_steps"]) == (2, 2, 1, 1)
    # another retry solver: counted by its name; none (the first solver again): every retried applied step
    assert campaign._moving_horizon_columns(res, "clarabel")["retry_steps"] == 0
    assert campaign._moving_horizon_columns(res, None)["retry_steps"] == 3


def test_rows_count_retry_and_almost_steps_of_a_real_run(monkeypatch):
    """One case in this process: the first solver's answer at k = 5 is made "unknown" (the controller retries
    it with CVXOPT, whose verified answer is applied) and its answer at k = 3 "almost_optimal"."""
    import dataclasses

    from fjms import lmi

    probe = lmi.LMISolution("almost_optimal", "almost_optimal", "ipm", None, None, None, 0.0, 0.0, 0.0, None,
                            None, 0.0, 0, 0.0, None, 1, type("V", (), {"passed": True})())
    if not probe.accepted:  # the staged solve's contract of issue 15, before it lands
        monkeypatch.setattr(lmi.LMISolution, "accepted", property(
            lambda s: s.status in ("optimal", "almost_optimal", "truncated") and s.verification is not None
            and s.verification.passed))
    real = controllers.RCMHHC._attempt

    def attempt(self, x, sigma, ck, solver, *args, **kw):
        sol = real(self, x, sigma, ck, solver, *args, **kw)
        if self._seeding or solver != self.solver or not sol.accepted:
            return sol
        if self.k == 3:
            return dataclasses.replace(sol, status="almost_optimal", raw_status="almost_optimal")
        if self.k == 5:
            return dataclasses.replace(sol, status="unknown", raw_status="numerical_error", K=None, N=None,
                                       verification=None, message="made unknown by the test")
        return sol

    monkeypatch.setattr(controllers.RCMHHC, "_attempt", attempt)
    cfg = CampaignConfig(n=1, seed=5, evaluator="moving_horizon", **MH)
    ev = MovingHorizonEvaluator(cfg)
    prepared = ev.prepare(None)
    row, = ev.evaluate(campaign.plan(cfg, [0]), prepared)
    # (>= : the solver may itself answer almost_optimal, or need a retry, at other samples)
    assert row["almost_steps"] >= 1 and row["retry_steps"] >= 1 and row["solver_failures"] == 0, row
    assert row["fallback_steps"] == 0 and row["error"] == ""
