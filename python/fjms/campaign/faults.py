"""Fault injection (tests) and the task a worker runs: :func:`parse_faults`, :class:`InjectedFault`.

The environment variable ``FJMS_FAULT_INJECT`` (read by the driver, shipped to the workers with each task)
holds comma-separated ``ACTION:CASE_ID`` items:

``kill:i``
    the worker process evaluating case ``i`` kills itself (SIGKILL) on the case's first attempt;
``kill-always:i``
    the same on every attempt (the case is finally stored with a ``WorkerLost`` error);
``raise:i``
    case ``i`` raises :class:`InjectedFault` on its first attempt (the case is stored with the error text);
``driver-kill:i``
    the driver kills itself (SIGKILL) right after case ``i`` has been stored;
``driver-int:i``
    the driver raises ``KeyboardInterrupt`` (as Ctrl-C would) right after case ``i`` has been stored.

Attempts are counted in the store, so "first attempt" survives a driver restart.  The worker-side faults are
applied in :func:`_run_task` (the function every runner ships to its workers), the driver-side ones by the
runners.  Imports config and evaluators of this package; must not import the store or the runners.
"""

from __future__ import annotations

import os
import signal
from typing import Any, Mapping, Sequence

from ..errors import ParameterError, StateError
from .config import CampaignConfig, Case
from .evaluators import _package_version


FAULT_ENV = "FJMS_FAULT_INJECT"

FAULT_ACTIONS = ("kill", "kill-always", "raise", "driver-kill", "driver-int")



class InjectedFault(RuntimeError):
    """The error raised by a ``raise:i`` item of ``FJMS_FAULT_INJECT`` (test-only)."""



def parse_faults(spec: str | None) -> dict[str, frozenset[int]]:
    """Parse a ``FJMS_FAULT_INJECT`` value ("kill:3,raise:5,driver-kill:7") into {action: {case ids}}."""
    out: dict[str, set[int]] = {a: set() for a in FAULT_ACTIONS}
    if spec:
        for item in spec.split(","):
            item = item.strip()
            if not item:
                continue
            action, sep, idx = item.rpartition(":")
            if not sep or action not in FAULT_ACTIONS:
                raise ParameterError(
                    f"{FAULT_ENV} item {item!r} must be ACTION:CASE_ID with ACTION in {FAULT_ACTIONS}"
                )
            try:
                out[action].add(int(idx))
            except ValueError:
                raise ParameterError(f"{FAULT_ENV} item {item!r}: case id must be an integer") from None
    return {a: frozenset(v) for a, v in out.items()}



def _error_row(case: Case, config: CampaignConfig, message: str) -> dict[str, Any]:
    row = case.columns(config)
    row["error"] = message
    row["fjms_version"] = _package_version()
    return row



def _run_task(
    evaluator: Any,
    prepared: Any,
    cases: Sequence[Case],
    attempts: Mapping[int, int],
    faults: Mapping[str, frozenset[int]],
) -> list[dict[str, Any]]:
    """Evaluate a task on a worker; a case that raises becomes a row with its error text."""
    config = evaluator.config
    for c in cases:
        if c.case_id in faults.get("kill-always", ()) or (
            c.case_id in faults.get("kill", ()) and attempts.get(c.case_id, 1) == 1
        ):
            os.kill(os.getpid(), signal.SIGKILL)
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for c in cases:
        if c.case_id in faults.get("raise", ()) and attempts.get(c.case_id, 1) == 1:
            rows[c.case_id] = _error_row(c, config, f"InjectedFault: {FAULT_ENV} raise:{c.case_id}")
        else:
            todo.append(c)
    if todo:
        try:
            got = evaluator.evaluate(todo, prepared)
        except Exception as err:
            if len(todo) == 1:
                got = [_error_row(todo[0], config, f"{type(err).__name__}: {err}")]
            else:  # find the culprit(s): evaluate one by one
                got = []
                for c in todo:
                    got.extend(_run_task(evaluator, prepared, [c], {}, {}))
        for r in got:
            rows[int(r["case_id"])] = r
    missing = [c.case_id for c in cases if c.case_id not in rows]
    if missing:
        raise StateError(f"evaluator {type(evaluator).__name__} returned no row for case ids {missing}")
    for c in cases:
        rows[c.case_id]["attempts"] = int(attempts.get(c.case_id, 1))
    return [rows[c.case_id] for c in cases]
