"""Backend ``"clarabel_direct"``: Clarabel on the conic data of :mod:`fjms.lmi.conic_form` (issue 6).

Owns the Clarabel settings of this path and the Clarabel solver object kept in
:attr:`fjms.lmi.CompiledSDP.workspace`. Must not import the registry, the verification or the
staged solve (they import backends, not the other way round); it reaches the reference backend
only for CVXOPT requests, through :func:`fjms.lmi.backends.cvxpy.solve`.

The formulation stays single-sourced in :mod:`fjms.lmi.formulation`; the conic data are the
numbers cvxpy would hand to Clarabel (:class:`fjms.lmi.CompiledSDP`). Clarabel allows a kept
solver to be refreshed with ``solver.update(q=, A=, b=)`` only with presolve and chordal
decomposition off (:data:`UPDATE_SETTINGS`).

The answer is mapped back through cvxpy's own inversion chain and returned as a
:class:`fjms.lmi.RawSolution`; :func:`fjms.lmi.verify` then checks it exactly as it checks the
reference path. Nothing is accepted on the solver's word alone.

Settings
--------
``"clarabel_direct"``
    Clarabel on the cached conic data with :data:`FAST_SETTINGS`: Clarabel's defaults (the
    reference path's settings: presolve and chordal decomposition on, tolerances 1e-8), with
    ``max_threads=1`` and ``direct_solve_method="faer"`` made explicit (Clarabel's "auto" picks
    faer for this problem). A new Clarabel solver is set up per solve (updates are not allowed
    with chordal decomposition). Measured: bit-for-bit the reference path's answers on all 349
    benchmark problems.

``solver_opts=UPDATE_SETTINGS`` (measured, not registered as a backend) switches presolve and
chordal decomposition off, so that one Clarabel solver is kept and refreshed with ``update``
(tolerances 1e-9). It does not pay: on the 349 benchmark problems it is 6 % slower, its answers
pass verification in 99.7 % of the problems (90.5 % with the default 1e-8 tolerances) against
100 % for the reference settings, and its gains differ from the reference by up to 3.7e-4.

``solver="cvxopt"`` requests (the controllers' retry solver) are passed to the
reference backend ``"cvxpy"`` unchanged and recorded as CVXOPT: the solver is never switched.

Measured (benches/sdp_bench.py, 349 benchmark problems, CPU time of one core)
---------------------------------------------------------------------------
The cvxpy overhead this path removes is small against Clarabel itself: Clarabel needs 21
interior-point iterations (median; max 64) at ≈ 5-7 ms each with faer (QDLDL: 1.6× slower;
chordal decomposition splits the 24×24 LMI, largest remaining block 18×18), so a verified step
costs ≈ 110-170 ms CPU on either path
(91 % of it inside Clarabel's iterations, 5 ms its set-up, 2 ms the parameter map, 5 ms
:func:`fjms.lmi.verify` when measured; since issue 9 the map costs ≈ 0.07 ms and verify ≈ 1 ms,
``python3 benches/verify_bench.py``), and no Clarabel setting reaches the 10 ms goal. Keeping the solver object (:data:`UPDATE_SETTINGS`)
saves only its ≈ 4 ms set-up and, without chordal decomposition, verifies less often.

That design (issue 6: a homogeneous self-dual interior-point method with Nesterov-Todd scaling in
the Rust core for exactly this data, normal equations built from the sparse columns of A, dense
Cholesky) is now the default backend ``"ipm"`` (:mod:`fjms.lmi.backends.ipm`, ``rust/src/conic``):
7× faster per verified step on the same problems (``python3 benches/sdp_bench.py``). The CVXOPT
``conelp`` measurement of that issue (22 iterations at 2.6 ms on this data) was made with the
``--cvxopt-schur`` option of the bench of commit cc3bbd3 (``git show cc3bbd3:benches/sdp_bench.py``).
"""

from __future__ import annotations

import time
from typing import Any, Mapping

import numpy as np

from ...errors import ParameterError
from ..conic_form import CompiledSDP, ConicData, compiled
from ..formulation import HinfSDP
from . import cvxpy as _reference
from .base import RawSolution, raw_outcome

__all__ = ["NAME", "BACKEND_NAME", "FAST_SETTINGS", "UPDATE_SETTINGS", "solve"]

#: Key of this backend in :data:`fjms.lmi.BACKENDS`.
NAME = "clarabel_direct"
#: The same (the name ``fjms.fastsdp`` exported).
BACKEND_NAME = NAME

