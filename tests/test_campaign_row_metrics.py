"""The per-case columns computed from a run (fjms.campaign.row_metrics) and the gain record (gain_record).

Every kind of row has its controller columns in one order: the moving-horizon rows (from a run's records),
the fixed-gain and linear-test rows (one gain, no per-sample solve) and the LFT rows (with ``solved_steps``
after them). The names the rest of the package, the benches and the tests import from
:mod:`fjms.campaign.evaluators` and :mod:`fjms.campaign.lft_cases` stay importable there.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from fjms.campaign import evaluators, gain_record, lft_cases, row_metrics


def _run(n=3):
    rec = SimpleNamespace(iterations=7, retries=0, fallback=False, solver="ipm", warm=True, truncated=False,
                          status="optimal", gap=1e-9)
    return SimpleNamespace(steps_run=n, lam=np.ones(n), sigma=np.zeros(n), solve_time=np.full(n, 1e-3),
                           verified=np.ones(n, dtype=bool), fallback=np.zeros(n, dtype=bool),
                           status=["optimal"] * n, records=[rec] * n)


def test_every_row_kind_has_the_controller_columns_in_one_order():
    mh = row_metrics._moving_horizon_columns(_run())
    fixed = row_metrics._fixed_gain_columns(2.5, -1, 0.25)
    assert list(fixed) == list(mh)
    assert fixed["lambda_min"] == fixed["lambda_max"] == 2.5 and fixed["iterations_total"] == -1
    assert fixed["solve_time_median"] == fixed["solve_time_max"] == fixed["solve_time_total"] == 0.25
    assert math.isnan(fixed["gap_max"])
    assert all(fixed[k] == 0 for k in ("sigma_steps", "fallback_steps", "solver_failures", "warm_steps",
                                       "truncated_steps", "retry_steps", "almost_steps"))
    lft = row_metrics._lft_controller_columns(_run(), "cvxopt")
    assert list(lft) == list(mh) + ["solved_steps"] and lft["solved_steps"] == 3 and lft["solver_failures"] == 0
    assert mh["warm_steps"] == 3 and mh["iterations_total"] == 21


def test_gain_record_fields_and_order():
    res = SimpleNamespace(K=np.zeros((2, 8)), lam=1.5, N=np.eye(8), status="optimal", solver="ipm", iterations=None,
                          solve_time=0.5)
    rec = gain_record._gain_record(res, 0.3)
    assert list(rec) == ["K", "lam", "N", "status", "solver", "iterations", "solve_time", "verification", "rho_f"]
    assert rec["iterations"] is None and rec["verification"] is None and rec["rho_f"] == 0.3
    assert rec["K"] == np.zeros((2, 8)).tolist()


def test_names_stay_importable_where_they_were():
    for name in ("_base_scenario", "_case_arrays", "_case_scenario", "_limits", "_params", "_load_gain",
                 "_moving_horizon_columns", "DEFAULT_RETRY_SOLVER", "_moving_horizon_controller", "_package_version",
                 "_check_backend", "FixedGainEvaluator", "MovingHorizonEvaluator", "LinearTestEvaluator",
                 "default_evaluator"):
        assert hasattr(evaluators, name), name
    assert evaluators._moving_horizon_columns is row_metrics._moving_horizon_columns
    assert lft_cases.lft_metrics is row_metrics.lft_metrics and lft_cases.__all__ == ["LFTEvaluator", "lft_metrics"]
