"""Writing ``fjms paper``'s trajectories.parquet and Figures 6–12, in worker processes or in this one.

Of a plain ``fjms paper`` run on a 2-core machine, about half the time went to importing pandas and matplotlib
and drawing the seven figures after the closed loops had run. :class:`OutputWriter` starts its workers before
the runs: each is a fresh interpreter (``python -c``, :data:`_WORKER_CODE`; no fork of a process with solver
threads, and unlike ``multiprocessing``'s spawn, the caller's ``__main__`` is never re-imported) that imports
pandas and :mod:`fjms.plots` while the loops run and then waits on its standard input for its share of the
work. The files are the same either way: a worker gets plain data
(:meth:`~fjms.closed_loop.ClosedLoopResult.frame_columns`, :func:`fjms.plots.figure_data`) and calls the same
functions as ``jobs=1``. A worker that cannot start or fails leaves its share to this process, which then
writes it (and raises the error, e.g. an unwritable directory, itself).
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

__all__ = ["OutputWriter", "default_jobs"]

#: Idle cores (cores minus the 1-minute load average) :func:`default_jobs` asks for before it starts workers:
#: the closed loops and the workers need a core each, less half a core of load tolerated (on 2 cores: a load
#: average of at most 0.5).
SPARE_CORES = 1.5

#: Seconds a worker may take for its share before this process writes it instead.
WORKER_TIMEOUT_S = 120.0


def default_jobs() -> int:
    """Processes that write the outputs by default: 2 where a core is idle, else 1.

    Workers pay off only where they run beside the closed loops on a core of their own: each is a second
    interpreter that imports pandas and matplotlib (about 1.5 CPU-seconds for the two), which on a busy
    machine only takes time from the runs. So 2 when the cores this process may use exceed the 1-minute
    load average by at least :data:`SPARE_CORES` (what the runs and the workers need), else 1.
    """
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average here: assume the machine is busy
        load = float(cores)
    return 2 if cores - load >= SPARE_CORES else 1


def _write_parquet(columns: Mapping[str, Mapping[str, Any]], path: str) -> None:
    import pandas as pd

    from ..closed_loop.result import frame_from_columns

    frame = pd.concat([frame_from_columns(cols) for cols in columns.values()], ignore_index=True)
    frame["controller"] = frame["controller"].astype(str)
    frame.to_parquet(path, index=False)


def _do(share: Sequence[tuple[str, Any]], columns: Mapping[str, Any], data: Mapping[str, Any], out: str) -> None:
    """Write one share of the outputs: ``("parquet", None)`` or ``("figure", stem)`` items."""
    from ..plots import draw_figure

    for kind, stem in share:
        if kind == "parquet":
            _write_parquet(columns, str(Path(out) / "trajectories.parquet"))
        else:
            draw_figure(stem, data, out)


#: A worker interpreter's program: the same fjms as this process's (its directory, argv[1], is put on the path
#: only if it is not there already, as for a source tree; an installed fjms is found as usual).
_WORKER_CODE = """\
import os, sys
root = sys.argv[1]
if not any(os.path.realpath(p or os.curdir) == root for p in sys.path):
    sys.path.insert(1, root)
from fjms.cli._outputs import _worker_main
raise SystemExit(_worker_main())
"""


class _Worker:
    """One worker interpreter, its stdin (the job goes there) and a file for its stderr."""

    def __init__(self) -> None:
        import fjms

        root = str(Path(fjms.__file__).resolve().parent.parent)  # where this process imports fjms from
        self.err: IO[bytes] = tempfile.TemporaryFile()
        self.proc = subprocess.Popen([sys.executable, "-c", _WORKER_CODE, root], stdin=subprocess.PIPE,
                                     stdout=subprocess.DEVNULL, stderr=self.err)

    def send(self, job: tuple[Any, ...]) -> bool:
        """Hand the job over; False if the worker is gone."""
        if self.proc.stdin is None:
            return False
        try:
            pickle.dump(job, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.proc.stdin.close()
            return True
        except (BrokenPipeError, OSError):
            return False

    def wait(self) -> bool:
        """True if the worker did its share."""
        try:
            return self.proc.wait(timeout=WORKER_TIMEOUT_S) == 0
        except subprocess.TimeoutExpired:
            return False

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        if self.proc.stdin is not None and not self.proc.stdin.closed:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        self.err.close()


class OutputWriter:
    """trajectories.parquet and fig06.png … fig12.png of a ``fjms paper`` run.

    Parameters
    ----------
    jobs : int
        Processes that write (>= 1). 1 writes in this process; more start that many worker interpreters at
        once, which import pandas and matplotlib while the caller runs its closed loops.

    Use as a context manager: leaving it stops the workers that are still running.
    """

    def __init__(self, jobs: int) -> None:
        self.jobs = int(jobs)
        self._workers: list[_Worker] = []
        if self.jobs > 1:
            try:
                for _ in range(self.jobs):
                    self._workers.append(_Worker())
            except OSError:  # cannot start an interpreter here: everything is written in this process
                self.close()
                self.jobs = 1

    def __enter__(self) -> OutputWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers (idempotent)."""
        for w in self._workers:
            w.stop()
        self._workers = []

    def write(self, results: Mapping[str, Any], out: Path) -> None:
        """Write ``out/trajectories.parquet`` and ``out/fig06.png`` … ``fig12.png`` for ``results``.

        Raises
        ------
        OSError
            A file could not be written.
        """
        from .. import plots

        columns = {name: res.frame_columns(name) for name, res in results.items()}
        data = plots.figure_data(results)
        items: list[tuple[str, Any]] = [("parquet", None)] + [("figure", row[0]) for row in plots.FIGURES]
        workers, self._workers = self._workers, []
        shares = [items[i::len(workers)] for i in range(len(workers))] if workers else [items]
        left: list[tuple[str, Any]] = []
        try:
            sent = [w.send((share, columns, data, str(out))) for w, share in zip(workers, shares)]
            for w, share, ok in zip(workers, shares, sent):
                if not (ok and w.wait()):
                    left += share
        finally:
            for w in workers:
                w.stop()
        if not workers:
            left = items
        _do(left, columns, data, str(out))


def _worker_main() -> int:
    """A worker: import what the outputs need, then read one job from stdin and do it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401
    import pandas  # noqa: F401

    from .. import plots  # noqa: F401

    share, columns, data, out = pickle.load(sys.stdin.buffer)
    _do(share, columns, data, out)
    return 0

