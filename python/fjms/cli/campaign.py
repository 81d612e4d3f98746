"""The ``campaign``, ``report`` and ``worst-case`` subcommands of the ``fjms`` console script.

:func:`register` adds them to the subparsers object of :mod:`fjms.cli`.  Each handler takes the parsed
arguments and returns an exit code: 0 done, 2 bad arguments (also: unwritable DIR, unreachable scheduler,
resuming with other arguments), 3 the run failed, 130 interrupted (Ctrl-C; every finished case is on disk).
Imports ``fjms.campaign`` and ``fjms.report`` lazily inside the handlers (``fjms --help`` stays fast); must
not import the ``paper`` subcommand.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Callable

from ..errors import FjmsError, ParameterError, ScenarioError, ShapeError
from ._common import EXIT_INTERRUPTED, EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE

__all__ = ["register", "cmd_campaign", "cmd_report", "cmd_worst_case"]


_CAMPAIGN_DESCRIPTION = """\
Monte Carlo robustness campaign over the stiffness uncertainty delta on the nonlinear closed loop.

Each case starts from the scenario (default: the paper's section 6) with delta ~ [-F, F]^2 and the real
stiffness k = kbar (1 + W delta) constant over the run (F = 1 is the design set, the paper's +60 % is F = 3;
F*W >= 1 is refused), disturbance amplitude (pi/6)*a with a ~ U[0, A], phase ~ U[0, 2 pi) with
--random-phase, and link angles ~ U[-0.01 X, 0.01 X] rad, link rates ~ U[-0.1 X, 0.1 X] rad/s (motor
states equal to the link ones). Case i depends only on (--seed, i).

RCMHHC cases are solved warm (--no-warm-start / --cold: cold) and, without --deadline, to tolerance, so
that a case's row is the same on any worker, in any order and after a resume.

Outputs in DIR: campaign.json (arguments, seed, versions, plan size, backend / warm start / deadline),
store.sqlite (durable per-case rows; rerunning the same command resumes and skips finished cases; other
arguments are refused), runs.parquet (one row per case, written atomically), gain.json (RCHC: the fixed
gain of (51) and its solve record), summary.json (as written by `fjms report DIR`).

Any LFT system (--system FILE.toml, read by fjms.lft.system_from_toml: the matrices of a continuous or a
discrete system as arrays of rows, Ts, bounds.zinf_max): each case is the linear closed loop
fjms.closed_loop.run_lft of that system under --controller for --steps samples (default 100), with delta
drawn in [-F, F]^nd (F <= 1; --delta uniform or vertices) constant over the run or redrawn every
--delta-switch J samples, x(0) ~ U[-X, X]^n (--x0-scale X) and w(k) = a sin(k pi/10 + phase) on every
disturbance channel, a ~ U[0, A] (--disturbance-scale A; 0 for none). --rho-f, --chi1, --chi2 set the
controllers' rho_f (default 10) and RCMHHC's weights (0.1, 1). The rows hold the peaks and violation counts
of every constrained output z_inf,i, ||x(S)||/||x(0)||, lambda and the solved / fallback / retry steps.

Fault injection for tests: FJMS_FAULT_INJECT="kill:3,raise:5,driver-kill:7,driver-int:7" (see
fjms.campaign.faults).
"""


def _nonneg_float(name: str) -> Callable[[str], float]:
    def conv(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {s!r}") from None
        if not math.isfinite(v) or v < 0:
            raise argparse.ArgumentTypeError(f"{name} must be finite and >= 0, got {s}")
        return v

    return conv


def _pos_float(name: str) -> Callable[[str], float]:
    def conv(s: str) -> float:
        v = _nonneg_float(name)(s)
        if v == 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {s}")
        return v

    return conv


def _int_at_least(name: str, lo: int) -> Callable[[str], int]:
    def conv(s: str) -> int:
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {s!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"{name} must be >= {lo}, got {v}")
        return v

    return conv


def register(subparsers: Any) -> None:
    """Add ``campaign``, ``report`` and ``worst-case`` to the ``fjms`` subparsers.

    Each subcommand sets ``func`` (and ``handler``, the name :mod:`fjms.cli` calls) to its handler.
    """
    p = subparsers.add_parser(
        "campaign",
        help="Monte Carlo robustness campaign over delta (local processes or Dask)",
        description=_CAMPAIGN_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="campaign directory (created/resumed)")
    p.add_argument("--n", required=True, type=_int_at_least("--n", 1), metavar="N", help="number of cases, >= 1")
    p.add_argument("--seed", required=True, type=_int_at_least("--seed", 0), metavar="S", help="root seed, >= 0")
    p.add_argument("--controller", choices=("rchc", "rcmhhc"), default="rchc",
                   help="rchc: fixed gain of (51), batched; rcmhhc: moving horizon (59), one SDP per sample")
    p.add_argument("--constraint-mode", choices=("paper", "consistent"), default="paper",
                   help="RCMHHC constraint LMI (54) form (default paper)")
    p.add_argument("--scenario", type=Path, metavar="FILE", default=None, help="TOML scenario file (manipulator)")
    p.add_argument("--system", type=Path, metavar="FILE", default=None,
                   help="TOML file of any LFT system (fjms.lft.system_from_toml): a campaign over it instead of "
                        "the manipulator")
    p.add_argument("--delta-switch", type=_int_at_least("--delta-switch", 0), default=0, metavar="J",
                   help="with --system: redraw delta every J samples (default 0: constant per case)")
    p.add_argument("--rho-f", type=_pos_float("--rho-f"), default=None, metavar="R",
                   help="with --system: rho_f of (51)/(54), > 0 (default 10)")
    p.add_argument("--chi1", type=_nonneg_float("--chi1"), default=None, metavar="C",
                   help="with --system: RCMHHC weight of rho_k (default 0.1)")
    p.add_argument("--chi2", type=_nonneg_float("--chi2"), default=None, metavar="C",
                   help="with --system: RCMHHC weight of lambda_k^2 (default 1)")
    p.add_argument("--steps", type=_int_at_least("--steps", 1), metavar="K", default=None,
                   help="samples per case (default: the scenario's, 150; with --system 100)")
    p.add_argument("--delta", choices=("uniform", "vertices", "grid", "lhs"), default="uniform",
                   help="design of delta over [-F, F]^2 (default uniform)")
    p.add_argument("--delta-scale", type=_nonneg_float("--delta-scale"), default=1.0, metavar="F",
                   help="bound F of |delta_i| (default 1 = design set; F*W < 1 required)")
    p.add_argument("--disturbance-scale", type=_nonneg_float("--disturbance-scale"), default=1.0, metavar="A",
                   help="amplitude factor a ~ U[0, A] (default 1)")
    p.add_argument("--random-phase", action="store_true", help="disturbance phase ~ U[0, 2 pi)")
    p.add_argument("--x0-scale", type=_nonneg_float("--x0-scale"), default=0.0, metavar="X",
                   help="initial-state spread X (default 0: the scenario's x0)")
    p.add_argument("--backend", default="ipm", metavar="NAME",
                   help="RCMHHC per-step SDP backend: ipm (the Rust interior-point solver, default), "
                        "cvxpy (the reference path: cvxpy + Clarabel) or clarabel_direct")
    p.add_argument("--warm-start", action=argparse.BooleanOptionalAction, default=True,
                   help="RCMHHC: start each step's solve from the previous step's point (default); "
                        "--no-warm-start (or --cold) solves every step cold")
    p.add_argument("--cold", dest="warm_start", action="store_false",
                   help="the same as --no-warm-start")
    p.add_argument("--deadline", type=_pos_float("--deadline"), default=None, metavar="S",
                   help="RCMHHC per-step wall-time budget in seconds (> 0): a step that reaches it applies its "
                        "best verified point (truncated) or the fallback; rows then depend on the machine's "
                        "speed. Default: none, every step runs to tolerance and rows are reproducible")
    p.add_argument("--deadline-margin", type=float, default=None, metavar="M",
                   help="with --deadline: how far (relative) RCMHHC's warm solves hold the cones inside their "
                        "boundary so that a step cut short can pass verification, in [0, 1e-3) (default 3e-7; "
                        "0: the problem as formulated)")
    p.add_argument("--no-feasible-start", dest="feasible_start", action="store_false",
                   help="with --deadline: RCMHHC's warm solves start as usual, not primal feasible (default: primal "
                        "feasible, so that a step cut short is a feasible point)")
    p.add_argument("--workers", type=_int_at_least("--workers", 1), default=None, metavar="W",
                   help="local worker processes (default: number of cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler tcp://HOST:PORT (default: local processes)")
    p.add_argument("--connect-timeout", type=_pos_float("--connect-timeout"), default=5.0, metavar="SEC",
                   help="seconds to wait for the Dask scheduler (default 5)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_campaign, handler=cmd_campaign)

    r = subparsers.add_parser(
        "report",
        help="summarise campaign directories (summary.json, figures)",
        description="Write DIR/summary.json for every DIR (violation rate per constraint with a 95 % Wilson "
        "interval, quantiles of the peaks, divergence / solver-failure / fallback rates, wall time) and the "
        "figures campaign_peaks.png and campaign_delta_plane.png (all DIRs side by side) into --out "
        "(default: the first DIR). A table is printed on stdout.",
    )
    r.add_argument("dirs", nargs="+", type=Path, metavar="DIR", help="campaign directories")
    r.add_argument("--out", type=Path, default=None, metavar="FIGDIR", help="directory of the figures")
    r.add_argument("--no-figures", action="store_true", help="only summary.json")
    r.add_argument("--quiet", action="store_true", help="no table on stdout")
    r.set_defaults(func=cmd_report, handler=cmd_report)

    w = subparsers.add_parser(
        "worst-case",
        help="search delta (and disturbance amplitude/phase) for the largest constraint violation",
        description="Evaluate the four vertices of [-F, F]^2 first, then run scipy's bounded Nelder-Mead over "
        "(delta1, delta2, a, phase) within the bounds until --budget closed-loop runs are spent, maximising "
        "max_i max_k |z_inf,i(k)| (1 = constraint bound) on the nonlinear closed loop. Writes worst_case.json "
        "(worst point, all evaluations, the LMI's guaranteed bounds beside what was achieved) and "
        "worst_case.csv (its trajectory) to --out.",
    )
    w.add_argument("--controller", choices=("rchc", "rcmhhc"), required=True)
    w.add_argument("--budget", type=_int_at_least("--budget", 4), default=40, metavar="N",
                   help="closed-loop evaluations, >= 4 (default 40)")
    w.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    w.add_argument("--delta-scale", type=_nonneg_float("--delta-scale"), default=1.0, metavar="F")
    w.add_argument("--disturbance-scale", type=_nonneg_float("--disturbance-scale"), default=1.0, metavar="A",
                   help="upper bound of the amplitude factor a (default 1)")
    w.add_argument("--fixed-phase", action="store_true", help="do not search the disturbance phase")
    w.add_argument("--constraint-mode", choices=("paper", "consistent"), default="paper")
    w.add_argument("--backend", default="ipm", metavar="NAME",
                   help="RCMHHC per-step SDP backend: ipm (default), cvxpy or clarabel_direct")
    w.add_argument("--scenario", type=Path, metavar="FILE", default=None)
    w.add_argument("--steps", type=_int_at_least("--steps", 1), metavar="K", default=None)
    w.add_argument("--quiet", action="store_true")
    w.set_defaults(func=cmd_worst_case, handler=cmd_worst_case)


def _err(cmd: str, msg: str) -> None:
    print(f"fjms {cmd}: error: {msg}", file=sys.stderr)


def _classify(cmd: str, exc: BaseException) -> int:
    if isinstance(exc, (ParameterError, ScenarioError, ShapeError)):
        _err(cmd, str(exc))
        return EXIT_USAGE
    _err(cmd, f"{type(exc).__name__}: {exc}")
    return EXIT_RUN_FAILED


class _Bar:
    """Lazily created tqdm bar driven by progress(done, total) callbacks."""

    def __init__(self, desc: str, unit: str, quiet: bool):
        self.desc, self.unit, self.quiet, self.bar = desc, unit, quiet, None

    def __call__(self, done: int, total: int) -> None:
        if self.quiet:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, desc=self.desc, unit=self.unit, file=sys.stderr,
                            dynamic_ncols=True)
            return
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def cmd_campaign(args: argparse.Namespace) -> int:
    """Handler of ``fjms campaign``."""
    from .. import campaign

    if not args.feasible_start and args.deadline is None:
        _err("campaign", "--no-feasible-start applies only with --deadline (without one every step runs to tolerance)")
        return EXIT_USAGE
    if args.deadline_margin is not None and args.deadline is None:
        _err("campaign", "--deadline-margin applies only with --deadline (without one every step runs to tolerance)")
        return EXIT_USAGE
    bar = _Bar("cases", "case", args.quiet)
    try:
        res = campaign.run(
            args.out, args.n, args.seed,
            controller=args.controller, constraint_mode=args.constraint_mode, scenario=args.scenario,
            steps=args.steps, delta=args.delta, delta_scale=args.delta_scale,
            disturbance_scale=args.disturbance_scale, random_phase=args.random_phase, x0_scale=args.x0_scale,
            backend=args.backend, warm_start=args.warm_start, deadline=args.deadline,
            **({} if args.deadline_margin is None else {"deadline_margin": args.deadline_margin}),
            feasible_start=args.feasible_start,
            workers=args.workers,
            scheduler=args.scheduler, connect_timeout=args.connect_timeout, progress=bar,
            **_lft_arguments(args),
        )
    except KeyboardInterrupt:
        bar.close()
        _err("campaign", f"interrupted; every finished case is stored in {args.out} (rerun the same command to resume)")
        return EXIT_INTERRUPTED
    except (FjmsError, OSError) as exc:
        bar.close()
        return _classify("campaign", exc)
    bar.close()
    try:
        _write_summary(res.out)
    except KeyboardInterrupt:
        _err("campaign", f"interrupted while writing summary.json; every case is stored in {args.out} "
             "(run `fjms report DIR` to write it)")
        return EXIT_INTERRUPTED
    except (FjmsError, OSError) as exc:
        return _classify("campaign", exc)
    if not args.quiet:
        print(
            f"{res.n_total} cases in {res.out} ({res.n_skipped} already done, {res.n_run} run now, "
            f"{res.n_errors} with errors) in {res.wall_time:.1f} s -> {res.runs_path}"
        )
    return EXIT_OK


def _lft_arguments(args: argparse.Namespace) -> dict[str, Any]:
    """The keywords of a campaign over an LFT system, given only when asked for (so that a manipulator
    campaign is called exactly as before, and a stray --rho-f is refused by name)."""
    out: dict[str, Any] = {}
    if getattr(args, "system", None) is not None:
        out["system"] = args.system
    for key in ("delta_switch", "rho_f", "chi1", "chi2"):
        v = getattr(args, key, None)
        if v is not None and not (key == "delta_switch" and v == 0):
            out[key] = v
    return out


def _is_lft(summary: dict[str, Any]) -> bool:
    args = summary.get("arguments")
    return isinstance(args, dict) and args.get("system") is not None


def _write_summary(d: Path) -> dict[str, Any]:
    """``fjms.report.write_summary(d)`` (which reads the constraints of any campaign, the manipulator's or an
    LFT system's, off its columns)."""
    from .. import report

    return report.write_summary(d)


def _pct(r: dict[str, Any]) -> str:
    if r.get("rate") is None:
        return "-"
    lo, hi = r["wilson95"]
    return f"{100 * r['rate']:5.1f} % [{100 * lo:4.1f}, {100 * hi:4.1f}]"


def cmd_report(args: argparse.Namespace) -> int:
    """Handler of ``fjms report``."""
    from .. import report

    try:
        summaries = {str(d): _write_summary(d) for d in args.dirs}
        # the figures draw the manipulator's constraints and delta plane: campaigns over a system are left out
        fig_dirs = [d for d in args.dirs if not _is_lft(summaries[str(d)])]
        files = [] if args.no_figures or not fig_dirs else report.figures(fig_dirs, args.out or fig_dirs[0])
    except KeyboardInterrupt:
        _err("report", "interrupted")
        return EXIT_INTERRUPTED
    except (FjmsError, OSError) as exc:
        return _classify("report", exc)
    if not args.quiet:
        for d, s in summaries.items():
            print(f"{d}: {s['n_evaluated']} cases evaluated, {s['errors']['count']} errors")
            if _is_lft(s):
                print(f"  system: {s['arguments']['system'].get('name') or '(unnamed)'} (no figures: they draw "
                      "the manipulator's constraints)")
            for c, r in s["violation"].items():
                print(f"  violation {c:>3}: {_pct(r)}")
            for k in ("diverged", "solver_failure", "fallback"):
                print(f"  {k:>14}: {_pct(s[k])}")
            wp = s["peaks"].get("worst_peak_norm", {})
            if "q50" in wp:
                print(f"  worst peak |z_inf|: median {wp['q50']:.3f}, q95 {wp['q95']:.3f}, max {wp['max']:.3f}")
        for f in files:
            print(f"  figure: {f}")
    return EXIT_OK


def cmd_worst_case(args: argparse.Namespace) -> int:
    """Handler of ``fjms worst-case``."""
    from .. import campaign

    bar = _Bar("evaluations", "run", args.quiet)
    try:
        res = campaign.worst_case(
            args.controller, budget=args.budget, delta_scale=args.delta_scale,
            amplitude_bounds=(0.0, args.disturbance_scale), search_phase=not args.fixed_phase,
            constraint_mode=args.constraint_mode, scenario=args.scenario, steps=args.steps, out=args.out,
            backend=args.backend,
            progress=bar,
        )
    except KeyboardInterrupt:
        bar.close()
        _err("worst-case", "interrupted")
        return EXIT_INTERRUPTED
    except (FjmsError, OSError) as exc:
        bar.close()
        return _classify("worst-case", exc)
    bar.close()
    if not args.quiet:
        g = res.guarantee
        print(f"worst case ({args.controller}, {len(res.evaluations)} evaluations): delta = "
              f"({res.delta[0]:+.4f}, {res.delta[1]:+.4f}), a = {res.amplitude_scale:.4f}, phase = {res.phase:.4f} rad")
        print(f"  worst peak max|z_inf| = {res.worst_peak_norm:.4f}   (LMI constraint bound: "
              f"{g['constraint_bound']:.1f}; delta inside design set: {g['delta_inside_design_set']})")
        print(f"  H-inf bound lambda = {g['lmi_lambda_max']:.4g}, achieved ||z2||/||w|| = "
              f"{g['achieved_l2_gain_w_to_z2']:.4g}, max x'Hx/rho = {g['ellipsoid_max']:.4g} "
              f"(guarantee premise x'Hx <= rho {'holds' if g['ellipsoid_premise_holds'] else 'violated'})")
        print(json.dumps({"files": [str(f) for f in res.files]}))
    return EXIT_OK
