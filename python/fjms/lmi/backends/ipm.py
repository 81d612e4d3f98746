"""Backend ``"ipm"``: the Rust interior-point solver (:mod:`fjms.conic`) on the conic data of
:mod:`fjms.lmi.conic_form` (issue 9).

Owns the solver settings of this path (:data:`IPM_SETTINGS`) and the :class:`fjms.conic.ConicSolver`
work space kept in :attr:`fjms.lmi.CompiledSDP.workspace` (one per compiled problem: the pattern of
``A`` never changes). Must not import the registry, the verification or the staged solve; it
reaches the reference backend only for CVXOPT requests (:func:`fjms.lmi.backends.cvxpy.solve`).

The data are the numbers cvxpy would hand to Clarabel (the formulation stays single-sourced in
:mod:`fjms.lmi.formulation`); an optimal answer is mapped back through cvxpy's own inversion chain
onto the HinfSDP's variables and returned as a :class:`fjms.lmi.RawSolution` that the staged solve
then verifies (:func:`fjms.lmi.verify`) exactly as on the reference path.

Statuses: ``optimal`` → ``"optimal"`` and ``almost_optimal`` (the solver's reduced-accuracy exit)
→ ``"almost_optimal"`` (values set, still to be verified exactly like an optimum; a verified one
is applied and recorded as such, never retried); ``primal_infeasible`` and
``almost_primal_infeasible`` → ``"infeasible"`` only if the returned ``z`` passes the independent
check of :func:`fjms.lmi.certificate.check_infeasibility_certificate` (Rust, no code shared with the
solver; numpy the reference) (the controller then
raises σ with no retry), else ``"unknown"``; every other status (``max_iterations``,
``max_time`` without a deadline, ``numerical_error``, ``dual_infeasible``, a cone the solver does
not handle) → ``"unknown"``, which the controller retries with its ``retry_solver``.

Under a deadline, a warm-started solve is given ``b`` with its cone constraints held
``warm.margin`` inside their boundary (:func:`_tightened`; the controller's ``deadline_margin``),
so that an iterate cut short can pass the verification of the problem as formulated; the record's
message says so. Certificates are checked, and answers verified, on the untightened data. Where the
controller asks for it (``warm.interior``, RCMHHC's ``feasible_start``), such a solve also starts primal
feasible, inside the cones (:mod:`fjms.lmi.backends.feasible_start`), from the kept point blended with an
interior point of the constraints that do not change with x(k) (found once per set of A's values in the
controller's untimed warm-up), so that every iterate, and the one cut short, is a feasible point.

``solver="clarabel"`` (the controllers' default primary request) selects the interior-point
solver, recorded as ``"ipm"``; ``solver="cvxopt"`` goes to the reference backend unchanged.
"""

from __future__ import annotations

import functools
import math
import time
from types import SimpleNamespace
from typing import Any, Mapping

import numpy as np

from ... import conic
from ...errors import ParameterError
from ..certificate import certificate_gram, check_infeasibility_certificate, check_projected_certificate
from ..conic_form import CompiledSDP, ConicData, compiled
from ..formulation import HinfSDP
from ..warm import WarmState
from . import cvxpy as _reference
from . import feasible_start as _feasible
from .base import RawSolution, raw_outcome

__all__ = ["NAME", "IPM_SETTINGS", "IPM_STEP_SETTINGS", "solve"]

#: Key of this backend in :data:`fjms.lmi.BACKENDS`.
NAME = "ipm"

#: Settings of this path (user ``solver_opts`` override them key by key; unknown keys, including
#: Clarabel-only ones, raise ParameterError). Tighter than the solver's defaults (1e-8): on the
#: per-step problems the objective moves by up to 7e-6 (relative) within normalised residuals of
#: 1e-8; at ``tol_feas = 1e-10, tol_gap_rel = 1e-9`` it was within 2.1e-7 of Clarabel at 1e-10 on
#: all 100 solvable problems of the first 100 paper-scenario steps, at one more iteration (median
#: 23). ``tol_gap_abs = 1e-11`` matters only for small objectives: RCHC's λ² = 0.0105 on the
#: motor-torque channel was 2.9e-6 above Clarabel's at 1e-8, 3e-8 at 1e-11 (two more iterations).
#: The per-step problems (59) use the solver's defaults (:data:`IPM_STEP_SETTINGS`).
#: Reproduce: tests/test_ipm_backend.py, benches/sdp_bench.py, benches/warm_bench.py.
IPM_SETTINGS: dict[str, Any] = {"tol_feas": 1e-10, "tol_gap_rel": 1e-9, "tol_gap_abs": 1e-11}

