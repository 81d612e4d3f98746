"""The ``paper`` subcommand of the ``fjms`` console script: section 6 of the paper, Figures 6–12.

:func:`register` adds it to the subparsers of :mod:`fjms.cli`.  Imports ``fjms.closed_loop``, ``fjms.plots``
and pandas lazily inside the handler; must not import the campaign layer.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import FjmsError, ParameterError, ScenarioError
from ._common import EXIT_INTERRUPTED, EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, _versions

_PAPER_DESCRIPTION = """\
Reproduce the simulation study of section 6 of Li et al. (Mathematics 2023, 11, 3593): the fixed-gain robust
constrained H-infinity controller RCHC (the gain of LMI problem (51), which section 6 calls "(52)") and the
robust constrained moving-horizon H-infinity controller RCMHHC (problem (59), one SDP per sample), each in
closed loop with the nonlinear two-link flexible-joint plant of eq. (3)-(4), under the disturbance of eq. (64)
and the real-stiffness schedule of eq. (63).

Outputs written to DIR:
  summary.json          per controller ("rchc", "rcmhhc"): peak_u_norm [2], peak_q_norm [2],
                        violations {u1, u2, q1, q2: lists of k with |z_inf| > 1}, lambda {min, max, final},
                        sigma_steps, fallback_steps, truncated_steps, solver_failures (lists of k), n_fallback,
                        n_truncated, solve_time_ms and compute_time_ms {median, p95, max} (solver time; wall
                        time of each step call), realtime, deadline_s, deadline_misses, deadline_missed_steps,
                        max_sample_lag_ms, final_state_norm, dissipation (Theorem 1, property 3), diverged_at;
                        plus the scenario, the command line and package versions.
  trajectories.parquet  long format, one row per controller and sample k: controller, k, t, x1..x8, u1, u2,
                        K11..K28, z2_1, z2_2, zinf_1..zinf_4, w1, w2, k1, k2, lambda, rho, sigma, ellipsoid,
                        solve_time, status, verified, fallback, certified, truncated, compute_time,
                        deadline_met.
  fig06.png..fig12.png  Figures 6-12 of the paper: q1'', q2'' [rad/s^2], q1/q1max, q2/q2max, u1/u1max,
                        u2/u2max, lambda_k; both controllers on each axis, constraint bounds +-1 drawn.
A summary table is printed on stdout and a progress bar over the RCMHHC samples on stderr (not with --quiet).

--realtime paces both closed loops at Ts of wall-clock time (fjms.closed_loop.run_realtime): sample k is taken at
t0 + k*Ts, a controller without a deadline (RCMHHC's default) gets 0.8*Ts per step, and a step that takes longer
than Ts is a deadline miss (the previous gain is applied at that sample). The table and summary.json then report
the misses, the truncated and fallback steps and the worst compute time. Without --realtime the loops run as
fast as they can (deadline_misses 0, realtime false). --deadline-margin M (with --realtime) sets RCMHHC's
deadline_margin (fjms.controllers.DEADLINE_MARGIN, 3e-7, by default; 0 solves the problem as formulated), and
--no-feasible-start (with --realtime) starts RCMHHC's warm solves as usual instead of primal feasible. The paced
loop waits for a sample with its core kept busy; --wait sleep (with --realtime) gives the core away instead, at
the price of slower steps (fjms.closed_loop.WAITS says what was measured).

The scenario defaults are the paper's (150 samples, Ts = 0.01 s, x(0) = 0, disturbance channel "link_rate",
rho_f = 10, chi1 = 0.1, chi2 = 1). The paper gives neither the disturbance input matrix B_omega nor x(0); see
docs/paper_comparison.md. A TOML scenario file may set any of the keys steps, Ts, substeps, x0 (8 numbers),
disturbance (link_rate | link_acc | link_torque | motor_torque), w_amplitude, w_phase, w_windows (list of
[k_start, k_end, sign]), stiffness (list of [k_start, factor1, factor2]), rho_f, chi1, chi2, constraint_mode;
unknown keys and out-of-range values are rejected (exit code 2).

