"""The staged solve: :func:`solve_rchc` (eq. 51), :func:`solve_rcmhhc` (eq. 59), :class:`LMISolution`.

Owns the driver that sets the DPP parameters in the solve coordinates, calls a backend of
:data:`fjms.lmi.BACKENDS` (the only broad ``except`` around solver code), back-transforms,
verifies (:func:`fjms.lmi.verify`) and re-conditions from the answer's N. Top of the package:
every other module of :mod:`fjms.lmi` may be imported here, and none of them imports this one.
"""

from __future__ import annotations

import functools
import inspect
import math
import time
from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from .._validate import flag
from ..errors import FjmsError, ParameterError, SolverError
from .backends.base import RawSolution
from .backends.registry import BACKENDS, DEFAULT_BACKEND, _check_backend
from .checks import (CONSTRAINT_MODES, FORMS, SOLVERS, _check_choice, _check_x_magnitude, _int_at_least, _nonneg,
                     _dmodel_arrays, check_rho_f, check_solver_opts, check_state, check_weights, dims_of,
                     model_matrices)
from .coordinates import Coordinates, _back_transform, seed_coordinates, transform_matrices
from .formulation import HinfSDP, get_sdp
from .verification import Verification, verify
from .warm import WarmState


@dataclass(frozen=True, eq=False)
class LMISolution:
    """A solved (or failed) instance of (51) or (59), physical coordinates.

    Attributes
    ----------
    status : str
        ``"optimal"`` (solver optimal AND verification passed), ``"almost_optimal"`` (the Rust
        solver's reduced-accuracy answer, verification passed), ``"truncated"`` (the last iterate at
        a :class:`WarmState` time limit, verification passed), ``"infeasible"`` (certificate),
        ``"unverified"`` (a point came back, verification failed) or ``"unknown"``.
    raw_status : str
        The solver's own status word (cvxpy status or "solver_error").
    solver : str
        The solver that answered the last stage: ``"ipm"``, ``"clarabel"`` or ``"cvxopt"``.
    K : ndarray (m, n) or None
        ``R N⁻¹``; None unless a point came back.
    N, R : ndarray (n, n), (m, n) or None
    lam2, lam : float
        λ² and λ (nan if none).
    rho : float
        RCMHHC ρ_k (nan for RCHC).
    tc, vc : ndarray or None
        Multipliers T_c (nd,), V_c (ni, nd) [paper form].
    objective : float
    iterations : int
        Interior-point iterations summed over all stages (-1: the solver reported none).
    solve_time : float
        Wall time [s] of all stages including cvxpy canonicalisation.
    coordinates : Coordinates
        Coordinates of the final stage.
    stages : int
        Number of solves performed.
    verification : Verification or None
    message : str
    warm : bool
        The final stage's answer came from a warm-started solve.
    gap : float
        Relative duality gap (pobj − dobj)/max(1, |pobj|) the solver reported for the final stage
        (NaN where unknown).
    """

    status: str
    raw_status: str
    solver: str
    K: np.ndarray | None
    N: np.ndarray | None
    R: np.ndarray | None
    lam2: float
    lam: float
    rho: float
    tc: np.ndarray | None
    vc: np.ndarray | None
    objective: float
    iterations: int
    solve_time: float
    coordinates: Coordinates
    stages: int
    verification: Verification | None
    message: str = ""
    warm: bool = False
    gap: float = float("nan")

    @property
    def accepted(self) -> bool:
        """True iff the solver's status is acceptable and every verification check passed.

        Acceptable: ``"optimal"``, ``"almost_optimal"`` or ``"truncated"`` (stopped at the time
        limit). An accepted point may be applied.
        """
        return (self.status in ACCEPTABLE_STATUSES and self.verification is not None
                and self.verification.passed)

    @property
    def truncated(self) -> bool:
        """An accepted answer that is the last iterate at the time limit, not an optimum."""
        return self.status == "truncated"


