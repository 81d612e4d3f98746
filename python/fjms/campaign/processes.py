"""The local runner: a process pool with an orphan watchdog, suspects rerun alone after a worker crash.

Owns :func:`_execute` (submit tasks, hand rows to the driver's recorder as they finish, replace dead
workers).  Imports config, faults and store of this package; must not import the Dask runner,
:mod:`fjms.campaign.runner` or the worst-case search.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import multiprocessing
import os
import signal
import time
from typing import Any, Mapping

from .config import _Planner
from .faults import _Recorder, _run_task_encoded
from .store import Store


def _proc_identity(pid: int) -> tuple[str, str] | None:
    """(state, start time) of a process from /proc, None if it is gone; ("?", "") without /proc."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read().decode("ascii", "replace")
    except FileNotFoundError:
        if not os.path.isdir("/proc/self"):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return None
            except PermissionError:
                pass
            return ("?", "")
        return None
    except OSError:
        return ("?", "")
    fields = stat[stat.rindex(")") + 2 :].split()
    return (fields[0], fields[19])  # state, starttime (fields 3 and 22 of proc(5))


def _orphan_watchdog(driver: int, start: str) -> None:
    while True:
        time.sleep(0.5)
        ident = _proc_identity(driver)
        if ident is None or ident[0] in ("Z", "X") or (start and ident[1] != start):
            os._exit(1)


def _worker_init(driver: int, start: str) -> None:
    """Worker initializer: exit when the driver process is gone (dead, zombie, or its pid reused).

    A killed driver cannot shut its pool down, and a forkserver pool worker keeps the forkserver alive and
    holds both ends of its task queue, so without this it would wait for work forever.
    """
    import threading

    # Ctrl-C is the driver's business: it stores what is finished and stops the workers itself
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_orphan_watchdog, args=(driver, start), daemon=True, name="fjms-orphan-watchdog").start()


#: Imported once by the forkserver, so that each worker forked from it starts with them loaded instead of
#: importing them itself (about 0.25 s per worker; the forkserver outlives the pool, so a second campaign
#: in the same process starts its workers at once).  Missing modules are skipped by multiprocessing.
_PRELOAD = ("fjms.campaign", "fjms.plant", "fjms.model", "fjms.scenario", "fjms.params")


def _new_pool(workers: int) -> cf.ProcessPoolExecutor:
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        from multiprocessing import forkserver

        # keep what the program asked for (default ["__main__"]); effective only before the server starts
        current = list(getattr(getattr(forkserver, "_forkserver", None), "_preload_modules", None) or ["__main__"])
        ctx.set_forkserver_preload(current + [m for m in _PRELOAD if m not in current])
    else:
        ctx = multiprocessing.get_context("spawn")
    ident = _proc_identity(os.getpid())
    return cf.ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_worker_init,
        initargs=(os.getpid(), ident[1] if ident else ""),
    )


def _execute(
    store: Store,
    evaluator: Any,
    prepared: Any,
    cases: _Planner,
    pending: list[list[int]],
    workers: int,
    faults: Mapping[str, frozenset[int]],
    rec: _Recorder,
) -> None:
    """Run the tasks ``pending`` (lists of case ids) in local worker processes; rows go to ``rec``."""
    # A sliding window of 2·W tasks in flight.  A dead worker breaks the whole pool and every task in flight
    # fails with it, so the cases of those tasks become *suspects*: they are rerun one case at a time in a
    # single-worker pool, where a crash can only be the running case's own.  A case is given up (stored with
    # a WorkerLost error) once it has used max_attempts attempts and crashed alone; an innocent case is charged
    # at most one extra attempt per crash of another case.
    queue = collections.deque(pending)
    suspects: collections.deque[list[int]] = collections.deque()
    while queue or suspects:
        isolate = bool(suspects)
        source = suspects if isolate else queue
        window = 1 if isolate else 2 * workers
        pool = _new_pool(1 if isolate else workers)
        inflight: dict[cf.Future[Any], list[int]] = {}
        broken: list[list[int]] = []
        dead = False

        def submit_next() -> None:
            nonlocal dead
            ids = source.popleft()
            att = store.begin_attempt(ids)
            try:
                inflight[pool.submit(_run_task_encoded, evaluator, prepared, cases.chunk(ids), att, faults)] = ids
            except cf.process.BrokenProcessPool:  # broke before its failed futures were reported
                store.refund_attempt(ids)  # never handed to a worker
                source.appendleft(ids)
                dead = True

        try:
            while not dead and source and len(inflight) < window:
                submit_next()
            while inflight:
                finished, _ = cf.wait(list(inflight), return_when=cf.FIRST_COMPLETED)
                for fut in finished:
                    ids = inflight.pop(fut)
                    try:
                        rows = fut.result()
                    except cf.process.BrokenProcessPool:
                        broken.append(ids)
                        continue
                    except Exception as exc:  # pickling or other transport failure: store the error per case
                        rec.on_rows(rec.error_rows(ids, exc))
                        continue
                    rec.on_encoded(rows)
                while not (broken or dead) and source and len(inflight) < window:
                    submit_next()
        except BaseException:
            # interrupted (Ctrl-C, driver-int): abandon the running cases — they are not stored and will be
            # rerun on resume — rather than wait for them
            procs = getattr(pool, "_processes", None) or {}
            for proc in list(procs.values()):
                proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        for ids in broken:
            if isolate:  # a lone case crashed its worker: it is the culprit
                suspects.extendleft([[i] for i in rec.give_up(ids, "worker process died")])
            else:
                suspects.extend([[i] for i in ids])