Exit codes: 0 done, 2 bad arguments or scenario, 3 the run failed (message says why; a diverged closed loop
still writes its outputs), 130 interrupted.
"""


def register(subparsers: Any) -> None:
    """Add ``paper`` to the ``fjms`` subparsers (its handler is set as ``handler``)."""
    p = subparsers.add_parser(
        "paper",
        help="reproduce the paper's section 6 (Figures 6-12, summary.json, trajectories.parquet)",
        description=_PAPER_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, metavar="DIR", type=Path,
                   help="output directory (created if missing; existing files of the same name are replaced)")
    p.add_argument("--controller", choices=("rchc", "rcmhhc", "both"), default="both",
                   help="which controller(s) to run (default: both)")
    p.add_argument("--constraint-mode", choices=("paper", "consistent"), default=None,
                   help="RCMHHC constraint LMI (54): 'paper' keeps rho_f as printed; 'consistent' tightens it "
                        "with rho_f(1+sigma) so the constraint guarantee survives sigma > 0 "
                        "(default: the scenario's, 'paper')")
    p.add_argument("--scenario", metavar="FILE", type=Path, default=None,
                   help="TOML scenario file overriding the paper's defaults (keys listed above)")
    p.add_argument("--backend", default="ipm", metavar="NAME",
                   help="per-step SDP backend of both controllers: ipm (the Rust interior-point solver, "
                        "default), cvxpy (the reference path: cvxpy + Clarabel) or clarabel_direct")
    p.add_argument("--realtime", action="store_true",
                   help="pace the closed loops at Ts of wall-clock time, RCMHHC with a 0.8*Ts deadline per step; "
                        "count the steps that overran Ts (see above)")
    p.add_argument("--deadline-margin", type=float, default=None, metavar="M",
                   help="with --realtime: how far (relative) RCMHHC's warm solves hold the cones inside their "
                        "boundary so that a step cut short by the deadline can pass verification, in [0, 1e-3) "
                        "(default 3e-7; 0: the problem as formulated)")
    p.add_argument("--no-feasible-start", dest="feasible_start", action="store_false",
                   help="with --realtime: RCMHHC's warm solves start as usual, not primal feasible (see above)")
    p.add_argument("--wait", choices=("spin", "sleep"), default=None,
                   help="with --realtime: wait for a sample with the core kept busy (spin, default) or sleeping")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary table")
    p.set_defaults(handler=_cmd_paper)


def _err(msg: str) -> None:
    print(f"fjms paper: error: {msg}", file=sys.stderr)


def _ranges(ks: Sequence[int]) -> str:
    """[74, 75, 76, 77, 82] -> '74-77, 82' (empty -> '-')."""
    if not ks:
        return "-"
    parts = []
    start = prev = ks[0]
    for k in list(ks[1:]) + [None]:
        if k is not None and k == prev + 1:
            prev = k
            continue
        parts.append(f"{start}" if start == prev else f"{start}-{prev}")
        if k is not None:
            start = prev = k
    return ", ".join(parts)


def _fmt(v: Any, spec: str = ".4f") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _deadline_cell(s: dict[str, Any]) -> str:
    """'8.0 / 0' (the controller's deadline [ms] / the misses) for a paced run, '- (not paced)' otherwise."""
    if not s["realtime"]:
        return "- (not paced)"
    d = s["deadline_s"]
    return f"{'-' if d is None else format(d * 1e3, '.1f')} / {s['deadline_misses']}"


def _table(summaries: dict[str, dict[str, Any]]) -> str:
    rows = [
        ("peak |u1|/u1max", lambda s: _fmt(s["peak_u_norm"][0])),
        ("peak |u2|/u2max", lambda s: _fmt(s["peak_u_norm"][1])),
        ("peak |q1|/q1max", lambda s: _fmt(s["peak_q_norm"][0])),
        ("peak |q2|/q2max", lambda s: _fmt(s["peak_q_norm"][1])),
        ("u1 violated at k", lambda s: _ranges(s["violations"]["u1"])),
        ("u2 violated at k", lambda s: _ranges(s["violations"]["u2"])),
        ("q1 violated at k", lambda s: _ranges(s["violations"]["q1"])),
        ("q2 violated at k", lambda s: _ranges(s["violations"]["q2"])),
        ("q2/q2max at k=136", lambda s: _fmt(s.get("q2_norm_at_136"))),
        ("lambda min/max/final", lambda s: "/".join(_fmt(s["lambda"][k], ".3f") for k in ("min", "max", "final"))),
        ("sigma > 0 at k", lambda s: _ranges(s["sigma_steps"])),
        ("fallback at k", lambda s: _ranges(s["fallback_steps"])),
        ("solver failures at k", lambda s: _ranges(s["solver_failures"])),
        ("solve ms median/p95", lambda s: "/".join(_fmt(s["solve_time_ms"][k], ".1f") for k in ("median", "p95"))),
        ("step ms median/p95/max", lambda s: "/".join(_fmt(s["compute_time_ms"][k], ".1f")
                                                     for k in ("median", "p95", "max"))),
        ("truncated / fallback", lambda s: f"{s['n_truncated']} / {s['n_fallback']}"),
        ("deadline [ms] / misses", _deadline_cell),
        ("||x(S)||", lambda s: _fmt(s["final_state_norm"], ".3e")),
        ("diverged at k", lambda s: "never" if s["diverged_at"] < 0 else str(s["diverged_at"])),
        ("wall time [s]", lambda s: _fmt(s["wall_time_s"], ".2f")),
    ]
    names = list(summaries)
    cells = [[label] + [f(summaries[n]) for n in names] for label, f in rows]
    head = [""] + names
    width = [max(len(str(r[i])) for r in cells + [head]) for i in range(len(head))]
    line = lambda r: "  ".join(str(c).ljust(w) for c, w in zip(r, width)).rstrip()  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in width])] + [line(r) for r in cells])


