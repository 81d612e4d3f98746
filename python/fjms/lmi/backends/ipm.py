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

Statuses: ``optimal`` → ``"optimal"`` (values set, still to be verified); ``primal_infeasible`` →
``"infeasible"`` only if the returned ``z`` passes the independent numpy check of
:func:`fjms.lmi.certificate.check_infeasibility_certificate` (the controller then raises σ with no
retry), else ``"unknown"``; every other status (``max_iterations``, ``max_time``,
``numerical_error``, ``dual_infeasible``, a cone the solver does not handle) → ``"unknown"``, which
the controller retries with its ``retry_solver``.

``solver="clarabel"`` (the controllers' default primary request) selects the interior-point
solver, recorded as ``"ipm"``; ``solver="cvxopt"`` goes to the reference backend unchanged.
"""

from __future__ import annotations

import time
from types import SimpleNamespace
from typing import Any, Mapping

import numpy as np

from ... import conic
from ...errors import ParameterError
from ..certificate import check_infeasibility_certificate
from ..conic_form import CompiledSDP, compiled
from ..formulation import HinfSDP
from . import cvxpy as _reference
from .base import RawSolution, raw_outcome

__all__ = ["NAME", "IPM_SETTINGS", "solve"]

#: Key of this backend in :data:`fjms.lmi.BACKENDS`.
NAME = "ipm"

#: Settings of this path (user ``solver_opts`` override them key by key; unknown keys, including
#: Clarabel-only ones, raise ParameterError). Tighter than the solver's defaults (1e-8): on the
#: per-step problems the objective moves by up to 7e-6 (relative) within normalised residuals of
#: 1e-8; at ``tol_feas = 1e-10, tol_gap_rel = 1e-9`` it is within 2.1e-7 of Clarabel at 1e-10 on
#: all 100 solvable problems of the first 100 paper-scenario steps, at one more iteration (median
#: 23). ``tol_gap_abs = 1e-11`` matters only for small objectives: RCHC's λ² = 0.0105 on the
#: motor-torque channel was 2.9e-6 above Clarabel's at 1e-8, 3e-8 at 1e-11 (two more iterations).
#: Reproduce: tests/test_ipm_backend.py, benches/sdp_bench.py.
IPM_SETTINGS: dict[str, Any] = {"tol_feas": 1e-10, "tol_gap_rel": 1e-9, "tol_gap_abs": 1e-11}


def _settings(solver_opts: Mapping[str, Any] | None) -> dict[str, Any]:
    """:data:`IPM_SETTINGS` overridden by ``solver_opts``, checked now (names, types, ranges): bad
    settings, Clarabel-only keys among them, are the caller's ParameterError, not "unknown"."""
    opts = {**IPM_SETTINGS, **(solver_opts or {})}
    conic.check_settings(opts, name="solver_opts")
    return opts


def _workspace(comp: CompiledSDP, A: Any, cones: list) -> conic.ConicSolver:
    """The kept solver of ``comp`` if ``A`` has its pattern (it always has: cvxpy's map is built
    with a fixed pattern), else a new one."""
    ws = comp.workspace.get(NAME)
    if ws is None or ws.cones != cones or not (
        np.array_equal(ws.indptr, A.indptr) and np.array_equal(ws.indices, A.indices)
    ):
        ws = conic.ConicSolver(A, cones)
        comp.workspace[NAME] = ws
    return ws


def _solve_compiled(comp: CompiledSDP, opts: Mapping[str, Any]) -> RawSolution:
    sdp = comp.sdp
    t0 = time.perf_counter()
    cd = comp.conic_data()
    try:
        cones = conic.normalize_cones(cd.cones)
    except ParameterError as exc:  # a cone the interior-point solver does not handle
        return RawSolution("unknown", "unsupported_cone", NAME, None, -1, time.perf_counter() - t0, str(exc))
    sol = _workspace(comp, cd.A, cones).solve_data(cd.q, cd.A.data, cd.b, **opts)
    iters = sol.iterations
    detail = f"gap_rel={sol.gap_rel:.1e} res=({sol.res_primal:.1e}, {sol.res_dual:.1e})"
    if sol.status == "optimal":
        if comp.unpack_primal(sol.x):  # cvxpy's own map, read off once and checked bit for bit
            raw = "optimal"
        else:
            res = SimpleNamespace(status="Solved", x=sol.x, z=sol.z, s=sol.s, obj_val=sol.pobj,
                                  solve_time=sol.solve_time, iterations=iters)
            raw = comp.unpack(res)
        status, values, message = raw_outcome(sdp, raw, detail)
        return RawSolution(status, sol.status, NAME, values, iters, time.perf_counter() - t0, message)
    if sol.status == "primal_infeasible":
        chk = check_infeasibility_certificate(cd.A, cd.b, sol.z, cones)
        status = "infeasible" if chk.passed else "unknown"
        return RawSolution(status, sol.status, NAME, None, iters, time.perf_counter() - t0, chk.describe())
    return RawSolution("unknown", sol.status, NAME, None, iters, time.perf_counter() - t0, detail)


def solve(sdp: HinfSDP, solver: str, solver_opts: Mapping[str, Any] | None) -> RawSolution:
    """Backend ``"ipm"`` of :data:`fjms.lmi.BACKENDS`.

    Parameters
    ----------
    sdp : fjms.lmi.HinfSDP
        Parameter values already set (:meth:`fjms.lmi.HinfSDP.set_data`).
    solver : {"clarabel", "cvxopt"}
        ``"clarabel"`` runs the interior-point solver; ``"cvxopt"`` the reference backend.
    solver_opts : mapping, optional
        :mod:`fjms.conic` settings overriding :data:`IPM_SETTINGS` (for ``"cvxopt"``: CVXOPT's).

    Returns
    -------
    fjms.lmi.RawSolution
        In the solve coordinates; the caller back-transforms and verifies.
    """
    routed = _reference.route(sdp, solver, solver_opts)
    if routed is not None:
        return routed
    opts = _settings(solver_opts)
    comp = compiled(sdp)
    try:
        return _solve_compiled(comp, opts)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError) as exc:
        # a crash of the solver or of the inversion chain is "unknown", never a solution
        return RawSolution("unknown", "solver_error", NAME, None, -1, 0.0, f"{type(exc).__name__}: {exc}")