#: Statuses of a point that may be applied once it passes :func:`verify`: an optimum, a
#: reduced-accuracy optimum of the Rust solver (``almost_optimal``, recorded as such) and the last
#: iterate at a deadline (``truncated``).
ACCEPTABLE_STATUSES = ("optimal", "almost_optimal", "truncated")

#: raw_status of a backend call that raised (recorded as "unknown", see :func:`_call_backend`).
EXCEPTION_STATUS = "exception"


@functools.lru_cache(maxsize=32)
def _takes_warm(fn: Any) -> bool:
    """A backend warm-starts iff its ``solve`` takes a ``warm`` keyword (contract of :mod:`.backends.base`)."""
    try:
        return "warm" in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def _call_backend(backend: str, sdp: HinfSDP, solver: str, solver_opts: Mapping[str, Any] | None,
                  warm: WarmState | None = None) -> RawSolution:
    """Run one backend solve; a crash of the backend or the solver is "unknown", never a solution.

    This is the only broad ``except`` around solver code: it covers just the backend call (cvxpy,
    Clarabel, CVXOPT or a registered fast path), records the exception type and message, and lets
    errors of our own formulation/verification code (outside this call) propagate. A Rust panic in
    a solver (pyo3 ``PanicException``, a BaseException) is treated the same way; KeyboardInterrupt
    and SystemExit propagate.
    """
    t0 = time.perf_counter()
    fn = BACKENDS[backend]
    try:
        raw = fn(sdp, solver, solver_opts, warm=warm) if warm is not None and _takes_warm(fn) else \
            fn(sdp, solver, solver_opts)
    except FjmsError:
        raise
    except Exception as exc:
        msg = f"{type(exc).__name__}: {exc}"
    except BaseException as exc:
        if type(exc).__name__ != "PanicException":
            raise
        msg = f"{type(exc).__name__}: {exc}"
    else:
        if not isinstance(raw, RawSolution):
            raise SolverError(f"backend {backend!r} returned {type(raw).__name__}, not a RawSolution")
        return raw
    return RawSolution("unknown", EXCEPTION_STATUS, solver, None, -1, time.perf_counter() - t0, msg)


#: Floors of the scale of ρ in the per-step problem (:func:`rho_scale`): an absolute one (a state of 1e-50, far
#: from underflow), and one relative to
#: the bound of ρ (the scaled bound stays below 1/RHO_SCALE_BOUND_FLOOR = 1e6 of ρ's scale).
RHO_SCALE_MIN = 1e-100
RHO_SCALE_BOUND_FLOOR = 1e-6


def _rho_bound(d: Mapping[str, Any]) -> float:
    """The tightest bound of ρ in the data: min(ρ_f(1+σ) of (60), c_k of (56)); inf without either."""
    rb = d.get("rho_bound")
    ck = d.get("ck")
    return min(math.inf if rb is None else float(rb), math.inf if ck is None else float(ck))


def rho_scale(x_solve: np.ndarray, bound: float = math.inf) -> float:
    """The scale s of ρ_k in the per-step problem at x(k) (x_solve: x in the solve coordinates).

    (55) asks xᵀN⁻¹x <= ρ_k, so ρ_k is of the order of ‖x̃‖² (x̃ = L⁻¹x, in coordinates where N is near
    the identity). As the state goes to 0 the (55) block [[ρ, xᵀ], [x, N]], (56) ρ <= c_k and (60) hold
    numbers far below the problem's other data (the 1s of (53), z²_max of (54)), and the solver's
    feasibility tolerance, relative to the largest data, no longer resolves them: on Kothare's example 1
    answers failed :func:`fjms.lmi.verify` on (56) by 1e-5 relative once ‖x‖ < 0.03. The problem is
    solved in ρ̂ = ρ/s instead (:func:`_scale_rho_data`), the same problem exactly, with
    s = min(1, max(‖x̃‖², RHO_SCALE_BOUND_FLOOR·bound, RHO_SCALE_MIN)); ``bound`` is ρ's tightest bound
    (:func:`_rho_bound`), so the scaled bound stays moderate. s = 1, the problem as written, wherever
    ‖x̃‖ >= 1 and at x = 0.
    """
    with np.errstate(over="ignore"):
        v = float(np.dot(x_solve, x_solve))
    if not np.isfinite(v) or v >= 1.0 or v == 0.0:
        return 1.0
    floor = RHO_SCALE_BOUND_FLOOR * bound if np.isfinite(bound) else 0.0
    return min(1.0, max(v, floor, RHO_SCALE_MIN))


