"""Warm-started per-step SDP (issue 10): closed loops of RCMHHC cold, warm, and warm with a deadline, one process.

The five runs of ``benches/sdp_bench.py`` (the paper scenario, 150 samples, and four seeded runs of 50
from random x0) are run in closed loop (:func:`fjms.closed_loop.run`) five times each with backend
``"ipm"``:

* ``cold``: ``warm_start=False`` (part 1's solve: every step from the cold start);
* ``warm``: ``warm_start=True`` (the default), no deadline: every solve to the tolerances;
* ``deadline``: ``warm_start=True, deadline=0.008`` (0.8·Ts), RCMHHC's default ``deadline_margin``;
* ``deadline, margin 0``: the same with ``deadline_margin=0`` (the problem as formulated), right after it;
* ``deadline, no feasible start``: ``deadline`` with ``feasible_start=False`` (the usual warm start).

Under a deadline, each step is followed by the controller's ``idle(until)`` with ``until`` = the step's start + Ts,
the work :func:`fjms.closed_loop.run_realtime` leaves it between samples (σ = 0 of a σ > 0 step, the re-anchoring of
the warm start after a σ = 0 step; untimed, summarised in the "between samples" line).

Each ``RCMHHC.step`` is timed (CPU time of this process, one core, and wall time); ``reset`` is not (it
compiles the problems, solves RCHC's gain and, warm, seeds the start points at x0). Reported per
variant: step median / p95 / max, the solver's own time and iterations (from the step records), steps
verified / truncated / fallback, the relative duality gap of truncated steps, and the largest
difference of the normalised peaks (|u|/u_max, |q|/q_max) from the cold run.

``--budget N[,N...]`` runs the paper scenario with a deadline that is cut by a number of solver
iterations instead of by the clock (machine-independent, so it compares deadline policies where a
timed run only shows the machine's noise): each step's solves together get at most N iterations;
a solve that reaches its share returns its last iterate as the Rust solver does at its time limit
(status ``max_time``, the iterate as the next step's start), and a solve called with none left gets
none (a solver error, as under a real deadline, where the controller tries no further solve).
The controller's own deadline is 1 s, so the clock never binds; ``reset``'s untimed warm-up runs
without the budget. Each N runs with RCMHHC's ``deadline_margin`` 0 and at its default
(:data:`fjms.controllers.deadline.DEADLINE_MARGIN`), or at the values of ``--margins``: the
measurement behind that default; and each of those with ``feasible_start`` on (the default) and off,
or as ``--feasible-start`` says: the measurement behind that default. With it on, the controller uses
the feasible start where it expects fewer than :data:`fjms.controllers.deadline.FEASIBLE_START_BELOW`
iterations; here that is read off N (the runs with N at or above it start as usual).

``--blend`` runs the warm closed loops again for several values of the solver's ``warm_blend``
setting and reports the solver iterations in all (the measurement behind its default,
``rust/src/conic/settings.rs``).

Usage::

    python3 benches/warm_bench.py               # the five variants on all five runs
    python3 benches/warm_bench.py --quick       # the paper run only
    python3 benches/warm_bench.py --blend 0.5,0.7,0.8,0.9,0.99
    python3 benches/warm_bench.py --quick --budget 4,6
    python3 benches/warm_bench.py --quick --budget 4 --margins 0,1e-7,3e-7,1e-6
    python3 benches/warm_bench.py --quick --budget 3,4,6 --margins 3e-7 --feasible-start 1,0
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import dataclasses  # noqa: E402
import itertools  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sdp_bench import controller, scenarios  # noqa: E402

from fjms import closed_loop, conic  # noqa: E402
from fjms.controllers.deadline import DEADLINE_MARGIN  # noqa: E402

VARIANTS = {"cold": {"warm_start": False}, "warm": {"warm_start": True},
            "deadline": {"warm_start": True, "deadline": 0.008},
            "deadline, margin 0": {"warm_start": True, "deadline": 0.008, "deadline_margin": 0.0},
            "deadline, no feasible start": {"warm_start": True, "deadline": 0.008, "feasible_start": False}}


class _Timed:
    """Wraps a controller: CPU and wall time of each step; everything else passes through. Under a deadline,
    after each timed step the controller's ``idle`` gets the rest of the sample, ``Ts`` from the step's start
    (what :func:`fjms.closed_loop.run_realtime` gives it between samples; untimed, counted in ``idle``)."""

    def __init__(self, ctrl, Ts: float) -> None:
        self.ctrl, self.cpu, self.wall, self.Ts, self.idle = ctrl, [], [], Ts, 0

    def reset(self, x0) -> None:
        self.ctrl.reset(x0)

    def step(self, x):
        c0, t0 = time.process_time(), time.perf_counter()
        out = self.ctrl.step(x)
        self.cpu.append(time.process_time() - c0)
        self.wall.append(time.perf_counter() - t0)
        if self.ctrl.deadline is not None:
            self.idle += bool(self.ctrl.idle(t0 + self.Ts))
        return out

    def __getattr__(self, name):
        return getattr(self.ctrl, name)


def run_variant(opts: dict, names: list[str]) -> dict:
    scen = scenarios()
    out = {"cpu": [], "wall": [], "rec": [], "peaks": {}, "idle": [], "idle_solves": 0, "hist": []}
    for name in names:
        t = _Timed(controller(scen[name], "ipm", **opts), scen[name].Ts)
        res = closed_loop.run(t, scen[name])
        out["cpu"] += t.cpu
        out["wall"] += t.wall
        out["rec"] += res.records
        out["idle_solves"] += t.idle
        out["hist"] += t.ctrl.history
        out["idle"] += [r.message for r in res.records if "between samples" in r.message]
        out["peaks"][name] = np.nanmax(np.abs(res.zinf), axis=0)
    return out


def report(name: str, r: dict, cold: dict) -> None:
    cpu, wall = np.array(r["cpu"]) * 1e3, np.array(r["wall"]) * 1e3
    recs = r["rec"]
    st = np.array([x.solve_time for x in recs]) * 1e3
    its = np.array([max(x.iterations, 0) for x in recs])
    trunc = [x for x in recs if x.truncated]
    gaps = np.array([abs(x.gap) for x in trunc])
    dpk = max(float(np.max(np.abs(r["peaks"][k] - cold["peaks"][k]))) for k in r["peaks"])
    print(f"\n[{name}] {len(recs)} steps: step cpu median {np.median(cpu):.2f} ms, p95 {np.percentile(cpu, 95):.2f},"
          f" max {cpu.max():.2f} (wall median {np.median(wall):.2f}, max {wall.max():.2f})")
    print(f"  solver time (records) median {np.median(st):.2f} ms, total {st.sum():.0f} ms; iterations median"
          f" {np.median(its):.0f}, total {its.sum()}; warm steps {sum(x.warm for x in recs)}")
    print(f"  verified {sum(x.verified for x in recs)}, truncated {len(trunc)}, fallback {sum(x.fallback for x in recs)};"
          + (f" truncated gap median {np.median(gaps):.1e}, max {gaps.max():.1e};" if trunc else "")
          + f" max |normalised peak - cold's| {dpk:.1e}")
    if r["idle_solves"]:
        notes = [m.split("between samples after ", 1)[1] for m in r["idle"]]
        idle_its = [int(n.split(" iterations")[0].rsplit(" ", 1)[1]) for n in notes]
        print(f"  between samples (idle): {r['idle_solves']} solves; sigma=0 certified infeasible"
              f" {sum('certified infeasible' in n for n in notes)}, feasible {sum('feasible (' in n for n in notes)},"
              f" not decided {sum('not decided' in n for n in notes)}; re-anchored {sum('re-anchored' in n for n in notes)},"
              f" re-anchoring cut short {sum('re-anchoring' in n for n in notes)}; iterations median {np.median(idle_its):.0f};"
              f" sigma>0 steps {sum(x.sigma > 0 for x in recs)}, sigma=0 decided by a kept certificate"
              f" {sum('previous certificate' in h.message for h in r['hist'])}")
    if r is not cold:
        ccpu, cst = np.array(cold["cpu"]), np.array([x.solve_time for x in cold["rec"]])
        print(f"  against cold, same process: step median {np.median(ccpu) / np.median(np.array(r['cpu'])):.1f}x,"
              f" solver time total {cst.sum() / max(st.sum() / 1e3, 1e-12):.1f}x,"
              f" iterations total {sum(max(x.iterations, 0) for x in cold['rec']) / max(its.sum(), 1):.1f}x")


def blend_sweep(values: list[float], names: list[str]) -> None:
    """The warm closed loops again for each ``warm_blend`` value: solver iterations in all."""
    scen = scenarios()
    for lam in values:
        its, abandoned, fallback = [], 0, 0
        for name in names:
            ctrl = controller(scen[name], "ipm", solver_opts={"warm_blend": lam})
            res = closed_loop.run(ctrl, scen[name])
            its += [max(h.iterations, 0) for h in ctrl.history]
            abandoned += sum("warm start abandoned" in h.message for h in ctrl.history)
            fallback += sum(r.fallback for r in res.records)
        print(f"  warm_blend {lam}: {len(its)} solves, iterations total {sum(its)}, median {np.median(its):.0f},"
              f" max {max(its)}; warm starts abandoned {abandoned}; fallback steps {fallback}", flush=True)


class _IterationBudget:
    """Replaces :meth:`fjms.conic.ConicSolver.solve_data` while active: the solves of one step share
    ``n`` iterations (see ``--budget`` in the module notes); :meth:`new_step` restarts the count."""

    def __init__(self, n: int) -> None:
        self.n, self.used, self.orig = n, 0, conic.ConicSolver.solve_data

    def new_step(self) -> None:
        self.used = 0

    def __enter__(self) -> "_IterationBudget":
        budget, orig = self, self.orig

        def solve_data(solver, q, data, b, warm_start=None, **st):
            left = budget.n - budget.used
            st = {**st, "max_iter": min(left, int(st.get("max_iter", 10**6)))}  # 0 left: the solver refuses
            st.pop("time_limit", None)
            sol = orig(solver, q, data, b, warm_start=warm_start, **st)
            budget.used += sol.iterations
            if sol.iterations >= st["max_iter"] and sol.status in ("max_iterations", "almost_optimal"):
                # cut by the budget: what the solver returns at its time limit, the iterate kept to go on from
                snap = conic.WarmPoint(sol.x.copy(), sol.s.copy(), sol.z.copy(), 1.0, sol.kappa / sol.tau)
                sol = dataclasses.replace(sol, status="max_time", snapshot=snap)
            return sol

        conic.ConicSolver.solve_data = solve_data
        return self

    def __exit__(self, *exc) -> None:
        conic.ConicSolver.solve_data = self.orig


@contextlib.contextmanager
def _counted_choice(n: int):
    """While active, RCMHHC chooses its feasible start from the counted budget ``n`` (below
    :data:`fjms.controllers.deadline.FEASIBLE_START_BELOW` iterations: on) as it chooses it under a clock
    from its measured time per iteration (a counted run's time limit, 1 s, would always say "plenty")."""
    from fjms.controllers import rcmhhc

    old = rcmhhc.FEASIBLE_START_BELOW
    rcmhhc.FEASIBLE_START_BELOW = math.inf if n < old else 0.0
    try:
        yield
    finally:
        rcmhhc.FEASIBLE_START_BELOW = old


def budget_runs(ns: list[int], margins: list[float], starts: list[bool]) -> None:
    """The paper scenario under a deadline of N solver iterations a step, for each deadline_margin and
    feasible_start."""
    scen = scenarios()["paper"]
    for n, margin, feasible in itertools.product(ns, margins, starts):
        with _IterationBudget(n) as budget, _counted_choice(n):
            ctrl = controller(scen, "ipm", warm_start=True, deadline=1.0, deadline_margin=margin,
                              feasible_start=feasible)
            real_step = ctrl.step

            def step(x, _real=real_step, _b=budget):
                _b.new_step()
                return _real(x)

            real_reset = ctrl.reset

            def reset(x0, _real=real_reset, _b=budget, _n=n):
                # reset's warm-up is untimed: no budget there (it also finds feasible_start's interior points)
                _b.n = 10**6
                try:
                    _real(x0)
                finally:
                    _b.n = _n

            ctrl.step = step
            ctrl.reset = reset
            res = closed_loop.run(ctrl, scen)
        recs = res.records
        peaks = np.nanmax(np.abs(res.zinf), axis=0)
        print(f"  budget {n} iterations a step, deadline_margin {margin:g}, feasible_start {feasible}:"
              f" fallback {sum(r.fallback for r in recs)}"
              f" of {len(recs)}, truncated (verified, applied) {sum(r.truncated for r in recs)}"
              f" (gap median {np.median([r.gap for r in recs if r.truncated] or [np.nan]):.1e}),"
              f" almost_optimal {sum(r.status == 'almost_optimal' for r in recs)}, solves {len(ctrl.history)};"
              f" peaks |u1|/u1max {peaks[0]:.4f}, |u2|/u2max {peaks[1]:.4f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the paper run only")
    ap.add_argument("--blend", default="", help="comma-separated warm_blend values to replay (solver only)")
    ap.add_argument("--budget", default="", help="comma-separated iteration budgets a step (paper run; see the notes)")
    ap.add_argument("--margins", default=f"0,{DEADLINE_MARGIN:g}",
                    help="comma-separated deadline_margin values of the --budget runs (default: 0 and RCMHHC's default)")
    ap.add_argument("--feasible-start", default="1,0",
                    help="comma-separated RCMHHC feasible_start values (1/0) of the --budget runs (default: on, then off)")
    args = ap.parse_args()
    names = ["paper"] if args.quick else list(scenarios())
    print(f"load {os.getloadavg()[0]:.2f} (2 cores); runs {names}; timing = whole RCMHHC.step (CPU of this process)")
    if args.blend:
        blend_sweep([float(v) for v in args.blend.split(",")], names)
        return
    if args.budget:
        budget_runs([int(v) for v in args.budget.split(",")], [float(v) for v in args.margins.split(",")],
                    [v.strip() not in ("0", "false", "False") for v in args.feasible_start.split(",")])
        return
    results = {k: run_variant(v, names) for k, v in VARIANTS.items()}
    for k in VARIANTS:
        report(k, results[k], results["cold"])
    print("\ntargets (issue 10): warm step median <= 2 ms, p95 <= 5 ms, max <= 10 ms; solver time >= 4x below cold;"
          " every applied answer verified; peaks within 1e-5 of cold; deadline: truncated gap median <= 1e-4")
    print(f"load at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