#: Clarabel settings of ``"clarabel_direct"`` (user ``solver_opts`` override them key by key):
#: Clarabel's defaults as on the reference path, one thread, faer instead of QDLDL.
FAST_SETTINGS: dict[str, Any] = {
    "verbose": False,
    "max_threads": 1,
    "direct_solve_method": "faer",
}

#: Settings under which the Clarabel solver object is kept and updated (``presolve_enable`` and
#: ``chordal_decomposition_enable`` must be False for ``update``); tolerances 1e-9. Measured
#: worse than :data:`FAST_SETTINGS` (module docstring); pass as ``solver_opts`` to reproduce.
UPDATE_SETTINGS: dict[str, Any] = {
    **FAST_SETTINGS,
    "presolve_enable": False,
    "chordal_decomposition_enable": False,
    "tol_gap_abs": 1e-9,
    "tol_gap_rel": 1e-9,
    "tol_feas": 1e-9,
}


def _clarabel_settings(opts: Mapping[str, Any]) -> Any:
    import clarabel

    st = clarabel.DefaultSettings()
    for key, val in opts.items():
        if not hasattr(st, key):
            raise ParameterError(f"solver_opts: unknown Clarabel setting {key!r}")
        setattr(st, key, val)
    return st


def _get_solver(comp: CompiledSDP, cd: ConicData, opts: Mapping[str, Any]) -> Any:
    """A Clarabel solver for ``cd``: the one kept in ``comp.workspace`` refreshed with ``update``
    when the settings allow it (presolve and chordal decomposition off) and nothing changed but
    the values, else a new one (kept for next time)."""
    import clarabel
    import scipy.sparse as sp

    key = tuple(sorted((k, repr(v)) for k, v in opts.items()))
    s, s_key = comp.workspace.get(NAME, (None, None))
    reuse = not (opts.get("presolve_enable", True) or opts.get("chordal_decomposition_enable", True))
    if reuse and s is not None and key == s_key and comp.same_pattern(cd.A) and s.is_data_update_allowed():
        s.update(q=cd.q, A=cd.A, b=cd.b)
        comp.updates += 1
        return s
    P = sp.csc_matrix((comp.n, comp.n))
    s = clarabel.DefaultSolver(P, cd.q, cd.A, cd.b, cd.cones, _clarabel_settings(opts))
    comp.workspace[NAME] = (s, key)
    comp.rebuilds += 1
    return s


def _solve_compiled(comp: CompiledSDP, opts: Mapping[str, Any]) -> RawSolution:
    """Solve at the current parameter values; values are set on the cvxpy variables too."""
    import cvxpy as cp

    sdp = comp.sdp
    _clarabel_settings(opts)  # bad settings are the caller's error (ParameterError), not "unknown"
    t0 = time.perf_counter()
    message = ""
    iters = -1
    try:
        cd = comp.conic_data()
        res = _get_solver(comp, cd, opts).solve()
        iters = int(res.iterations)
        raw = comp.unpack(res)
    except cp.error.SolverError as exc:
        raw = "solver_error"
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    except (ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError) as exc:
        raw = "solver_error"
        message = f"{type(exc).__name__}: {exc}"
    dt = time.perf_counter() - t0
    status, values, message = raw_outcome(sdp, raw, message)
    return RawSolution(status, raw, "clarabel", values, iters, dt, message)


def solve(sdp: HinfSDP, solver: str, solver_opts: Mapping[str, Any] | None) -> RawSolution:
    """Backend ``"clarabel_direct"`` of :data:`fjms.lmi.BACKENDS`.

    Parameters
    ----------
    sdp : fjms.lmi.HinfSDP
        Parameter values already set (:meth:`fjms.lmi.HinfSDP.set_data`).
    solver : {"clarabel", "cvxopt"}
        ``"clarabel"`` takes the fast path; ``"cvxopt"`` goes to the reference backend unchanged.
    solver_opts : mapping, optional
        Clarabel settings overriding :data:`FAST_SETTINGS`.

    Returns
    -------
    fjms.lmi.RawSolution
        In the solve coordinates; the caller back-transforms and verifies.
    """
    routed = _reference.route(sdp, solver, solver_opts)
    if routed is not None:
        return routed
    opts = dict(FAST_SETTINGS)
    opts.update(solver_opts or {})
    return _solve_compiled(compiled(sdp), opts)
