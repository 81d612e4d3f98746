"""What a case of a campaign over an LFT system computes: :class:`LFTEvaluator` and the rows it returns.

Each case is :func:`fjms.closed_loop.run_lft` of the campaign's :class:`fjms.lft.DiscreteLFTSystem` under RCHC
(the gain of (51), solved once on the driver, recorded in ``DIR/gain.json`` and shipped with the solved
controller to the workers) or RCMHHC ((59), one controller per worker thread, reset per case), with the case's
δ sequence, x(0) and disturbance (:class:`fjms.campaign.lft_plan.LFTCase`).  Owns the evaluator, its
``gain.json`` resume check and the per-thread controller; the columns computed from a run (:func:`lft_metrics`,
the controller columns) are :mod:`fjms.campaign.row_metrics`' (``lft_metrics`` is re-exported here), the gain
record's fields :mod:`fjms.campaign.gain_record`'.  Imports config, lft_plan, row_metrics, gain_record and, from
:mod:`fjms.campaign.evaluators`, the version and the backend check, and, lazily, :mod:`fjms.closed_loop` and
:mod:`fjms.controllers`; must not import the store, the runners or the worst-case search.

Columns of a row:

* identifying (:meth:`LFTCase.columns`): ``case_id``, ``seed``, ``system``, ``delta1`` … ``delta<nd>``,
  ``delta_switch``, ``delta_scale``, ``disturbance_scale``, ``amplitude_scale``, ``phase``, ``x0_scale``,
  ``x0_1`` … ``x0_<n>``, ``x0_norm``, ``controller``, ``constraint_mode``;
* constraint metrics (:func:`lft_metrics`): ``peak_zinf_<i>`` = max_k |z∞,i(k)| and ``viol_steps_zinf_<i>`` =
  samples with |z∞,i(k)| > 1 for i = 1 … ni, ``violation_steps`` (samples with any violation),
  ``worst_peak_norm``, ``max_violation``, ``diverged``, ``diverged_at``, ``final_state_norm`` = ‖x(S)‖₂ and
  ``final_state_ratio`` = ‖x(S)‖₂ / ‖x(0)‖₂ (inf after a divergence, NaN when x(0) = 0);
* controller, over the samples that were run: ``lambda_min``, ``lambda_max``, ``solved_steps`` (applied answer
  a verified solve or RCHC's fixed gain), ``solver_failures`` (the others), ``fallback_steps``,
  ``retry_steps``, ``sigma_steps``, ``warm_steps``, ``truncated_steps``, ``almost_steps``,
  ``iterations_total``, ``gap_max`` (:func:`fjms.campaign.row_metrics._lft_controller_columns`, as
  :func:`fjms.campaign.row_metrics._moving_horizon_columns`);
* execution (may differ between runs of a case): ``solve_time_median``, ``solve_time_max``,
  ``solve_time_total`` [s], ``wall_time`` [s], ``attempts``; ``error``, ``fjms_version``.

With ``CampaignConfig.deadline`` None every column but the execution ones is a function of (arguments, seed,
case id).
"""

from __future__ import annotations

import copy
import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .._io import atomic_write_text
from ..errors import ParameterError, SolverError, StateError
from .config import CampaignConfig
from .evaluators import _check_backend, _package_version
from .gain_record import _gain_record
from .lft_plan import LFTCase, system_from_spec
from .row_metrics import DEFAULT_RETRY_SOLVER, _lft_controller_columns, lft_metrics

__all__ = ["LFTEvaluator", "lft_metrics"]


#: One controller per worker thread, re-used by consecutive cases of the same campaign: (key, controller).
_CONTROLLERS = threading.local()