def _scale_rho_data(d: dict[str, Any], s: float) -> None:
    """The data of (59) for ρ̂ = ρ/s, in place: (55) by the congruence diag(1/√s, I) (x → x/√s), (56)
    c_k → c_k/s, (60) ρ_f(1+σ) → min(ρ_f(1+σ), c_k)/s (the same set: (56) is there too), the objective
    χ1ρ + χ2λ² → (χ1 s)ρ̂ + χ2λ². (54) has no ρ_k."""
    d["x"] = d["x"] / np.sqrt(s)
    if d.get("rho_bound") is not None:
        d["rho_bound"] = _rho_bound(d) / s
    if d.get("ck") is not None:
        d["ck"] = float(d["ck"]) / s
    d["chi1"] = float(d.get("chi1", 0.1)) * s


#: A deadline-truncated answer of (59) gets ρ_k = xᵀN⁻¹x·(1 + this) (:func:`_least_rho`): (55) held this far
#: (relative, in ρ) inside its boundary, far above the rounding of the check (1e-16) and far below its tolerance.
LEAST_RHO_REL = 1e-9


def _least_rho(vals: dict[str, Any], data: Mapping[str, Any], *, form: str,
               with_56: bool) -> tuple[dict[str, Any], str | None]:
    """A deadline-truncated answer of (59) with ρ_k at the least value (55) allows for its N: xᵀN⁻¹x.

    ρ_k enters only (55) ``[[ρ, xᵀ], [x, N]] ⪰ 0`` (ρ >= xᵀN⁻¹x), (56) in the reduced form (ρ <= c_k),
    (60) (ρ <= ρ_f(1+σ)) and the objective χ1ρ + χ2λ² (χ1 >= 0). For the same N, R, λ², T_c, V_c,
    ρ = xᵀN⁻¹x·(1 + :data:`LEAST_RHO_REL`) therefore satisfies every constraint that the iterate's ρ
    satisfies, and its objective is no larger (up to that factor), wherever it is within (56) and (60)
    (at their bound where xᵀN⁻¹x·(1 + LEAST_RHO_REL) is beyond it). An iterate cut short by the deadline
    often has ρ off by a little (above: a larger objective; below: (55) not met; or, at x(k) = 0 with
    c_k = 0, where (55) and (56) force ρ = 0 and the problem has no interior, ρ > 0 fails (56)), so the
    answer verified is this one. The record's gap stays the iterate's (pobj − dobj), an upper bound for
    the answer applied. ``vals``: back-transformed values (physical coordinates);
    ``data``: the step's data as given to :func:`solve_rcmhhc`. Returns the values (a new dict if ρ
    changed) and a note for the record, or the same values and None where N is not positive
    definite, xᵀN⁻¹x is beyond the bounds or ρ is already that value."""
    N = np.asarray(vals["N"], dtype=float)
    x = np.asarray(data["x"], dtype=float)
    try:
        y = np.linalg.solve(np.linalg.cholesky(0.5 * (N + N.T)), x)
    except np.linalg.LinAlgError:
        return vals, None
    with np.errstate(over="ignore"):
        xNx = float(y @ y)
    bound = math.inf if data.get("rho_bound") is None else float(data["rho_bound"])
    if form == "reduced" and with_56 and data.get("ck") is not None:
        bound = min(bound, float(data["ck"]))
    rho = float(vals["rho"])
    if not (math.isfinite(xNx) and xNx <= bound):
        return vals, None
    new = min(xNx * (1.0 + LEAST_RHO_REL), bound)
    if new == rho:
        return vals, None
    out = dict(vals)
    out["rho"] = np.array(new)
    return out, f"rho set to {new:.6g}, the least (55) allows (x'N^-1 x = {xNx:.6g}, the iterate's {rho:.6g})"


