"""The Dask runner: connect to a scheduler, run tasks on a cluster, treat a lost worker as a rerun.

Imports config, faults and store of this package (``dask``/``distributed`` only lazily, they are optional);
must not import the local process runner, :mod:`fjms.campaign.runner` or the worst-case search.
"""

from __future__ import annotations

from typing import Any, Mapping

from ..errors import ParameterError
from .config import _Planner
from .faults import _Recorder, _run_task_encoded
from .store import Store


#: Dask exceptions that mean "the worker running it went away", not "the case failed".
_DASK_LOST = ("KilledWorker", "CommClosedError", "CancelledError", "FutureCancelledError", "WorkerLostError")


def _connect_dask(scheduler: str, timeout: float) -> Any:
    if not isinstance(scheduler, str) or not scheduler.startswith(("tcp://", "tls://", "inproc://", "ws://")):
        raise ParameterError(f"scheduler must be an address like tcp://HOST:PORT, got {scheduler!r}")
    try:
        import dask
        from distributed import Client
    except ImportError:
        raise ParameterError("scheduler given but dask.distributed is not installed (pip install fjms[dask])") from None
    try:
        with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout}s"}):
            return Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ParameterError(
            f"scheduler {scheduler} unreachable within {timeout:g} s ({type(exc).__name__}: {exc}); no case was run"
        ) from None


def _execute_dask(
    client: Any,
    store: Store,
    evaluator: Any,
    prepared: Any,
    cases: _Planner,
    pending: list[list[int]],
    faults: Mapping[str, frozenset[int]],
    rec: _Recorder,
) -> None:
    """Run the tasks ``pending`` on the Dask cluster of ``client``; rows go to ``rec``."""
    from distributed import as_completed

    # evaluator and prepared context travel inside each task (they are small): scattered data would be lost
    # with the worker holding it, taking every dependent task with it
    futs = {}
    try:
        while pending:
            for ids in pending:
                att = store.begin_attempt(ids)
                f = client.submit(_run_task_encoded, evaluator, prepared, cases.chunk(ids), att, faults, pure=False)
                futs[f] = ids
            pending = []
            for fut in as_completed(list(futs), loop=client.loop):
                ids = futs.pop(fut)
                try:
                    rows = fut.result()
                except Exception as exc:
                    if type(exc).__name__ in _DASK_LOST:
                        pending.extend([[i] for i in rec.give_up(ids, f"dask worker lost: {exc}")])
                        continue
                    rec.on_rows(rec.error_rows(ids, exc))
                    continue
                rec.on_encoded(rows)
    except BaseException:
        for f in futs:
            f.cancel()
        raise