@dataclass
class LFTEvaluator:
    """Cases of a campaign over an LFT system: :func:`fjms.closed_loop.run_lft` under RCHC or RCMHHC.

    ``prepare(out_dir)`` rebuilds the system; for RCHC it solves (51) once (``fjms.controllers.RCHC`` with the
    config's ρ_f and backend), refuses an unverified gain (:class:`fjms.errors.SolverError`), writes
    ``DIR/gain.json`` (gain, λ, N, solver, status, iterations, time, verification) or, on a resume, checks that
    the gain solved now is the recorded one bit for bit (:class:`fjms.errors.StateError` otherwise), and
    ships the solved controller to the workers (each task works on its own copy, reset per case).  For
    RCMHHC each worker thread builds one ``fjms.controllers.RCMHHC`` (ρ_f, χ1, χ2, constraint mode, backend,
    warm start, deadline of the config), reset by ``run_lft`` for every case.

    Parameters
    ----------
    config : CampaignConfig
        With ``system`` given.
    batch_size : int or None
        Cases per task (None: 64 for RCHC, 1 for RCMHHC).
    name : str
        The evaluator's name, recorded in ``campaign.json`` (``"lft"``).
    """

    config: CampaignConfig
    batch_size: int | None = None
    name: str = "lft"

    def __post_init__(self) -> None:
        if not isinstance(self.config, CampaignConfig) or self.config.system is None:
            raise ParameterError("LFTEvaluator needs a CampaignConfig with a system (system=...)")
        if self.batch_size is None:
            self.batch_size = 64 if self.config.controller == "rchc" else 1

    def prepare(self, out_dir: str | os.PathLike[str] | None) -> dict[str, Any]:
        """Check the backend and, for RCHC, solve (51) once and record or check ``out_dir/gain.json``.

        Parameters
        ----------
        out_dir : path or None
            Campaign directory holding ``gain.json`` (RCHC only); None: the gain is neither written nor checked.

        Returns
        -------
        dict
            ``fjms_version`` and ``controller`` (the solved ``fjms.controllers.RCHC``; None for RCMHHC).

        Raises
        ------
        fjms.errors.SolverError
            RCHC (51) failed for the campaign's system.
        fjms.errors.StateError
            ``gain.json`` is unreadable or holds another gain than the one solved now.
        """
        config = self.config
        system = system_from_spec(config.system)
        _check_backend(config.backend)
        prepared: dict[str, Any] = {"fjms_version": _package_version(), "controller": None}
        if config.controller != "rchc":
            return prepared
        from ..controllers import RCHC

        ctrl = RCHC(system, rho_f=config.rho_f, backend=config.backend)
        try:
            ctrl.solve()
        except SolverError as exc:
            raise SolverError(f"RCHC (51) for the campaign's system: {exc}") from None
        rec = _gain_record(ctrl.result, ctrl.rho_f)
        gain_path = None if out_dir is None else Path(out_dir) / "gain.json"
        if gain_path is not None and gain_path.exists():
            try:
                old = json.loads(gain_path.read_text())
                same = old["K"] == rec["K"] and old["lam"] == rec["lam"]
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise StateError(f"{gain_path} exists but is not a readable gain record ({exc}); delete it") from None
            if not same:
                raise StateError(f"{gain_path} holds another gain than the one solved now (lambda {old.get('lam')!r} "
                                 f"vs {rec['lam']!r}): another fjms or solver version; delete it or use another "
                                 f"--out directory")
        elif gain_path is not None:
            atomic_write_text(gain_path, json.dumps(rec, indent=2))
        prepared["controller"] = ctrl
        return prepared

    def _controller(self, prepared: Mapping[str, Any]) -> Any:
        if prepared.get("controller") is not None:
            return copy.deepcopy(prepared["controller"])  # this task's own: reset/step change its state
        key = json.dumps(self.config.to_dict(), sort_keys=True)
        held = getattr(_CONTROLLERS, "held", None)
        if held is not None and held[0] == key:
            return held[1]
        from ..controllers import RCMHHC

        c = self.config
        ctrl = RCMHHC(system_from_spec(c.system), rho_f=c.rho_f, chi1=c.chi1, chi2=c.chi2,
                      constraint_mode=c.constraint_mode, backend=c.backend, warm_start=c.warm_start,
                      deadline=c.deadline, deadline_margin=c.deadline_margin, feasible_start=c.feasible_start)
        _CONTROLLERS.held = (key, ctrl)
        return ctrl

    def evaluate(self, cases: Sequence[LFTCase], prepared: Mapping[str, Any]) -> list[dict[str, Any]]:
        """Rows of the given cases, each a :func:`fjms.closed_loop.run_lft` of ``config.steps`` samples.

        Parameters
        ----------
        cases : sequence of LFTCase
            The cases of one task.
        prepared : mapping
            What :meth:`prepare` returned.

        Returns
        -------
        list of dict
            One row per case, in the order of ``cases`` (columns of the module docstring).
        """
        from ..closed_loop import run_lft

        system = system_from_spec(self.config.system)
        S = int(self.config.steps)
        ctrl = self._controller(prepared)
        retry = getattr(ctrl, "retry_solver", DEFAULT_RETRY_SOLVER)
        version = prepared.get("fjms_version") or _package_version()
        rows = []
        for c in cases:
            t0 = time.perf_counter()
            res = run_lft(ctrl, system, np.asarray(c.x0, dtype=float), S, delta=c.delta_sequence(S),
                          w=c.disturbance(S, system.n_w))
            row = c.columns(self.config)
            row.update(lft_metrics(res))
            row.update(_lft_controller_columns(res, retry))
            row["wall_time"] = time.perf_counter() - t0
            row["error"] = ""
            row["fjms_version"] = version
            rows.append(row)
        return rows