def _all_finite(values: Any) -> bool:
    """Every entry of every value (arrays or numbers) is finite."""
    for v in values:
        a = v if type(v) is np.ndarray and v.dtype == np.float64 else np.asarray(v, dtype=float)
        if not np.isfinite(a).all():
            return False
    return True


def _one_stage(
    dmodel: Any,
    M: Mapping[str, np.ndarray],
    coords: Coordinates,
    *,
    kind: str,
    form: str,
    with_56: bool,
    data: Mapping[str, Any],
    solver: str,
    backend: str,
    solver_opts: Mapping[str, Any] | None,
    rho_f: float | None,
    warm: WarmState | None = None,
) -> tuple[RawSolution, dict[str, Any] | None, Verification | None]:
    d_sizes = dims_of(M)
    sdp = get_sdp(kind, form, with_56, d_sizes)
    Mt = transform_matrices(M, coords)
    d = dict(data)
    scale = 1.0
    if kind == "rcmhhc":
        with np.errstate(all="ignore"):
            d["x"] = np.linalg.solve(coords.L, np.asarray(data["x"], dtype=float))
        if not np.all(np.isfinite(d["x"])):
            return (RawSolution("unknown", "not_solved", solver, None, -1, 0.0,
                                "x is not representable in the solve coordinates (overflow)"), None, None)
        scale = rho_scale(d["x"], _rho_bound(d))
        if scale != 1.0:
            _scale_rho_data(d, scale)
    sdp.set_data(
        Mt,
        inv_rho54=d["inv_rho54"],
        x=d.get("x"),
        rho_bound=d.get("rho_bound"),
        ck=d.get("ck"),
        chi1=d.get("chi1", 0.1),
        chi2=d.get("chi2", 1.0),
    )
    if warm is not None:
        warm.stage_coords = coords
    raw = _call_backend(backend, sdp, solver, solver_opts, warm)
    if raw.values is None:
        return raw, None, None
    if not _all_finite(raw.values.values()):
        # a point with NaN/inf is no point: never verified, never used to build coordinates
        raw = RawSolution("unknown", raw.raw_status, raw.solver, None, raw.iterations, raw.solve_time,
                          (raw.message + "; " if raw.message else "") + "solver returned non-finite values",
                          warm=raw.warm)
        return raw, None, None
    values = raw.values
    if scale != 1.0:
        values = dict(values)
        values["rho"] = scale * np.asarray(values["rho"], dtype=float)
    vals = _back_transform(values, coords)
    try:
        vals["K"] = np.linalg.solve(vals["N"], vals["R"].T).T
    except np.linalg.LinAlgError:
        vals["K"] = np.full((d_sizes.m, d_sizes.n), np.nan)
    if kind == "rcmhhc" and raw.status == "truncated":
        vals, note = _least_rho(vals, data, form=form, with_56=with_56)
        if note is not None:
            raw = replace(raw, message="; ".join(p for p in (raw.message, note) if p))
    ver = verify(dmodel, vals, kind=kind, form=form, with_56=with_56, data=data, rho_f=rho_f)
    if warm is not None and raw.status == "truncated":
        if ver.passed:
            warm.keep_pending()  # a verified cut-short iterate is the next blend's point (WarmState.pending)
        else:
            warm.pending = None
    return raw, vals, ver


