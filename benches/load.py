"""Background CPU load for the real-time measurements (issue 10): keep N cores busy, for a time or around a command.

``fjms paper --realtime`` is meant to keep its sampling period while the rest of the machine is busy. This script
makes "the rest of the machine busy" reproducible: it starts N worker processes (default 1, "the other core" of a
2-core machine), each running a pure-Python busy loop, and

* with ``--seconds S``: keeps them busy for S seconds, or
* with ``-- COMMAND ...``: runs COMMAND while they are busy, stops them when it exits and exits with its code
  (128 + signal if it was killed by one, 127 if it cannot be started, 130 if interrupted).

It prints the load averages (as ``uptime`` does) before and after, and the CPU time the busy processes got, on
stderr (COMMAND's own output is untouched). The load average is a 1-minute mean: for a command of a few seconds
the "after" figure lags the real contention, the busy processes' CPU share is the direct measure. A busy process
exits by itself if this script dies (it checks its parent about every 5 ms).

Usage::

    python3 benches/load.py -- fjms paper --realtime --out /tmp/rt     # one core busy around the command
    python3 benches/load.py --cores 2 --seconds 30                       # both cores busy for 30 s
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import queue
import signal
import subprocess
import sys
import time
from typing import Any

EXIT_USAGE = 2
EXIT_NOT_FOUND = 127
EXIT_INTERRUPTED = 130
MAX_SECONDS = 86_400.0  # a day: anything longer is a typo
STOP_WAIT_S = 5.0  # how long a busy process may take to notice the stop before it is killed
START_WAIT_S = 60.0  # how long the busy processes may take to start (a fresh interpreter each)


def _burn(stop: Any, parent: int, out: Any) -> None:
    """Busy loop (pure Python) until ``stop`` is set or the parent process is gone; says ("ready", 0.0) when it
    starts and ("cpu", the CPU time of its loop [s], start-up excluded) when it stops."""
    out.put(("ready", 0.0))
    start = time.process_time()
    n = 0
    while not stop.is_set() and os.getppid() == parent:
        for _ in range(100_000):  # a few ms of pure-Python work between checks
            n += 1
    out.put(("cpu", time.process_time() - start))


def _loadavg() -> str:
    try:
        a, b, c = os.getloadavg()
    except OSError:  # pragma: no cover - not on Linux
        return "load average: unavailable"
    return f"load average: {a:.2f}, {b:.2f}, {c:.2f}"


def _say(msg: str) -> None:
    print(f"load.py: {msg}", file=sys.stderr, flush=True)


def _positive_seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not (math.isfinite(v) and 0.0 < v <= MAX_SECONDS):
        raise argparse.ArgumentTypeError(f"must be finite, > 0 and <= {MAX_SECONDS:g} s, got {text!r}")
    return v


def _cores(text: str) -> int:
    ncpu = os.cpu_count() or 1
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 1 <= v <= ncpu:
        raise argparse.ArgumentTypeError(f"must be >= 1 and <= {ncpu} (the cores of this machine), got {v}")
    return v


def parse(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """The options before ``--`` and the command after it (empty: none). Exits 2 on bad arguments."""
    if "--" in argv:
        i = argv.index("--")
        opts, command = argv[:i], argv[i + 1:]
    else:
        opts, command = argv, []
    p = argparse.ArgumentParser(
        prog="load.py",
        description="Keep N cores busy (pure-Python loops in subprocesses) for --seconds S or while a command "
                    "given after -- runs; prints the load averages before and after.",
        epilog="example: python3 benches/load.py -- fjms paper --realtime --out /tmp/rt",
    )
    p.add_argument("--cores", type=_cores, default=1, metavar="N",
                   help="busy processes, 1 <= N <= the machine's cores (default 1)")
    p.add_argument("--seconds", type=_positive_seconds, default=None, metavar="S",
                   help="keep busy this long (instead of a command)")
    args = p.parse_args(opts)
    if "--" in argv and not command:
        p.error("no command after --")
    if (args.seconds is None) == (not command):
        p.error("give either --seconds S or a command after -- (exactly one)")
    return args, command


def _start(n: int) -> tuple[Any, Any, list[Any]]:
    ctx = mp.get_context("spawn")
    stop, out = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_burn, args=(stop, os.getpid(), out), daemon=True, name=f"load-{i}")
             for i in range(n)]
    for pr in procs:
        pr.start()
    # the command starts only when every busy process is running (a spawned interpreter takes ~0.1 s)
    end = time.monotonic() + START_WAIT_S
    ready = 0
    while ready < n:
        try:
            kind, _ = out.get(timeout=max(0.01, end - time.monotonic()))
        except queue.Empty:
            _stop(stop, out, procs)
            raise RuntimeError(f"the busy processes did not start within {START_WAIT_S:g} s") from None
        ready += kind == "ready"
    return stop, out, procs


def _stop(stop: Any, out: Any, procs: list[Any]) -> float:
    """Stop the busy processes; returns the CPU seconds they reported (those that had to be killed: 0)."""
    stop.set()
    deadline = time.monotonic() + STOP_WAIT_S
    cpu = 0.0
    got = 0
    while got < len(procs) and time.monotonic() < deadline:
        try:
            kind, value = out.get(timeout=max(0.01, deadline - time.monotonic()))
        except queue.Empty:  # the remaining ones are killed below
            break
        if kind == "cpu":
            cpu += value
            got += 1
    for pr in procs:
        pr.join(timeout=max(0.0, deadline - time.monotonic()))
        if pr.is_alive():
            pr.kill()
            pr.join()
    return cpu


def _run_command(command: list[str]) -> int:
    try:
        rc = subprocess.run(command).returncode
    except FileNotFoundError:
        _say(f"cannot run {command[0]!r}: not found")
        return EXIT_NOT_FOUND
    except PermissionError:
        _say(f"cannot run {command[0]!r}: permission denied")
        return EXIT_NOT_FOUND
    return 128 - rc if rc < 0 else rc  # killed by signal s: 128 + s, as a shell reports it


def main(argv: list[str] | None = None) -> int:
    args, command = parse(sys.argv[1:] if argv is None else argv)
    _say(f"before: {_loadavg()} ({os.cpu_count()} cores); starting {args.cores} busy process(es)")

    def _terminate(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _terminate)
    stop, out, procs = _start(args.cores)
    t0 = time.perf_counter()
    try:
        if command:
            rc = _run_command(command)
        else:
            time.sleep(args.seconds)
            rc = 0
    except KeyboardInterrupt:
        rc = EXIT_INTERRUPTED
    finally:
        wall = time.perf_counter() - t0
        cpu = _stop(stop, out, procs)
    share = cpu / (wall * args.cores) if wall > 0 else float("nan")
    _say(f"after: {_loadavg()}; {args.cores} busy process(es) for {wall:.1f} s got {cpu:.1f} s of CPU "
         f"({100 * share:.0f} % of {args.cores} core(s))" + (f"; command exit code {rc}" if command else ""))
    return rc


if __name__ == "__main__":
    sys.exit(main())