#: Settings of the per-step problems (59) of RCMHHC: the solver's defaults (1e-8; issue 15). The
#: tighter 1e-10 of issue 10 only served to make warm and cold closed loops agree in K, which is
#: not unique where the objective is flat; warm and cold answers are now compared on what is
#: unique, the objective on the same data (tests/test_warm.py). Reduced-accuracy answers
#: (``almost_optimal``) are verified like optimal ones and recorded as such.
IPM_STEP_SETTINGS: dict[str, Any] = {}


def _settings(solver_opts: Mapping[str, Any] | None, kind: str = "rchc") -> dict[str, Any]:
    """:data:`IPM_SETTINGS` (:data:`IPM_STEP_SETTINGS` for ``kind="rcmhhc"``) overridden by
    ``solver_opts``, checked now (names, types, ranges): bad settings, Clarabel-only keys among
    them, are the caller's ParameterError, not "unknown"."""
    opts = {**(IPM_STEP_SETTINGS if kind == "rcmhhc" else IPM_SETTINGS), **(solver_opts or {})}
    conic.check_settings(opts, name="solver_opts")
    return opts


def _workspace(comp: CompiledSDP, cd: ConicData, cones: list) -> conic.ConicSolver:
    """The kept solver of ``comp`` if ``cd.A`` has its pattern (it always has: cvxpy's map is built
    with a fixed pattern), else a new one. The pattern arrays last compared equal are kept too: the
    very same read-only arrays (the fast map's, at every call) are not compared again."""
    ws = comp.workspace.get(NAME)
    seen = comp.workspace.get(NAME + ":pattern")
    if ws is not None and seen is not None and seen[0] is cd.A_indptr and seen[1] is cd.A_indices \
            and not (cd.A_indptr.flags.writeable or cd.A_indices.flags.writeable) and ws.cones == cones:
        return ws
    if ws is None or ws.cones != cones or not (
        np.array_equal(ws.indptr, cd.A_indptr) and np.array_equal(ws.indices, cd.A_indices)
    ):
        ws = conic.ConicSolver(cd.A, cones)
        comp.workspace[NAME] = ws
    comp.workspace[NAME + ":pattern"] = (cd.A_indptr, cd.A_indices)
    return ws


def _cones(comp: CompiledSDP, given: list) -> list[tuple[str, int]]:
    """:func:`fjms.conic.normalize_cones` of ``given`` (the compiled problem's cone list), kept while
    the same list holds the same cone objects."""
    kept = comp.workspace.get(NAME + ":cones")
    if kept is not None and kept[0] is given and len(kept[1]) == len(given) and all(
            a is b for a, b in zip(kept[1], given)):
        return list(kept[2])
    out = conic.normalize_cones(given)
    comp.workspace[NAME + ":cones"] = (given, tuple(given), tuple(out))
    return out


def _gram(comp: CompiledSDP, A: Any) -> Any:
    """:func:`fjms.lmi.certificate.certificate_gram` of ``A`` (the factor the projection of a kept certificate
    needs), kept while ``A`` is the same matrix with read-only values (:meth:`fjms.lmi.CompiledSDP.conic_data`
    hands out one matrix per set of A's values)."""
    kept = comp.workspace.get(NAME + ":gram")
    if kept is not None and kept[0] is A and not A.data.flags.writeable:
        return kept[1]
    g = certificate_gram(A)
    comp.workspace[NAME + ":gram"] = (A, g)
    return g