def _solve(
    dmodel: Any,
    *,
    kind: str,
    form: str,
    with_56: bool,
    data: Mapping[str, Any],
    solver: str,
    backend: str,
    solver_opts: Mapping[str, Any] | None,
    coords: Coordinates | None,
    max_stages: int,
    rho_f: float | None,
    retry_seeds: bool = False,
    max_total: int = 8,
    warm: WarmState | None = None,
    M: Mapping[str, np.ndarray] | None = None,
) -> LMISolution:
    """Solve with re-conditioning: each stage's N (if any) seeds the next stage's coordinates.

    Starting points: the given ``coords`` and (if none, or ``retry_seeds``) the
    :func:`seed_coordinates`; from each start up to ``max_stages`` stages. Stops at the first
    verified optimal answer, at an infeasibility certificate, at the time limit of ``warm``
    (``"truncated"``: no time for another stage), or after ``max_total`` solves. ``M``: the
    model's matrices as :func:`model_matrices` gives them, when the caller has them already.
    """
    _check_choice("solver", solver, SOLVERS)
    _check_backend(backend)
    max_stages = _int_at_least("max_stages", max_stages, 1, 100)  # >= 1: at least one solve happens
    if coords is not None and not isinstance(coords, Coordinates):
        raise ParameterError(f"coords must be None or a fjms.lmi.Coordinates, got {type(coords).__name__}")
    retry_seeds = flag("retry_seeds", retry_seeds)
    solver_opts = check_solver_opts(solver_opts)
    if M is None:
        M = model_matrices(dmodel)
    if coords is not None:
        coords.check_fits(dims_of(M))
    starts = [coords] if coords is not None else []
    if coords is None or retry_seeds:
        starts += seed_coordinates(dmodel)
    total_it, total_t, it_known = 0, 0.0, False
    raw = vals = ver = None
    stages = 0
    c = starts[0]
    # under a time limit it bounds all stages together: a later stage gets what the earlier ones left (given the
    # whole limit again, the second stage of a paced step ran 5 ms past its deadline)
    limit = None if warm is None else warm.time_limit
    t_begin = time.perf_counter()
    out_of_time = False
    for c0 in starts:
        c = c0
        for stage in range(max_stages):
            if limit is not None and stages > 0:
                left = limit - (time.perf_counter() - t_begin)
                if left <= 0.0:
                    out_of_time = True
                    break
                warm.time_limit = left
            stages += 1
            raw, vals, ver = _one_stage(
                dmodel, M, c, kind=kind, form=form, with_56=with_56, data=data, solver=solver,
                backend=backend, solver_opts=solver_opts, rho_f=rho_f, warm=warm,
            )
            if raw.iterations >= 0:
                total_it += raw.iterations
                it_known = True
            total_t += raw.solve_time
            if raw.raw_status == EXCEPTION_STATUS:
                break  # a crash is not a conditioning problem: other coordinates would not help
            if raw.status in ("infeasible", "truncated") or vals is None:
                break
            if raw.status in ("optimal", "almost_optimal") and ver is not None and ver.passed:
                break
            try:
                c = Coordinates.from_N(vals["N"], M, source=f"{c0.source}+stage{stage + 1}")
            except (SolverError, np.linalg.LinAlgError):
                break
        if raw.status in ("infeasible", "truncated") or (
                raw.status in ("optimal", "almost_optimal") and ver is not None and ver.passed):
            break
        if raw.raw_status == EXCEPTION_STATUS or stages >= max_total or out_of_time:
            break
    if warm is not None:
        warm.time_limit = limit
    if raw is None:  # cannot happen: starts is never empty and max_stages >= 1
        raise SolverError("internal: no solve was attempted")
    if raw.status == "infeasible":
        status = "infeasible"
    elif raw.status in ACCEPTABLE_STATUSES and ver is not None:
        status = raw.status if ver.passed else "unverified"
    else:
        status = "unknown"
    nan = float("nan")
    if not it_known:
        total_it = -1
    if vals is None:
        return LMISolution(status, raw.raw_status, raw.solver, None, None, None, nan, nan, nan, None, None, nan,
                           total_it, total_t, c, stages, None, raw.message, warm=raw.warm)
    lam2 = float(vals["lam2"])
    rho = float(vals["rho"]) if "rho" in vals else nan
    if kind == "rcmhhc":
        obj = float(data.get("chi1", 0.1)) * rho + float(data.get("chi2", 1.0)) * lam2
    else:
        obj = lam2
    return LMISolution(
        status=status,
        raw_status=raw.raw_status,
        solver=raw.solver,
        K=vals["K"],
        N=vals["N"],
        R=vals["R"],
        lam2=lam2,
        lam=float(np.sqrt(max(lam2, 0.0))),
        rho=rho,
        tc=vals["tc"],
        vc=vals.get("vc"),
        objective=obj,
        iterations=total_it,
        solve_time=total_t,
        coordinates=c,
        stages=stages,
        verification=ver,
        message=raw.message if ver is None or ver.passed else "; ".join(ver.reasons),
        warm=raw.warm,
        gap=raw.gap,
    )


