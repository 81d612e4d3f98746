"""Fast solve path for the per-step SDP of RCMHHC (eq. 59) and of RCHC (eq. 51) — issue 6.

The formulation stays single-sourced in :mod:`fjms.lmi` (:class:`fjms.lmi.HinfSDP`, a DPP
cvxpy problem). This module compiles that problem **once** to Clarabel's conic form
``min qᵀx + d  s.t.  A x + s = b,  s ∈ K`` (``K`` = non-negative orthant × PSD cones, upper
triangles stacked column by column with √2 off-diagonals) and keeps, per compiled problem, the
map "parameter values → (q, d, A, b)" that cvxpy itself uses
(``ParamConeProg.apply_parameters``), so a step costs one sparse tensor product instead of a
cvxpy canonicalisation. The data are therefore *the same numbers* cvxpy would hand to Clarabel
(tests/test_fastsdp.py proves it on real benchmark problems). The sparsity pattern of A is
fixed (``keep_zeros=True``: every entry that any parameter can touch is stored), so the Clarabel
solver object can be kept and refreshed with ``solver.update(q=, A=, b=)`` — Clarabel allows that
only with presolve and chordal decomposition off (:data:`UPDATE_SETTINGS`). A change of the
congruence coordinates of :class:`fjms.lmi.Coordinates` changes ``A`` (the model matrices are
parameters), not only ``b``.

The answer is mapped back through cvxpy's own inversion chain and returned as a
:class:`fjms.lmi.RawSolution`; :func:`fjms.lmi.verify` then checks it exactly as it checks the
reference path. Nothing is accepted on the solver's word alone.

Backends registered in :data:`fjms.lmi.BACKENDS` on import
------------------------------------------------------------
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
:func:`fjms.lmi.verify`), and
no Clarabel setting reaches the 10 ms goal. Keeping the solver object (:data:`UPDATE_SETTINGS`)
saves only its ≈ 4 ms set-up and, without chordal decomposition, verifies less often.

Design that can reach the goal (issue 6 report): a homogeneous self-dual interior-point method
with Nesterov-Todd scaling in the Rust core for exactly this data (q, A, b, cones), solving the
56×56 normal equations ``Σ_c A_cᵀ (W_c⁻¹ ⊗ₛ W_c⁻¹) A_c`` built from the sparse columns of A
(≈ 1.6k non-zeros) and a dense Cholesky: ≈ 0.5 MFlop per iteration; the dense numpy version of
that kernel already takes 0.6 ms per iteration, and CVXOPT's conelp (the same algorithm, Python
loops) needs 22 iterations at 2.6 ms on this data (``sdp_bench.py --cvxopt-schur``).
"""

from __future__ import annotations

import time
import warnings
import weakref
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ...errors import ParameterError
from ..checks import SOLVERS
from ..formulation import HinfSDP
from .base import RawSolution, raw_outcome
from .cvxpy import _solve_cvxpy

__all__ = [
    "BACKEND_NAME",
    "FAST_SETTINGS",
    "UPDATE_SETTINGS",
    "ConicData",
    "CompiledSDP",
    "compiled",
    "conic_data",
    "reference_conic_data",
    "solve",
]

#: Key of the fast backend in :data:`fjms.lmi.BACKENDS`.
BACKEND_NAME = "clarabel_direct"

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


@dataclass(frozen=True, eq=False)
class ConicData:
    """Clarabel's standard form ``min qᵀx + d  s.t.  A x + s = b, s ∈ cones``.

    Attributes
    ----------
    q : ndarray (n,)
    d : float
        Constant offset of the objective.
    A : scipy.sparse.csc_matrix (m, n)
        Fixed sparsity pattern (explicit zeros kept where a parameter can act).
    b : ndarray (m,)
    cones : list
        Clarabel cone objects (non-negative orthant, PSD triangle cones) in row order.
    """

    q: np.ndarray
    d: float
    A: Any
    b: np.ndarray
    cones: list


def _clarabel_settings(opts: Mapping[str, Any]) -> Any:
    import clarabel

    st = clarabel.DefaultSettings()
    for key, val in opts.items():
        if not hasattr(st, key):
            raise ParameterError(f"solver_opts: unknown Clarabel setting {key!r}")
        setattr(st, key, val)
    return st