@functools.lru_cache(maxsize=64)
def _cone_layout(cones: tuple[tuple[str, int], ...]) -> tuple[np.ndarray, ...]:
    """For :func:`_tightened`: the first row of every cone block, the rows of the non-negative blocks,
    the diagonal rows of the PSD blocks (svec: column-wise upper triangle, as the solver and Clarabel
    order it, diagonal entry j at ``j(j+1)/2 + j``), the block of each diagonal row and the block of
    each non-negative row (read-only)."""
    starts, nonneg, diag, block, nonneg_block = [], [], [], [], []
    off = 0
    for i, (kind, k) in enumerate(cones):
        starts.append(off)
        if kind == "l":
            nonneg.extend(range(off, off + k))
            nonneg_block.extend([i] * k)
            off += k
        else:
            j = np.arange(k)
            diag.extend(off + j * (j + 1) // 2 + j)
            block.extend([i] * k)
            off += k * (k + 1) // 2
    out = tuple(np.array(v, dtype=np.intp) for v in (starts, nonneg, diag, block, nonneg_block))
    for a in out:
        a.setflags(write=False)
    return out


def _tightened(b: np.ndarray, cones: list[tuple[str, int]], s: np.ndarray, margin: float,
               held: np.ndarray | None = None) -> np.ndarray:
    """``b`` with every cone constraint held ``margin`` inside its boundary, relative to the slack
    ``s`` of the start point (:data:`fjms.controllers.deadline.DEADLINE_MARGIN`): a PSD block i
    gets ``b_i − margin·‖S_i‖_F·svec(I)`` (the block ``⪰ margin‖S_i‖_F I``, ``S_i = smat(s_i)``;
    ``‖S_i‖_F = ‖s_i‖₂`` is at least the spectral norm that :func:`fjms.lmi.verify` normalises
    λ_min by, and equal to it within 1 % on the per-step problems' LMI (53), where one eigenvalue
    dominates; an eigenvalue solve per block cost 0.1–1 ms a call), a non-negative row j
    ``b_j − margin·|s_j|``; with ``held`` (a bool per block) only the blocks marked True. A new array;
    ``b`` is not changed."""
    starts, nonneg, diag, block, nonneg_block = _cone_layout(tuple(cones))
    out = np.array(b, dtype=float)
    with np.errstate(over="ignore"):  # a slack too large to square: that block is not tightened
        norms = np.sqrt(np.add.reduceat(s * s, starts))  # one sum per block, each over its own rows only
    norms[~np.isfinite(norms)] = 0.0
    row_margin = np.full(len(starts), margin)
    if held is not None:
        row_margin[~np.asarray(held, dtype=bool)] = 0.0
    out[diag] -= row_margin[block] * norms[block]
    out[nonneg] -= row_margin[nonneg_block] * np.abs(s[nonneg])
    return out


def _gap(sol: conic.ConicSolution) -> float:
    """(pobj − dobj)/max(1, |pobj|) of the last iterate (NaN if not finite)."""
    g = (sol.pobj - sol.dobj) / max(1.0, abs(sol.pobj))
    return g if np.isfinite(g) else float("nan")


def _values(comp: CompiledSDP, sdp: HinfSDP, sol: conic.ConicSolution, iters: int, detail: str) -> tuple:
    """(status, values, message) of a point ``sol.x`` read through cvxpy's primal map (its own
    output, not read back from the variables), else through cvxpy's inversion chain."""
    vals = comp.primal_values(sol.x)  # cvxpy's own map, read off once and checked bit for bit
    if vals is not None:
        return raw_outcome(sdp, "optimal", detail, values=vals)  # "optimal": cvxpy's OPTIMAL
    res = SimpleNamespace(status="Solved", x=sol.x, z=sol.z, s=sol.s, obj_val=sol.pobj,
                          solve_time=sol.solve_time, iterations=iters)
    return raw_outcome(sdp, comp.unpack(res), detail)


def _solve_compiled(comp: CompiledSDP, opts: Mapping[str, Any], warm: WarmState | None) -> RawSolution:
    sdp = comp.sdp
    t0 = time.perf_counter()
    if warm is not None:
        warm.pending = None  # a previous solve's point is never this one's
    cd = comp.conic_data()
    try:
        cones = _cones(comp, cd.cones)
    except ParameterError as exc:  # a cone the interior-point solver does not handle
        return RawSolution("unknown", "unsupported_cone", NAME, None, -1, time.perf_counter() - t0, str(exc))
    if warm is not None:
        z_prev = warm.certificate(sdp)
        if z_prev is not None and z_prev.shape == cd.b.shape:
            # projected onto Aᵀz = 0 of the new data and checked there (in Rust, one call)
            chk = check_projected_certificate(cd.A, cd.b, z_prev, cones, _gram(comp, cd.A))
            if chk.passed:
                return RawSolution("infeasible", "primal_infeasible", NAME, None, 0, time.perf_counter() - t0,
                                   "previous certificate, projected: " + chk.describe(), warm=True)
            warm.drop_certificate(sdp)  # tried once: a solve now, and a new one is kept if found
        if warm.certificate_only:
            why = "no certificate kept" if z_prev is None else "the kept certificate did not decide it"
            return RawSolution("unknown", "not_decided", NAME, None, 0, time.perf_counter() - t0,
                               f"certificate only: {why} (no solve)", warm=True)
        if warm.time_limit is not None:
            opts = {**opts, "time_limit": min(float(opts.get("time_limit", np.inf)), warm.time_limit)}
    ws = _workspace(comp, cd, cones)
    if warm is not None and math.isnan(warm.solve_started):
        warm.solve_started = time.perf_counter()
    start = None if warm is None else warm.point(sdp, warm.stage_coords)
    iters, was_warm, notes = 0, False, []
    sol = None
    b = cd.b  # what the solver is given; certificates and verification use cd.b, the problem as formulated
    if start is not None and warm.time_limit is not None and warm.margin > 0.0:
        held = None if warm.hold_rho_blocks else _feasible.rho_blocks(comp, cd, cones)
        if held is not None:
            held = ~held
        b = _tightened(cd.b, cones, start.s, warm.margin, held)
        notes.append(f"cones held {warm.margin:g} inside (deadline)"
                     + ("" if held is None else ", but for those rho enters"))
    started_feasible, interior = False, None
    if warm is not None and warm.interior:
        interior = _feasible.interior_point(comp, cd, cones, warm.time_limit is None, ws)
        if start is not None and warm.time_limit is not None and interior is not None:
            t_fs = time.perf_counter()
            blend = float(opts.get("warm_blend", conic.DEFAULT_SETTINGS["warm_blend"]))
            feasible = _feasible.feasible_start(ws, cd, b, cones, start, interior, blend)
            if feasible is None and b is not cd.b:
                # no blend inside the cones held inside: the problem as formulated, if a blend is inside
                # its cones (its iterates are feasible points then; held inside, the problem may be empty,
                # and a certificate of that proves nothing: it had locked a run into fallbacks, issue 15)
                feasible = _feasible.feasible_start(ws, cd, cd.b, cones, start, interior, blend)
                if feasible is not None:
                    b = cd.b
                    notes[-1] = f"cones not held inside (deadline): no start inside them by {warm.margin:g}"
            if feasible is not None:
                start, started_feasible = feasible[0], True
                notes.append(f"feasible start (theta={feasible[1]:g})")
            # the time it took is the solve's: the solver gets what is left of the limit
            opts = {**opts, "time_limit": max(opts["time_limit"] - (time.perf_counter() - t_fs), 1e-6)}
    if start is not None:
        wopts = {**opts, "max_iter": min(int(opts.get("max_iter", conic.DEFAULT_SETTINGS["max_iter"])), warm.max_iter)}
        sol = ws.solve_data(cd.q, cd.A_data, b, warm_start=start, **wopts)
        iters += sol.iterations
        was_warm = sol.warm
        if b is not cd.b and sol.status in ("primal_infeasible", "almost_primal_infeasible") and not \
                check_infeasibility_certificate(cd.A, cd.b, sol.z, cones).passed:
            # held inside its cones the problem is empty (x(k) ≈ 0 with c_k = 0; (56) with no room left
            # after a cut-short answer), which proves nothing of the problem as formulated and, kept
            # so, repeats at every step until the run ends (issue 15): that problem, in the time left
            warm.held_empty = True
            left = warm.time_limit - (time.perf_counter() - t0)
            if left > 0.0:
                notes.append(f"held inside, empty after {sol.iterations} iterations: solved as formulated")
                b = cd.b
                sol = ws.solve_data(cd.q, cd.A_data, b, warm_start=start, **{**wopts, "time_limit": left})
                iters += sol.iterations
                was_warm = sol.warm
        if sol.status not in ("optimal", "almost_optimal", "primal_infeasible", "almost_primal_infeasible",
                              "max_time"):
            # stalled (or the start was not interior): the cold start, in the time that is left
            notes.append(f"warm start abandoned after {sol.iterations} iterations ({sol.status})")
            was_warm = False
            sol = None
            if warm.time_limit is not None:
                left = warm.time_limit - (time.perf_counter() - t0)
                opts = {**opts, "time_limit": max(left, 1e-6)}
    if sol is None:
        sol = ws.solve_data(cd.q, cd.A_data, b, **opts)
        iters += sol.iterations
    if warm is not None:
        warm.solve_ended = time.perf_counter()
    detail = "; ".join(notes + [f"gap_rel={sol.gap_rel:.1e} res=({sol.res_primal:.1e}, {sol.res_dual:.1e})"])
    dt = time.perf_counter() - t0
    if sol.status in ("optimal", "almost_optimal"):
        if warm is not None and sol.snapshot is not None and warm.stage_coords is not None:
            warm.keep_point(sdp, warm.stage_coords, sol.snapshot)
        status, values, message = _values(comp, sdp, sol, iters, detail)
        if sol.status == "almost_optimal" and status == "optimal":
            status = "almost_optimal"
            message = f"reduced accuracy ({sol.reason}); {message}".rstrip("; ")
        return RawSolution(status, sol.status, NAME, values, iters, dt, message, warm=was_warm, gap=_gap(sol))
    if sol.status in ("primal_infeasible", "almost_primal_infeasible"):
        chk = check_infeasibility_certificate(cd.A, cd.b, sol.z, cones)
        if chk.passed and warm is not None:
            warm.keep_certificate(sdp, sol.z)
        status = "infeasible" if chk.passed else "unknown"
        message = chk.describe()
        if not chk.passed and b is not cd.b and check_infeasibility_certificate(cd.A, b, sol.z, cones).passed:
            if warm is not None:
                warm.held_empty = True
            # e.g. x(k) ≈ 0 with c_k = 0, where the problem has no interior: held inside its cones it is empty
            message = ("the problem held inside its cones (deadline margin) is infeasible, the problem as "
                       "formulated is not certified: " + message)
        return RawSolution(status, sol.status, NAME, None, iters, dt, message, warm=was_warm)
    if sol.status == "max_time" and warm is not None and warm.time_limit is not None:
        # the deadline: the last iterate, for the caller to verify (it is not an optimum); the next
        # step's solve goes on from it, except where a feasible start could be made (an interior
        # point is kept) and this one was not: its iterate is no feasible point, and the last kept
        # one blends better (a cut-short iterate outside (53)-(54) made the next blend fail too),
        # until the caller has verified its answer (WarmState.pending: kept for good, the older
        # point went stale)
        if sol.snapshot is not None and warm.stage_coords is not None:
            if started_feasible or interior is None:
                warm.keep_point(sdp, warm.stage_coords, sol.snapshot)
            else:  # kept only if the caller's verification passes (WarmState.pending)
                warm.pending = (sdp, warm.stage_coords, sol.snapshot)
        _, values, message = _values(comp, sdp, sol, iters, detail)
        status = "truncated" if values is not None else "unknown"
        return RawSolution(status, sol.status, NAME, values, iters, dt, message, warm=was_warm, gap=_gap(sol))
    return RawSolution("unknown", sol.status, NAME, None, iters, dt, detail, warm=was_warm)


def solve(sdp: HinfSDP, solver: str, solver_opts: Mapping[str, Any] | None,
          warm: WarmState | None = None) -> RawSolution:
    """Backend ``"ipm"`` of :data:`fjms.lmi.BACKENDS`.

    Parameters
    ----------
    sdp : fjms.lmi.HinfSDP
        Parameter values already set (:meth:`fjms.lmi.HinfSDP.set_data`).
    solver : {"clarabel", "cvxopt"}
        ``"clarabel"`` runs the interior-point solver; ``"cvxopt"`` the reference backend.
    solver_opts : mapping, optional
        :mod:`fjms.conic` settings overriding :data:`IPM_SETTINGS` (for ``"cvxopt"``: CVXOPT's).
    warm : fjms.lmi.WarmState, optional
        The run's warm-start memory: the previous certificate of this problem is tried first
        (projected onto ``Aᵀz = 0`` and checked by :func:`check_infeasibility_certificate`), then
        a solve from the kept point if it is in the coordinates of this solve (at most
        ``warm.max_iter`` iterations, else the cold start), within ``warm.time_limit`` if set
        (reached: status ``"truncated"`` with the last iterate's values). An optimal answer's
        snapshot and a checked certificate are kept in ``warm`` for the next step.

    Returns
    -------
    fjms.lmi.RawSolution
        In the solve coordinates; the caller back-transforms and verifies.
    """
    routed = _reference.route(sdp, solver, solver_opts)
    if routed is not None:
        return routed
    opts = _settings(solver_opts, sdp.kind)
    comp = compiled(sdp)
    try:
        return _solve_compiled(comp, opts, warm)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError) as exc:
        # a crash of the solver or of the inversion chain is "unknown", never a solution
        return RawSolution("unknown", "solver_error", NAME, None, -1, 0.0, f"{type(exc).__name__}: {exc}")