def _check_warm(warm: Any) -> WarmState | None:
    if warm is not None and not isinstance(warm, WarmState):
        raise ParameterError(f"warm must be None or a fjms.lmi.WarmState, got {type(warm).__name__}")
    return warm


def solve_rchc(
    dmodel: Any,
    rho_f: float = 10.0,
    *,
    form: str = "reduced",
    solver: str = "clarabel",
    backend: str = DEFAULT_BACKEND,
    solver_opts: Mapping[str, Any] | None = None,
    coords: Coordinates | None = None,
    max_stages: int = 4,
    retry_seeds: bool = False,
) -> LMISolution:
    """Solve RCHC, eq. (51): min λ² s.t. (42) and (50) for a given ρ_f (T_b = V_b = 0).

    Parameters
    ----------
    dmodel : discrete LFT system
        Any object with the twelve matrices Ad (n, n), Bud (n, m), Bwd (n, nw), E1d (n, nd),
        F1d (nd, n), F2d (nd, m), C2d (nz, n), D2d (nz, m), D2wd (nz, nw), E2d (nz, nd),
        Cinfd (ni, n), Dinfd (ni, m), ``Ts`` and ``continuous`` (None, or a continuous model: then
        ``exact_discrete(delta)`` gives the exact ZOH the verification checks on a δ grid), e.g.
        :class:`fjms.model.DiscreteLFTModel` or :class:`fjms.lft.DiscreteLFTSystem`.
    rho_f : float
        Ellipsoid level ρ_f > 0 of Ω(H, ρ_f).
    form : {"reduced", "paper"}
    solver : {"clarabel", "cvxopt"}
    backend : str
        Key of :data:`BACKENDS`.
    solver_opts : mapping, optional
        Passed to the solver (Clarabel: max_threads=1 by default; CVXOPT: kktsolver="robust").
    coords : Coordinates, optional
        Starting coordinates (default :func:`initial_coordinates`), of the system's sizes
        (L (n, n), s (nd,); ParameterError otherwise).
    max_stages : int
        Re-conditioning stages per start (each seeds the next with its N).
    retry_seeds : bool
        Also try the :func:`seed_coordinates` after ``coords`` fails.

    Returns
    -------
    LMISolution
        ``accepted`` only if the solver said optimal and :func:`verify` passed.
    """
    rho_f = check_rho_f(rho_f)
    _check_choice("form", form, FORMS)
    M, _ = _dmodel_arrays(dmodel)  # the model checked once per call (also for _solve)
    data = {"inv_rho54": 1.0 / rho_f}
    return _solve(dmodel, kind="rchc", form=form, with_56=False, data=data, solver=solver, backend=backend,
                  solver_opts=solver_opts, coords=coords, max_stages=max_stages, rho_f=rho_f,
                  retry_seeds=retry_seeds, M=M)