class CompiledSDP:
    """The conic data map of one :class:`fjms.lmi.HinfSDP` and a reusable Clarabel solver.

    Parameters
    ----------
    sdp : fjms.lmi.HinfSDP
        Compiled once here via ``problem.get_problem_data(cp.CLARABEL)``; afterwards only its
        parameter values are read.

    Attributes
    ----------
    n, m : int
        Number of conic variables and rows.
    rebuilds : int
        How often a new Clarabel solver had to be built (first use, changed settings, or a
        pattern mismatch); ``updates`` how often the existing one was refreshed.
    """

    def __init__(self, sdp: HinfSDP) -> None:
        import cvxpy as cp
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

        self._sdp_ref = weakref.ref(sdp)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data, chain, inverse_data = sdp.problem.get_problem_data(cp.CLARABEL, solver_opts={})
        self.param_prog = data[cp.settings.PARAM_PROB]
        self.chain = chain
        self.inverse_data = inverse_data
        self.dims = data["dims"]
        self.cones = dims_to_solver_cones(self.dims)
        self.n = int(data["c"].size)
        self.m = int(data["b"].size)
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self._solver: Any = None
        self._solver_key: tuple | None = None
        self.rebuilds = 0
        self.updates = 0

    # -- data --------------------------------------------------------------------------------
    def conic_data(self) -> ConicData:
        """(q, d, A, b) at the current parameter values of the HinfSDP, fixed pattern."""
        import scipy.sparse as sp

        q, d, A, b = self.param_prog.apply_parameters(keep_zeros=True)
        A = sp.csc_matrix(-A)  # cvxpy: A x + b ∈ K  →  Clarabel: (−A) x + s = b
        A.has_sorted_indices = False
        A.sort_indices()
        if self._pattern is None:
            self._pattern = (A.indptr.copy(), A.indices.copy())
        return ConicData(np.asarray(q, float), float(d), A, np.asarray(b, float).reshape(-1), self.cones)

    def _same_pattern(self, A: Any) -> bool:
        assert self._pattern is not None
        ip, ix = self._pattern
        return A.indptr.shape == ip.shape and A.indices.shape == ix.shape and bool(
            np.array_equal(A.indptr, ip) and np.array_equal(A.indices, ix)
        )

    # -- solve -------------------------------------------------------------------------------
    def _get_solver(self, cd: ConicData, opts: Mapping[str, Any]) -> Any:
        import clarabel
        import scipy.sparse as sp

        key = tuple(sorted((k, repr(v)) for k, v in opts.items()))
        s = self._solver
        reuse = not (opts.get("presolve_enable", True) or opts.get("chordal_decomposition_enable", True))
        if (
            reuse
            and s is not None
            and key == self._solver_key
            and self._same_pattern(cd.A)
            and s.is_data_update_allowed()
        ):
            s.update(q=cd.q, A=cd.A, b=cd.b)
            self.updates += 1
            return s
        P = sp.csc_matrix((self.n, self.n))
        s = clarabel.DefaultSolver(P, cd.q, cd.A, cd.b, cd.cones, _clarabel_settings(opts))
        self._solver, self._solver_key = s, key
        self.rebuilds += 1
        return s

    def solve(self, opts: Mapping[str, Any]) -> RawSolution:
        """Solve at the current parameter values; values are set on the cvxpy variables too."""
        import cvxpy as cp

        sdp = self._sdp_ref()
        if sdp is None:  # pragma: no cover - the cache holds the sdp alive as long as needed
            raise RuntimeError("internal: HinfSDP was garbage-collected")
        _clarabel_settings(opts)  # bad settings are the caller's error (ParameterError), not "unknown"
        t0 = time.perf_counter()
        message = ""
        iters = -1
        try:
            cd = self.conic_data()
            res = self._get_solver(cd, opts).solve()
            iters = int(res.iterations)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the status is recorded, never applied silently
                sdp.problem.unpack_results(res, self.chain, self.inverse_data)
            raw = str(sdp.problem.status)
        except cp.error.SolverError as exc:
            raw = "solver_error"
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        except (ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError) as exc:
            raw = "solver_error"
            message = f"{type(exc).__name__}: {exc}"
        dt = time.perf_counter() - t0
        status, values, message = raw_outcome(sdp, raw, message)
        return RawSolution(status, raw, "clarabel", values, iters, dt, message)


_COMPILED: "weakref.WeakKeyDictionary[HinfSDP, CompiledSDP]" = weakref.WeakKeyDictionary()


def compiled(sdp: HinfSDP) -> CompiledSDP:
    """The (cached) :class:`CompiledSDP` of ``sdp``."""
    c = _COMPILED.get(sdp)
    if c is None:
        c = CompiledSDP(sdp)
        _COMPILED[sdp] = c
    return c


def conic_data(sdp: HinfSDP) -> ConicData:
    """Fast-path conic data of ``sdp`` at its current parameter values."""
    return compiled(sdp).conic_data()


def reference_conic_data(sdp: HinfSDP) -> ConicData:
    """The conic data cvxpy builds from scratch (full ``get_problem_data``), for comparison."""
    import cvxpy as cp
    import scipy.sparse as sp
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data, _, inv = sdp.problem.get_problem_data(cp.CLARABEL, solver_opts={})
    A = sp.csc_matrix(data["A"])
    return ConicData(np.asarray(data["c"], float), float(inv[-1][cp.settings.OFFSET]) if cp.settings.OFFSET in inv[-1]
                     else 0.0, A, np.asarray(data["b"], float), dims_to_solver_cones(data["dims"]))


def _solve_with(sdp: HinfSDP, solver: str, solver_opts: Mapping[str, Any] | None,
                base: Mapping[str, Any]) -> RawSolution:
    if solver == "cvxopt":
        return _solve_cvxpy(sdp, solver, solver_opts)
    if solver != "clarabel":
        raise ParameterError(f"solver must be one of {SOLVERS}, got {solver!r}")
    opts = dict(base)
    opts.update(solver_opts or {})
    return compiled(sdp).solve(opts)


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
    return _solve_with(sdp, solver, solver_opts, FAST_SETTINGS)