def _cmd_paper(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    from .. import lmi
    from ..closed_loop import Scenario, build_controller, run, run_realtime

    if args.backend not in lmi.BACKENDS:
        _err(f"--backend must be one of {', '.join(lmi.BACKENDS)}, got {args.backend!r}")
        return EXIT_USAGE
    if not args.feasible_start and not args.realtime:
        _err("--no-feasible-start applies only with --realtime (without it every step runs to tolerance)")
        return EXIT_USAGE
    if args.wait is not None and not args.realtime:
        _err("--wait applies only with --realtime (without it the loops do not wait)")
        return EXIT_USAGE
    if args.deadline_margin is not None:
        from ..controllers.protocol import check_deadline_margin

        if not args.realtime:
            _err("--deadline-margin applies only with --realtime (without it every step runs to tolerance)")
            return EXIT_USAGE
        try:
            check_deadline_margin(args.deadline_margin, "--deadline-margin")  # RCMHHC's own check
        except ParameterError as e:
            _err(str(e))
            return EXIT_USAGE

    try:
        scenario = Scenario.from_toml(args.scenario) if args.scenario is not None else Scenario()
        if args.constraint_mode is not None:
            scenario = scenario.replace(constraint_mode=args.constraint_mode)
        # the signals too (e.g. a stiffness factor whose product with k̄ overflows): bad scenario, not a failed run
        scenario.disturbance_sequence()
        scenario.stiffness_sequence()
    except ScenarioError as e:
        _err(str(e))
        return EXIT_USAGE
    out: Path = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        _err(f"cannot create output directory {str(out)!r}: {e.strerror or e}")
        return EXIT_USAGE
    except ValueError as e:  # e.g. an embedded NUL byte in the path
        _err(f"bad output directory {str(out)!r}: {e}")
        return EXIT_USAGE

    names = ("rchc", "rcmhhc") if args.controller == "both" else (args.controller,)
    if args.realtime:
        def loop(controller: Any, scenario: Any, **kw: Any) -> Any:
            return run_realtime(controller, scenario, wait=args.wait or "spin", **kw)
    else:
        loop = run
    results = {}
    for name in names:
        try:
            # Building validates the scenario against the model (e.g. a Ts whose ZOH overflows): a bad
            # scenario (exit 2), not a failed run. No SDP is solved here.
            kw = {}
            if name == "rcmhhc":
                kw["feasible_start"] = args.feasible_start
                if args.deadline_margin is not None:
                    kw["deadline_margin"] = args.deadline_margin
            controller = build_controller(name, scenario, backend=args.backend, **kw)
        except FjmsError as e:
            _err(f"bad scenario for the {name.upper()} controller: {type(e).__name__}: {e}")
            return EXIT_USAGE
        try:
            if name == "rcmhhc" and not args.quiet:
                from tqdm import tqdm

                with tqdm(total=scenario.steps, desc="RCMHHC", unit="step", file=sys.stderr,
                          leave=False, dynamic_ncols=True) as bar:
                    results[name] = loop(controller, scenario, progress=lambda done, total: bar.update(1))
            else:
                results[name] = loop(controller, scenario)
        except KeyboardInterrupt:
            _err(f"interrupted during the {name.upper()} run; nothing was written")
            return EXIT_INTERRUPTED
        except FjmsError as e:
            notes = "; ".join(getattr(e, "__notes__", []))
            _err(f"the {name.upper()} run failed: {type(e).__name__}: {e}" + (f" ({notes})" if notes else ""))
            return EXIT_RUN_FAILED

    summaries = {}
    for name, res in results.items():
        s = res.summary()
        s["controller"] = name
        s["solver"] = str(getattr(res.records[0], "solver", "unknown")) if res.records else None
        s["backend"] = args.backend
        s["solvers_used"] = sorted({str(getattr(r, "solver", "unknown")) for r in res.records})
        q2 = res.zinf[136, 3] if res.scenario.steps > 136 else math.nan
        s["q2_norm_at_136"] = float(q2) if math.isfinite(q2) else None
        summaries[name] = s

    try:
        import pandas as pd

        frame = pd.concat([res.to_frame(n) for n, res in results.items()], ignore_index=True)
        frame["controller"] = frame["controller"].astype(str)
        frame.to_parquet(out / "trajectories.parquet", index=False)

        from ..plots import paper_figures

        paper_figures(results, out)

        doc = {
            **summaries,
            "scenario": scenario.to_dict(),
            "controllers_run": list(results),
            "arguments": {
                "controller": args.controller,
                "constraint_mode": args.constraint_mode,
                "scenario": None if args.scenario is None else str(args.scenario),
                "backend": args.backend,
                "realtime": bool(args.realtime),
                "deadline_margin": args.deadline_margin,
                "feasible_start": bool(args.feasible_start),
                "wait": (args.wait or "spin") if args.realtime else None,
            },
            "versions": _versions(),
            "runtime_s": time.perf_counter() - t0,
        }
        (out / "summary.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    except OSError as e:
        _err(f"cannot write the outputs to {str(out)!r}: {e.strerror or e}")
        return EXIT_RUN_FAILED

    if not args.quiet:
        print(_table(summaries))
        print(f"\nwrote {out / 'summary.json'}, {out / 'trajectories.parquet'}, {out}/fig06.png … fig12.png "
              f"in {time.perf_counter() - t0:.1f} s")
    diverged = [n for n, r in results.items() if r.diverged_at >= 0]
    if diverged:
        _err("; ".join(f"the {n.upper()} closed loop diverged at k={results[n].diverged_at} (non-finite state "
                       f"or gain; outputs up to there were written)" for n in diverged))
        return EXIT_RUN_FAILED
    return EXIT_OK