def solve_rcmhhc(
    dmodel: Any,
    x: np.ndarray,
    *,
    rho_f: float = 10.0,
    sigma: float = 0.0,
    ck: float | None = None,
    chi1: float = 0.1,
    chi2: float = 1.0,
    constraint_mode: str = "paper",
    form: str = "reduced",
    solver: str = "clarabel",
    backend: str = DEFAULT_BACKEND,
    solver_opts: Mapping[str, Any] | None = None,
    coords: Coordinates | None = None,
    max_stages: int = 3,
    retry_seeds: bool = False,
    warm: WarmState | None = None,
) -> LMISolution:
    """Solve one RCMHHC step, eq. (59): min χ1 ρ + χ2 λ² s.t. (53)-(56), (60).

    Parameters
    ----------
    dmodel : discrete LFT system
        The system, as for :func:`solve_rchc`.
    x : ndarray (n,)
        Measured state x(k).
    rho_f, sigma : float
        (60): ρ_k <= ρ_f (1 + σ); σ >= 0.
    ck : float or None
        ``x(k)ᵀH_{k-1}x(k) + h0 - h_{k-1}`` of (56); None at k = 0 (no (56)).
    chi1, chi2 : float
        Objective weights.
    constraint_mode : {"paper", "consistent"}
        (54) with 1/ρ_f, or with 1/(ρ_f(1+σ)).
    form : {"reduced", "paper"}
        The LMI form, as for :func:`solve_rchc`.
    solver : {"clarabel", "cvxopt"}
        The solver, as for :func:`solve_rchc`.
    backend : str
        Key of :data:`BACKENDS`.
    solver_opts : mapping, optional
        Passed to the solver, as for :func:`solve_rchc`.
    coords : Coordinates, optional
        Starting coordinates, as for :func:`solve_rchc`.
    max_stages : int
        Re-conditioning stages per start (each seeds the next with its N).
    retry_seeds : bool
        Also try the :func:`seed_coordinates` after ``coords`` fails.
    warm : WarmState, optional
        The run's warm-start memory and time budget (issue 10), handed to a backend whose
        ``solve`` takes ``warm`` (``"ipm"``); other backends solve cold (``LMISolution.warm`` False).

    Returns
    -------
    LMISolution
        ``accepted`` only if the solver's status is acceptable and :func:`verify` passed.
    """
    rho_f = check_rho_f(rho_f)
    _check_choice("form", form, FORMS)
    _check_choice("constraint_mode", constraint_mode, CONSTRAINT_MODES)
    M, sizes = _dmodel_arrays(dmodel)  # the model checked once per step (also for _solve)
    x = _check_x_magnitude(check_state(x, n=sizes.n))
    sigma = _nonneg("sigma", sigma)
    chi1, chi2 = check_weights(chi1, chi2)
    if ck is not None:
        ck = _nonneg("ck", ck)
    rho_bound = rho_f * (1.0 + sigma)
    if not np.isfinite(rho_bound):
        raise ParameterError(f"sigma must keep rho_f(1 + sigma) finite, got sigma={sigma!r}")
    data: dict[str, Any] = {
        "x": x,
        "rho_bound": rho_bound,
        "inv_rho54": 1.0 / (rho_f if constraint_mode == "paper" else rho_bound),
        "chi1": chi1,
        "chi2": chi2,
    }
    with_56 = ck is not None
    if with_56:
        data["ck"] = float(ck)
    return _solve(dmodel, kind="rcmhhc", form=form, with_56=with_56, data=data, solver=solver, backend=backend,
                  solver_opts=solver_opts, coords=coords, max_stages=max_stages, rho_f=rho_f,
                  retry_seeds=retry_seeds, warm=_check_warm(warm), M=M)
